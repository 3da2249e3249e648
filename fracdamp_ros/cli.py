"""`fracdamp`: offline access to the numerical core, no ROS needed.

    fracdamp poles    --m 1 --c 1 --k 1 --alpha 0.5
    fracdamp response --m 1 --c 1 --k 1 --alpha 0.5 --excitation ic --x0 1
    fracdamp critical --m 1 --k 1 --alpha 0.9
    fracdamp modes    --diameter 0.04 --k 1e4 --c 1000 --alpha 1 --modes 5
    fracdamp simulate --case 3
    fracdamp analyze  RUN.mcap --out DIR
    fracdamp replay   RUN.mcap

Every subcommand prints a readable table, or with ``--json`` a document at
full precision.  Bad arguments exit with status 2 and a message naming them.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from .cliargs import Parser, finite, geometry_args, geometry_from, sweep_run_args
from .core.choices import EXCITATIONS, FORMS, GL_FORMS, HISTORIES, SCHEMES


def _add_osc(p, need_c=True):
    p.add_argument("--m", type=finite("m"), default=1.0, help="mass m (kg)")
    if need_c:
        p.add_argument("--c", type=finite("c"), default=1.0, help="damper coefficient c (N s^α/m)")
    p.add_argument("--k", type=finite("k"), default=1.0, help="stiffness k (N/m)")
    p.add_argument("--alpha", type=finite("alpha"), default=0.5, help="fractional order α in [0, 1]")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def _cpx(z):
    return f"{z.real:+.10g} {z.imag:+.10g}j"


def cmd_poles(a):
    from .core.oscillator import OscillatorParams, poles
    pr = poles(OscillatorParams(a.m, a.c, a.k, a.alpha), max_denominator=a.max_denominator)
    if a.json:
        return pr.as_dict()
    lines = [f"m s^2 + c s^alpha + k = 0   m={a.m:g} c={a.c:g} k={a.k:g} alpha={a.alpha:g}",
             f"rational alpha      p/q = {pr.p}/{pr.q}  (then Newton on (5), {pr.newton_iterations} iterations)",
             "true poles:"]
    lines += [f"  s = {_cpx(s)}" for s in pr.poles]
    lines += [f"omega_d             {pr.omega_d:.10g} rad/s",
              f"decay rate          {pr.decay_rate:.10g} 1/s",
              f"residual |(5)|/(m+c+k) {pr.residual:.3e}",
              f"roots of (6) in r = s^(1/q): {len(pr.r_roots)} ({int(pr.r_true.sum())} true)"]
    for r, t, s in zip(pr.r_roots, pr.r_true, pr.s_images):
        lines.append(f"  r = {_cpx(r)}  {'true      ' if t else 'extraneous'}  r^q = {_cpx(s)}")
    return "\n".join(lines)


def cmd_response(a):
    from .core.oscillator import OscillatorParams, response
    p = OscillatorParams(a.m, a.c, a.k, a.alpha)
    force = None
    if a.excitation == "force":
        if not a.force_file:
            raise ValueError("--excitation force needs --force-file (one sample per line, t = 0, dt, ...)")
        force = np.loadtxt(a.force_file, ndmin=1)
        a.t_end = (force.size - 1) * a.dt
    substeps = 1 if a.scheme == "euler" else a.substeps
    r = response(p, a.excitation, x0=a.x0, v0=a.v0, dt=a.dt, t_end=a.t_end, scheme=a.scheme,
                 form=a.form, history=a.history, force=force, substeps=substeps)
    if a.json:
        return {"m": p.m, "c": p.c, "k": p.k, "alpha": p.alpha, "excitation": a.excitation,
                "scheme": r.scheme, "form": r.form, "order": r.order, "dt": a.dt, "substeps": substeps,
                "t": r.t.tolist(), "x": r.x.tolist()}
    every = max(1, len(r.t) // a.rows)
    lines = [f"response ({a.excitation}, scheme {r.scheme}, {r.form}, order {r.order:g} in dt)",
             f"{'t (s)':>12} {'x':>16}"]
    lines += [f"{t:12.6g} {x:16.9g}" for t, x in zip(r.t[::every], r.x[::every])]
    return "\n".join(lines)


def cmd_critical(a):
    from .core.oscillator import critical_damping
    cd = critical_damping(a.m, a.k, a.alpha)
    if a.json:
        return cd.as_dict()
    if cd.exists:
        return f"critical damping c_cr = {cd.c_critical:.6g} N s^alpha/m  (alpha={cd.alpha:g}; {cd.reason})"
    return f"no critical damping for alpha={cd.alpha:g}: {cd.reason}"


def _shaft_args(p, bearing_type=None):
    """The shaft's flags; ``bearing_type`` parses --bearing (default: the shaft's NODE:K:C:ALPHA)."""
    bearing_type = bearing_type or _bearing_spec
    geometry_args(p)
    for side in ("left", "right"):
        for q in ("k", "c", "alpha"):
            p.add_argument(f"--{side}-{q}", type=finite(f"{side}-{q}"), default=None,
                           help=f"{side} bearing {q} (overrides --{q})")
    p.add_argument("--bearing", action="append", type=bearing_type, default=None, metavar="NODE:K:C:ALPHA",
                   help="a bearing at NODE (0-based); repeat for each one. Given, the list replaces "
                        "the two end bearings (and --k/--c/--alpha, --left-*/--right-*)")
    p.add_argument("--json", action="store_true")


def _bearing_spec(text):
    """NODE:K:C:ALPHA -> (node, Bearing); argparse reports a ValueError as a bad value."""
    from .core.shaft import Bearing
    parts = text.split(":")
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(f"expected NODE:K:C:ALPHA, got {text!r}")
    try:
        node = int(parts[0])
        return node, Bearing(*(float(x) for x in parts[1:]))
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{text!r}: {e}") from None


def _shaft_from(a):
    from .core.shaft import Bearing
    geom = geometry_from(a)

    def bearing(side):
        g = lambda q: getattr(a, f"{side}_{q}") if getattr(a, f"{side}_{q}") is not None else getattr(a, q)  # noqa: E731
        return Bearing(g("k"), g("c"), g("alpha"))
    if a.bearing:
        return geom, a.bearing
    return geom, [(0, bearing("left")), (geom.elements, bearing("right"))]


def _bearings_text(bearings):
    return "; ".join(f"node {n}: k={b.k:g} c={b.c:g} a={b.alpha:g}" for n, b in bearings)


def cmd_modes(a):
    from .core.eigen import complex_modes
    from .core.shaft import Shaft
    geom, bearings = _shaft_from(a)
    res = complex_modes(Shaft(geom, bearings=bearings), a.modes)
    if a.json:
        return res.as_dict(shapes=a.shapes)
    lines = [f"complex modes, {geom.elements} elements, d={geom.diameter:g} m; "
             f"bearings {_bearings_text(bearings)}",
             f"{'mode':>4} {'omega_r (rad/s)':>16} {'f (Hz)':>12} {'eta_r':>12} {'iter':>5} {'backward err':>13}"
             f"  {'true pole s_r (1/s)':>28}"]
    for i, m in enumerate(res.modes):
        pole = (f"{m.pole.real:+.6g} {m.pole.imag:+.8g}j" if m.pole is not None else
                "real: " + ", ".join(f"{x:.6g}" for x in m.real_poles) if m.real_poles else "none found")
        lines.append(f"{i + 1:4d} {m.omega:16.8g} {m.omega / 2 / math.pi:12.6g} {m.loss_factor:12.5g} "
                     f"{m.iterations:5d} {m.residual:13.2e}  {pole:>28}")
    lines.append(f"solved in {res.elapsed_s * 1e3:.1f} ms")
    return "\n".join(lines)


def cmd_simulate(a):
    """`fracdamp simulate --model NAME`: the model's own run."""
    from .models import MODELS
    spec = MODELS[a.model]
    if spec.simulate is None:
        have = [name for name in MODELS if MODELS[name].simulate is not None]
        raise ValueError(f"--model {a.model} has no simulate (the models that have: {', '.join(have)})")
    return spec.simulate(a)


def simulate_shaft(a):
    """`fracdamp simulate` of the FE shaft: a seismic case or a release."""
    from .core.newmark import DEFAULT_SUBSTEPS
    from .models.shaft import SEISMIC_CASES, ShaftPlant, run_seismic_case
    if any(x for x in (a.unbalance, a.disk, a.probe, a.speed, a.speed_profile)):
        raise ValueError("--unbalance, --disk, --probe, --speed and --speed-profile need --model rotor")
    if a.bearing:
        a.bearing = [_bearing_spec(b) for b in a.bearing]
    a.substeps = DEFAULT_SUBSTEPS if a.substeps is None else a.substeps
    if a.case is not None:
        t, w = run_seismic_case(a.case, elements=a.elements, diameter=a.diameter, t_end=a.t_end,
                                steps=a.steps, history=a.history, form=a.form, imposed=a.imposed,
                                substeps=a.substeps)
        title = f"seismic case {a.case}: {SEISMIC_CASES[a.case]['expect']}"
    else:
        geom, bearings = _shaft_from(a)
        plant = ShaftPlant(geom, dt=a.t_end / a.steps, history=a.history, form=a.form,
                           substeps=a.substeps, bearings=bearings)
        if a.imposed:
            plant.seismic_start(a.imposed)
        w0 = plant.end_displacement
        out = plant.advance(a.steps)
        t, w = np.concatenate(([0.0], out.t)), np.concatenate(([w0], out.end_displacement))
        title = "free run"
    if a.out:
        np.savetxt(a.out, np.column_stack((t, w)), header="t_s w_end_m", comments="")
    if a.json:
        return {"title": title, "t": t.tolist(), "w_end": w.tolist(), "form": a.form,
                "history": a.history, "substeps": 1 if a.form == "paper_literal" else a.substeps}
    every = max(1, len(t) // a.rows)
    lines = [title, f"{'t (s)':>10} {'w_end (m)':>16}"]
    lines += [f"{ti:10.5g} {wi:16.8e}" for ti, wi in zip(t[::every], w[::every])]
    return "\n".join(lines)


def _substeps_arg(p, model_default=False):
    """--substeps; with ``model_default`` its default is the model's (None
    here: the shaft's 32, the rotor's 128)."""
    from .core.newmark import DEFAULT_SUBSTEPS, MAX_SUBSTEPS

    def substeps(text):
        n = int(text)
        if not 1 <= n <= MAX_SUBSTEPS:
            raise argparse.ArgumentTypeError(f"must be an integer in [1, {MAX_SUBSTEPS}]")
        return n
    which = "; the rotor's 128" if model_default else ""
    p.add_argument("--substeps", type=substeps, default=None if model_default else DEFAULT_SUBSTEPS,
                   help=f"internal steps per output step (default {DEFAULT_SUBSTEPS}{which}; 1 = the paper's "
                        f"step; the newmark scheme only)")


def cmd_sweep(a):
    from . import sweep
    if a.spec:
        import yaml
        with open(a.spec) as f:
            doc = yaml.safe_load(f) or {}
        if not isinstance(doc, dict) or not isinstance(doc.get("axes", {}), dict):
            raise ValueError(f"{a.spec}: expected a mapping with 'axes' (variable: a:b:n[:log])")
        unknown = sorted(set(doc) - {"axes", *sweep.SPEC_OPTIONS})
        if unknown:
            raise ValueError(f"{a.spec}: unknown key(s) {unknown}; known: axes, {', '.join(sweep.SPEC_OPTIONS)}")
        opts = {k: doc[k] for k in sweep.SPEC_OPTIONS if k in doc}
        spec = sweep.make_spec(doc.get("axes", {}), **opts)
    else:
        axes = {v: getattr(a, v) for v in sweep.VARIABLES if getattr(a, v) is not None}
        spec = sweep.make_spec(axes, samples=a.samples, seed=a.seed, modes=a.modes,
                               response=not a.no_response, critical=a.critical, t_end=a.t_end,
                               steps=a.steps, substeps=a.substeps, elements=a.elements)
    return sweep.run_and_report(spec, a)


def _sweep_args(p):
    from .sweep import VARIABLES
    for v in VARIABLES:
        p.add_argument("--" + v.replace("_", "-"), dest=v, default=None, metavar="A:B:N[:log]",
                       help=f"sweep {v}: N points from A to B (or one value)")
    p.add_argument("--spec", default=None,
                   help="a YAML spec instead: {axes: {alpha: '0.1:1:8', ...}, modes: ...}")
    p.add_argument("--samples", type=int, default=0,
                   help="Monte Carlo: this many uniform samples instead of the grid")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--modes", type=int, default=3)
    p.add_argument("--no-response", action="store_true", help="modes only (no release response)")
    p.add_argument("--critical", action="store_true",
                   help="also the critical damping of each bearing's 1-DOF equivalent")
    p.add_argument("--t-end", type=finite("t-end"), default=1.0)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--elements", type=int, default=60)
    _substeps_arg(p)
    sweep_run_args(p, batch=8, where_example="eta_1 > 0.1 and settling_time < 0.3")


def build_parser() -> argparse.ArgumentParser:
    from .models import DEFAULT_MODEL, MODELS
    ap = Parser(prog="fracdamp", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)

    p = sub.add_parser("poles", help="poles of m s^2 + c s^alpha + k")
    _add_osc(p)
    p.add_argument("--max-denominator", type=int, default=24)
    p.set_defaults(func=cmd_poles)

    p = sub.add_parser("response", help="time response of the 1-DOF oscillator")
    _add_osc(p)
    p.add_argument("--excitation", choices=EXCITATIONS, default="ic")
    p.add_argument("--force-file", default=None,
                   help="with --excitation force: samples F(n dt), one per line (N)")
    p.add_argument("--x0", type=finite("x0"), default=0.0)
    p.add_argument("--v0", type=finite("v0"), default=0.0)
    p.add_argument("--dt", type=finite("dt"), default=1e-3)
    p.add_argument("--t-end", type=finite("t-end"), default=20.0)
    p.add_argument("--scheme", choices=SCHEMES, default="newmark")
    p.add_argument("--form", choices=GL_FORMS, default="caputo")
    p.add_argument("--history", choices=HISTORIES, default="soe",
                   help="soe: bounded history (the plant's; 1e-8 relative); full: exact GL sum, "
                        "cost growing with the run (for verification)")
    _substeps_arg(p)
    p.add_argument("--rows", type=int, default=21, help="table rows (text output)")
    p.set_defaults(func=cmd_response)

    p = sub.add_parser("critical", help="critical damping of the fractional oscillator")
    _add_osc(p, need_c=False)
    p.set_defaults(func=cmd_critical)

    p = sub.add_parser("modes", help="complex eigenmodes of the shaft")
    _shaft_args(p)
    p.add_argument("--modes", type=int, default=5)
    p.add_argument("--shapes", action="store_true", help="include mode shapes in --json")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser("simulate", help="time response of the shaft (seismic cases) or of the spinning rotor")
    _shaft_args(p, bearing_type=str)
    p.add_argument("--model", default=DEFAULT_MODEL, help="the model to run (one with a simulate: "
                   f"{', '.join(n for n in MODELS if MODELS[n].simulate is not None)})")
    for name in MODELS:           # each model's own flags
        if MODELS[name].simulate_args is not None:
            MODELS[name].simulate_args(p)
    p.add_argument("--case", type=int, choices=[1, 2, 3, 4], default=None)
    p.add_argument("--t-end", type=finite("t-end"), default=1.0)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--imposed", type=finite("imposed"), default=3e-3,
                   help="imposed right-end displacement of the static start (m); 0: start at rest")
    p.add_argument("--history", choices=HISTORIES, default="soe",
                   help="soe: bounded history (the plant's; 1e-8 relative); full: exact GL sum, "
                        "cost growing with the run (for verification)")
    p.add_argument("--form", choices=FORMS, default="caputo")
    _substeps_arg(p, model_default=True)
    p.add_argument("--out", default=None, help="write t, w_end columns to this file")
    p.add_argument("--rows", type=int, default=21)
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("sweep", help="design maps over bearing/shaft parameters (Dask)")
    _sweep_args(p)
    p.set_defaults(func=cmd_sweep)

    for name in MODELS:            # the models' own verbs (the rotor's campbell, unbalance)
        if MODELS[name].commands is not None:
            MODELS[name].commands(sub)

    try:
        from .analysis import cli as analysis_cli
        analysis_cli.register(sub)
    except ImportError:  # analysis tools are optional (matplotlib)
        pass
    return ap


def main(argv=None) -> int:
    import signal
    if hasattr(signal, "SIGPIPE"):      # `fracdamp ... | head` ends quietly
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        out = a.func(a)
    except (ValueError, ArithmeticError, OSError, argparse.ArgumentTypeError) as e:
        print(f"fracdamp {a.cmd}: error: {e}", file=sys.stderr)
        return 2
    if out is None:
        return 0
    if isinstance(out, (dict, list)):
        json.dump(out, sys.stdout, indent=1 if a.json else None)
        sys.stdout.write("\n")
    else:
        print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
