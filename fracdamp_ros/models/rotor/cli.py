"""`fracdamp campbell` and `fracdamp unbalance`: the spinning rotor
(``models.rotor.physics``) from the command line, with CSV/JSON and plots."""
from __future__ import annotations

import argparse
import csv
import math
import os
import sys

import numpy as np


def _floats(text, n_allowed, what):
    parts = text.split(":")
    if len(parts) not in n_allowed:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what} (numbers), got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"{text!r}: not finite")
    return vals


def _node(v: float, text: str) -> int:
    if v != int(v):
        raise argparse.ArgumentTypeError(f"{text!r}: the node must be an integer")
    return int(v)


def rotor_bearing_spec(text):
    """NODE:K:C:ALPHA (isotropic) or NODE:KXX:CXX:AX:KYY:CYY:AY."""
    from .physics import RotorBearing
    v = _floats(text, (4, 7), "NODE:K:C:ALPHA or NODE:KXX:CXX:AX:KYY:CYY:AY")
    try:
        if len(v) == 4:
            return _node(v[0], text), RotorBearing.isotropic(*v[1:])
        return _node(v[0], text), RotorBearing(kxx=v[1], cxx=v[2], alpha_x=v[3], kyy=v[4], cyy=v[5], alpha_y=v[6])
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{text!r}: {e}") from None


def disk_spec(text):
    """NODE:M:ID:IP."""
    from .physics import Disk
    v = _floats(text, (4,), "NODE:M:ID:IP")
    try:
        return _node(v[0], text), Disk(*v[1:])
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{text!r}: {e}") from None


def speed_spec(text):
    """A:B:N, an inclusive linspace (in --speed-unit, rad/s by default; A:A:1 allowed)."""
    v = _floats(text, (3,), "A:B:N")
    if v[2] != int(v[2]) or v[2] < 1 or v[0] < 0 or v[1] < v[0] or (v[2] == 1 and v[1] != v[0]):
        raise argparse.ArgumentTypeError(f"--speed {text!r}: expected 0 <= A <= B and N >= 1 points (A:A:1 for one)")
    return np.linspace(v[0], v[1], int(v[2]))


# --speed-unit: rad/s of the model, or the machine's rpm (a frequency then in cycles per minute) or Hz
SPEED_UNITS = {"rad/s": 1.0, "rpm": 2 * math.pi / 60, "Hz": 2 * math.pi}
FREQ_LABEL = {"rad/s": "rad/s", "rpm": "cpm", "Hz": "Hz"}


class Unit:
    """Speeds and frequencies shown in ``name`` (given there too), the model's rad/s inside."""

    def __init__(self, name: str = "rad/s"):
        self.name, self.f = name, SPEED_UNITS[name]
        self.freq = FREQ_LABEL[name]

    def show(self, w):
        return np.asarray(w, float) / self.f if np.ndim(w) else float(w) / self.f


def rotor_args(p):
    """The rotor flags of `campbell`, `unbalance` (and later `simulate --model rotor`)."""
    from ...cliargs import geometry_args
    geometry_args(p)                     # --k --c --alpha: both end bearings when no --bearing is given
    p.add_argument("--bearing", action="append", type=rotor_bearing_spec, default=None,
                   metavar="NODE:K:C:ALPHA|NODE:KXX:CXX:AX:KYY:CYY:AY", help="a bearing; repeat for each one")
    p.add_argument("--disk", action="append", type=disk_spec, default=[], metavar="NODE:M:ID:IP",
                   help="a rigid disk: m (kg), I_d, I_p (kg m^2); repeatable")
    p.add_argument("--no-rotary-inertia", action="store_true")
    p.add_argument("--no-gyroscopic", action="store_true")
    p.add_argument("--rotor", default=None, metavar="FILE.yaml",
                   help="the rotor from a rotor file (sections, materials, disks, bearings, unbalances, probes; "
                        "docs/rotor_file.md) instead of the geometry flags")
    p.add_argument("--speed-unit", choices=tuple(SPEED_UNITS), default="rad/s",
                   help="the unit of --speed and of the speeds and frequencies shown, written (CSV) and plotted "
                        "(rpm: frequencies in cycles per minute); --json stays in rad/s")
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", default=None, help="folder for the CSV and the plot")


def rotor_file(a):
    """The rotor file of ``--rotor`` (None without it); its snapped positions on stderr."""
    if getattr(a, "rotor", None) is None:
        return None
    if a.bearing or a.disk or a.no_rotary_inertia or a.no_gyroscopic:
        raise ValueError("--rotor FILE describes the whole rotor: --bearing, --disk, --no-rotary-inertia and "
                         "--no-gyroscopic go in the file")
    from .rotorfile import load_rotor
    rf = load_rotor(a.rotor)
    for line in rf.notes:
        print(line, file=sys.stderr)
    return rf


def rotor_from(a):
    from ...cliargs import geometry_from
    from .physics import Rotor, RotorBearing
    rf = rotor_file(a)
    if rf is not None:
        return rf.rotor
    geom = geometry_from(a)
    bearings = a.bearing or [(0, RotorBearing.isotropic(a.k, a.c, a.alpha)),
                             (geom.elements, RotorBearing.isotropic(a.k, a.c, a.alpha))]
    return Rotor(geom, bearings, a.disk, rotary_inertia=not a.no_rotary_inertia, gyroscopic=not a.no_gyroscopic)


def cmd_campbell(a):
    from .physics import campbell
    if a.modes < 1:
        raise ValueError("--modes must be at least 1")
    rotor = rotor_from(a)
    u = Unit(a.speed_unit)
    res = campbell(rotor, np.asarray(a.speed) * u.f, a.modes)
    doc = {"speeds": res.speeds.tolist(), "modes": [[m.as_dict() for m in ms.modes] for ms in res.modes],
           "search": [ms.region() for ms in res.modes], "complete": res.complete,
           "critical_speeds": res.critical_speeds, "criticals": [c.as_dict() for c in res.criticals],
           "instability_speed": res.instability_speed}
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "campbell.csv"), "w", newline="") as f:
            w = csv.writer(f)
            w.writerow([f"speed ({u.name})", "mode", f"omega ({u.freq})", "log_dec", "whirl", "forward content",
                        "pole_re (1/s)", "pole_im (rad/s)", "residual"])
            for sp, ms in zip(res.speeds, res.modes):
                for j, m in enumerate(ms.modes):
                    w.writerow([u.show(sp), j + 1, u.show(m.omega), m.log_dec, m.whirl, m.forward, m.pole.real,
                                m.pole.imag, m.residual])
        doc["plot"] = plot_campbell(res, os.path.join(a.out, "campbell.png"), u)
    if a.json:
        return doc
    lines = [f"Campbell diagram: {len(res.speeds)} speeds {u.show(res.speeds[0]):g} .. "
             f"{u.show(res.speeds[-1]):g} {u.name}, {a.modes} modes; bearings "
             + "; ".join(f"node {n}" for n, _ in rotor.bearings)]
    last = res.modes[-1]
    lines.append(f"at {u.show(last.speed):g} {u.name} ({u.freq}): "
                 + ", ".join(f"{u.show(m.omega):.6g} ({m.whirl[0]}, δ={m.log_dec:.4g})" for m in last.modes))
    lines.append("complete: " + ("every pole below each speed's band top (argument principle)" if res.complete
                                 else "NO: at some speed the count of poles disagrees with those found"))
    lines.append(f"critical speeds ({u.name}): " + (", ".join(f"{u.show(c.speed):.6g} ({c.whirl})"
                                                             for c in res.criticals) or "none"))
    lines.append(f"instability onset ({u.name}): " + ("none" if res.instability_speed is None
                                                      else f"{u.show(res.instability_speed):.6g}"))
    if "plot" in doc:
        lines.append(f"plot: {doc['plot']}")
    return "\n".join(lines)


def plot_campbell(res, path, unit=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    u = unit or Unit()
    fig, ax = plt.subplots(figsize=(7, 4.8))
    pts = [(u.show(sp), u.show(m.omega), m.log_dec, m.whirl) for sp, ms in zip(res.speeds, res.modes)
           for m in ms.modes]
    speeds = u.show(res.speeds)
    ld = np.array([p[2] for p in pts])
    norm = matplotlib.colors.Normalize(vmin=min(0.0, ld.min()), vmax=max(ld.max(), 1e-9))
    if res.tracks is not None and len(res.speeds) > 1:      # the mode lines, tracked by shape
        for j in range(res.tracks.shape[1]):
            ax.plot(speeds, [u.show(ms.modes[res.tracks[i, j]].omega) for i, ms in enumerate(res.modes)],
                    color="0.75", lw=0.7, zorder=0)
    for whirl, marker in (("forward", "^"), ("backward", "v"), ("mixed", "o"), ("planar", "s")):
        sel = [p for p in pts if p[3] == whirl]
        if sel:
            sc = ax.scatter([p[0] for p in sel], [p[1] for p in sel], c=[p[2] for p in sel], cmap="viridis",
                            norm=norm, marker=marker, s=18, label=whirl)
    top = max(p[1] for p in pts)
    ax.plot(speeds, speeds, "k--", lw=0.8, label="1×")
    for w in res.critical_speeds:
        ax.plot([u.show(w)], [u.show(w)], "rx", ms=8)
    ax.set_ylim(0, 1.05 * top)
    ax.set_xlabel(f"speed Ω ({u.name})")
    ax.set_ylabel(f"damped frequency Im s ({u.freq})")
    ax.set_title("Campbell diagram (colour: log decrement; x: critical speeds)")
    fig.colorbar(sc, ax=ax, label="log decrement δ")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _unbalance_load(a, rf):
    """(unbalances, probes) of `unbalance`: the flags', else the rotor file's."""
    if a.node is None:                  # the file's unbalances (and probes)
        if rf is None or not rf.unbalances:
            raise ValueError("--node and --magnitude are needed (or a --rotor file with unbalances)")
        unb = rf.unbalances
        a.node, a.magnitude, a.phase = unb[0]
    else:
        if a.magnitude is None:
            raise ValueError("--magnitude is needed with --node")
        unb = [(a.node, a.magnitude, a.phase)]
    probes = a.probe or ([n for _name, n, _angle in rf.probes] if rf is not None and rf.probes else None) or [a.node]
    return unb, list(dict.fromkeys(probes))


def _unbalance_csv(doc, path, u) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        head = [f"speed ({u.name})"]
        for p in doc["probes"]:
            n = p["node"]
            head += [f"node {n} x amplitude (m)", f"node {n} x phase (rad)", f"node {n} y amplitude (m)",
                     f"node {n} y phase (rad)", f"node {n} major axis (m)"]
        w.writerow(head)
        for i, sp in enumerate(doc["speeds"]):
            row = [u.show(sp)]
            for p in doc["probes"]:
                row += [p["x"]["amplitude"][i], p["x"]["phase"][i], p["y"]["amplitude"][i], p["y"]["phase"][i],
                        p["major_axis"][i]]
            w.writerow(row)


def _unbalance_text(a, res, doc, u) -> str:
    lines = [f"unbalance {a.magnitude:g} kg m at node {a.node}, phase {a.phase:g} rad; "
             f"{res.speeds.size} speeds {u.show(res.speeds[0]):g} .. {u.show(res.speeds[-1]):g} {u.name}"]
    for p in doc["probes"]:
        k = int(np.argmax(p["major_axis"]))
        lines.append(f"  node {p['node']}: peak major axis {p['major_axis'][k]:.4g} m at "
                     f"{u.show(res.speeds[k]):.6g} {u.name}")
        for amp in p["amplification"]:
            af = amp["amplification_factor"]
            near = ", ".join(f"{u.show(w):.6g}" for w in amp["critical_speeds"])
            lines.append(f"    peak {u.show(amp['peak_speed']):.6g} {u.name} (critical speeds {near}): AF "
                         f"{'n/a' if af is None else f'{af:.3g}'}, required separation margin "
                         f"{'n/a' if af is None else format(amp['separation_margin_required_percent'], '.3g') + ' %'}")
    if "plot" in doc:
        lines.append(f"plot: {doc['plot']}")
    return "\n".join(lines)


def cmd_unbalance(a):
    from .physics import campbell, unbalance_response
    u = Unit(a.speed_unit)
    a.speed = np.asarray(a.speed) * u.f
    rf = rotor_file(a)
    rotor = rf.rotor if rf is not None else rotor_from(a)
    unb, probes = _unbalance_load(a, rf)
    for n in [a.node, *probes]:
        rotor.node_index(n)                             # ValueError naming a node not on the rotor
    res = unbalance_response(rotor, unb, a.speed)
    # the critical speeds inside the range, from a Campbell diagram over it
    if res.speeds.size > 1 and res.speeds[-1] > 0:
        grid = np.linspace(max(res.speeds[0], 1e-3), res.speeds[-1], 25)
        crit = [w for w in campbell(rotor, grid, 8).critical_speeds if res.speeds[0] <= w <= res.speeds[-1]]
    else:
        crit = []
    doc = {"speeds": res.speeds.tolist(), "unbalance": {"node": a.node, "magnitude": a.magnitude, "phase": a.phase},
           "unbalances": [{"node": n, "magnitude": me, "phase": ph} for n, me, ph in unb],
           "probes": [], "critical_speeds": crit}
    for n in probes:
        p = res.probe(n)
        doc["probes"].append({"node": p["node"],
                              "x": {k: v.tolist() for k, v in p["x"].items()},
                              "y": {k: v.tolist() for k, v in p["y"].items()},
                              "major_axis": p["major_axis"].tolist(),
                              "amplification": _peaks(rotor, unb, n, crit)})
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        doc["csv"] = os.path.join(a.out, "unbalance.csv")
        _unbalance_csv(doc, doc["csv"], u)
        doc["plot"] = plot_bode(doc, os.path.join(a.out, "unbalance.png"), u)
    return doc if a.json else _unbalance_text(a, res, doc, u)


def _peaks(rotor, unbalances, node, criticals) -> list:
    """API 684's amplification factor at each peak of the probe's response
    near the critical speeds, from the model (refined, whatever the speed
    grid): one entry per distinct peak, with the critical speeds it
    answers (a backward and a forward crossing can share one peak; a
    critical speed the unbalance does not excite has none)."""
    from .physics import amplification_from_model
    out = []
    for w in criticals:
        amp = amplification_from_model(rotor, unbalances, node, w)
        if amp["peak_speed"] is None:
            continue
        same = [o for o in out if abs(o["peak_speed"] - amp["peak_speed"]) <= 1e-6 * amp["peak_speed"]]
        if same:
            same[0]["critical_speeds"].append(w)
            continue
        amp["critical_speeds"] = [w]
        del amp["critical_speed"]
        out.append(amp)
    return out


def plot_bode(doc, path, unit=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    u = unit or Unit()
    sp = u.show(np.array(doc["speeds"]))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for p in doc["probes"]:
        a1.semilogy(sp, p["major_axis"], label=f"node {p['node']} major axis")
        a1.semilogy(sp, p["x"]["amplitude"], "--", lw=0.8, label=f"node {p['node']} x")
        a2.plot(sp, np.degrees(np.unwrap(p["x"]["phase"])), label=f"node {p['node']} x")
    for w in doc["critical_speeds"]:
        for ax in (a1, a2):
            ax.axvline(u.show(w), color="r", lw=0.6, ls=":")
    a1.set_ylabel("amplitude (m, 0-peak)")
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel(f"speed Ω ({u.name})")
    a1.set_title("unbalance response (dotted: critical speeds)")
    a1.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def unbalance_spec(text):
    """NODE:ME:PHASE (m e in kg m, phase in rad)."""
    v = _floats(text, (3,), "NODE:ME:PHASE")
    if v[1] < 0:
        raise argparse.ArgumentTypeError(f"--unbalance {text!r}: m e must be non-negative")
    return _node(v[0], text), v[1], v[2]


def simulate_rotor_args(p):
    """`fracdamp simulate --model rotor`: the rotor flags of `campbell` (its
    --bearing, parsed by the model; --k/--c/--alpha and the geometry are
    shared with the shaft) and the run's."""
    from ...cliargs import finite
    p.add_argument("--disk", action="append", type=disk_spec, default=[], metavar="NODE:M:ID:IP",
                   help="rotor: a rigid disk; repeatable")
    p.add_argument("--no-rotary-inertia", action="store_true")
    p.add_argument("--no-gyroscopic", action="store_true")
    p.add_argument("--rotor", default=None, metavar="FILE.yaml",
                   help="rotor: the rotor from a rotor file (docs/rotor_file.md; its unbalances and probes "
                        "unless --unbalance, --probe are given)")
    p.add_argument("--unbalance", action="append", type=unbalance_spec, default=[], metavar="NODE:ME:PHASE",
                   help="rotor: an unbalance m e (kg m) at a phase (rad); repeatable")
    p.add_argument("--speed", type=finite("speed"), default=None, help="rotor: constant speed (rad/s)")
    p.add_argument("--speed-profile", default=None, metavar="T0:W0,T1:W1,...",
                   help="rotor: speed (rad/s) through these times (s), linear between")
    p.add_argument("--probe", type=int, action="append", default=None, help="rotor: node to record; repeatable")
    p.add_argument("--band", type=finite("band"), default=20.0,
                   help="rotor: speed band (rad/s) of the step maps of a changing speed")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="rotor: the orbit at each probe and its amplitude against speed, beside the steady response")


def cmd_simulate_rotor(a):
    from .stepping import ROTOR_SUBSTEPS, RotorPlant, SpeedProfile
    if a.case is not None:
        raise ValueError("--case is the shaft's seismic test, not a rotor run")
    if (a.speed is None) == (a.speed_profile is None):
        raise ValueError("--model rotor needs one of --speed W or --speed-profile T0:W0,T1:W1,...")
    a.bearing = [rotor_bearing_spec(b) for b in a.bearing] if a.bearing else None
    rf = rotor_file(a)
    rotor = rf.rotor if rf is not None else rotor_from(a)
    if rf is not None and not a.unbalance:          # the file's unbalances and probes unless given
        a.unbalance = rf.unbalances
    profile = SpeedProfile.constant(a.speed) if a.speed is not None else SpeedProfile.parse(a.speed_profile)
    probes = a.probe or ([n for _name, n, _angle in rf.probes] if rf is not None and rf.probes else None) \
        or [rotor.n_nodes // 2]
    probes = list(dict.fromkeys(probes))
    for n in [*probes, *(u[0] for u in a.unbalance)]:
        rotor.node_index(n)                             # ValueError naming a node not on the rotor
    plant = RotorPlant(rotor, a.unbalance, profile, dt=a.t_end / a.steps,
                       substeps=ROTOR_SUBSTEPS if a.substeps is None else a.substeps,
                       history=a.history, form=a.form, band=a.band)
    run = plant.run(a.t_end, probes)
    doc = {"t": run.t.tolist(), "speed": run.speed.tolist(),
           "probes": [{"node": n, "x": run.probes[rotor.node_index(n)][0].tolist(),
                       "y": run.probes[rotor.node_index(n)][1].tolist()} for n in probes]}
    if a.plot:
        doc["plot"] = plot_rotor_run(rotor, a.unbalance, run, probes, a.plot)
    if a.out:
        cols = [run.t, run.speed] + [c for n in probes for c in run.probes[rotor.node_index(n)]]
        head = "t_s speed_rad_s " + " ".join(f"x{n}_m y{n}_m" for n in probes)
        np.savetxt(a.out, np.column_stack(cols), header=head, comments="")
    if a.json:
        return doc
    every = max(1, len(run.t) // a.rows)
    lines = [f"rotor: {len(rotor.bearings)} bearings, {len(rotor.disks)} disks, {len(a.unbalance)} unbalances; "
             f"{plant.maps_built} step maps built",
             f"{'t (s)':>10} {'speed (rad/s)':>14} " + " ".join(f"{f'x{n} (m)':>14} {f'y{n} (m)':>14}" for n in probes)]
    for i in range(0, len(run.t), every):
        vals = " ".join(f"{run.probes[rotor.node_index(n)][0][i]:14.6e} {run.probes[rotor.node_index(n)][1][i]:14.6e}"
                        for n in probes)
        lines.append(f"{run.t[i]:10.5g} {run.speed[i]:14.6g} {vals}")
    return "\n".join(lines)


def plot_rotor_run(rotor, unbalances, run, probes, path):
    """Left: the orbit at each probe (the last 0.5 s); right: its radius's
    envelope against speed (a run-up) or time (a constant speed), with the
    steady response's semi-major axis at the same speeds (dashed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .physics import unbalance_response
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4.2))
    dt = run.t[1] - run.t[0] if run.t.size > 1 else 1.0
    win = max(1, int(round(0.05 / dt)))
    ends = np.arange(win, run.t.size + 1, win)
    varying = run.speed.max() > run.speed.min()
    axis = run.speed[ends - 1] if varying else run.t[ends - 1]
    steady = unbalance_response(rotor, unbalances, run.speed[ends - 1]) if unbalances else None
    tail = run.t >= run.t[-1] - 0.5
    for n in probes:
        x, y = run.probes[rotor.node_index(n)]
        a1.plot(x[tail] * 1e6, y[tail] * 1e6, lw=0.8, label=f"node {n}")
        r = np.hypot(x, y)
        line, = a2.plot(axis, [r[e - win:e].max() * 1e6 for e in ends], lw=1.0, label=f"node {n}")
        if steady is not None:
            a2.plot(axis, steady.probe(rotor.node_index(n))["major_axis"] * 1e6, "--", lw=0.8, color=line.get_color(),
                    label=f"node {n}, steady")
    a1.set_aspect("equal", "datalim")
    a1.set_xlabel("x (µm)")
    a1.set_ylabel("y (µm)")
    a1.set_title("orbit (the last 0.5 s)")
    a1.legend(fontsize=8)
    a2.set_xlabel("speed Ω (rad/s)" if varying else "t (s)")
    a2.set_ylabel("orbit radius, envelope (µm)")
    a2.set_title("run-up against the steady response" if varying else "orbit radius")
    a2.legend(fontsize=8)
    fig.tight_layout()
    if os.path.dirname(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _fractional_spec(text):
    tag, sep, alpha = text.rpartition(":")
    try:
        return tag, float(alpha)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected TAG:ALPHA, got {text!r}") from None


def cmd_rotor_import(a):
    from .ross_file import import_ross, write_rotor_file
    from .rotorfile import read_rotor
    doc = import_ross(a.source, dict(a.fractional))
    rf = read_rotor(doc, f"{a.source} as a rotor file")      # it must make a rotor before it is written
    write_rotor_file(doc, a.out, os.path.basename(a.source))
    r = rf.rotor
    summary = {"out": a.out, "nodes": r.n_nodes, "elements": r.geom.elements, "disks": len(r.disks),
               "bearings": len(r.bearings), "speed_dependent": r.speed_dependent}
    if a.json:
        return summary
    return (f"wrote {a.out}: {r.geom.elements} elements, {r.n_nodes} nodes, {len(r.disks)} disks, "
            f"{len(r.bearings)} bearings and seals" + (" (speed-dependent)" if r.speed_dependent else ""))


def cmd_rotor_export(a):
    from .ross_file import rotor_to_ross, write_atomic
    from .rotorfile import load_rotor
    write_atomic(a.out, rotor_to_ross(load_rotor(a.source), os.path.basename(a.source)))
    return {"out": a.out} if a.json else f"wrote {a.out}"


def cmd_rotor_static(a):
    from .physics import static_deflection
    from .rotorfile import load_rotor
    rf = load_rotor(a.source)
    names = dict(rf.bearing_names)
    supports = [n for n, _b in rf.rotor.bearings if n not in set(rf.seals)]
    st = static_deflection(rf.rotor, supports)
    doc = {"nodes_x_m": st.nodes_x.tolist(), "displacement_y_m": st.displacement_y.tolist(),
           "bearing_loads_N": {names.get(n, f"node {n}"): v for n, v in st.loads.items()}, "weight_N": st.weight}
    if a.json:
        return doc
    k = int(np.argmax(np.abs(st.displacement_y)))
    lines = [f"static deflection under gravity (supports rigid at {', '.join(doc['bearing_loads_N'])}): "
             f"weight {st.weight:.6g} N, largest deflection {st.displacement_y[k]:.6g} m at node {k} "
             f"({st.nodes_x[k]:.6g} m)"]
    lines += [f"  {name}: {v:.6g} N" for name, v in doc["bearing_loads_N"].items()]
    return "\n".join(lines)


def cmd_rotor_modes(a):
    """The modes of a rotor file at one speed, with their shapes: x and y of
    each node (real and imaginary parts, the largest translation 1), as
    CSV and a plot of each plane and of each node's orbit size."""
    from .rotorfile import load_rotor
    u = Unit(a.speed_unit)
    rf = load_rotor(a.source)
    r = rf.rotor
    ms = r.modes(a.speed * u.f, a.modes, shapes=True)
    x = r.geom.nodes_x
    doc = {"speed": a.speed * u.f, "complete": ms.complete, "nodes_x_m": x.tolist(),
           "modes": [{"omega": m.omega, "log_dec": m.log_dec, "whirl": m.whirl,
                      "x": {"re": m.shape[0::4].real.tolist(), "im": m.shape[0::4].imag.tolist()},
                      "y": {"re": m.shape[1::4].real.tolist(), "im": m.shape[1::4].imag.tolist()}}
                     for m in ms.modes]}
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        path = os.path.join(a.out, "mode_shapes.csv")
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["mode", f"omega ({u.freq})", "log_dec", "whirl", "node", "x (m)", "Re x", "Im x",
                        "Re y", "Im y"])
            for j, (m, d) in enumerate(zip(ms.modes, doc["modes"])):
                for n in range(len(x)):
                    w.writerow([j + 1, u.show(m.omega), m.log_dec, m.whirl, n, x[n], d["x"]["re"][n],
                                d["x"]["im"][n], d["y"]["re"][n], d["y"]["im"][n]])
        doc["csv"] = path
        doc["plot"] = plot_mode_shapes(doc, os.path.join(a.out, "mode_shapes.png"), u)
    if a.json:
        return doc
    lines = [f"modes at {a.speed:g} {a.speed_unit} ({'complete' if ms.complete else 'NOT proven complete'}):"]
    lines += [f"  {j + 1}: {u.show(m.omega):.6g} {u.freq}, δ = {m.log_dec:.4g}, {m.whirl}"
              for j, m in enumerate(ms.modes)]
    if a.out:
        lines.append(f"shapes: {doc['csv']}, {doc['plot']}")
    return "\n".join(lines)


def plot_mode_shapes(doc, path, unit):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x = np.array(doc["nodes_x_m"])
    n = len(doc["modes"])
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.7 * n + 0.6), sharex=True, squeeze=False)
    for ax, m in zip(axes[:, 0], doc["modes"]):
        X = np.array(m["x"]["re"]) + 1j * np.array(m["x"]["im"])
        Y = np.array(m["y"]["re"]) + 1j * np.array(m["y"]["im"])
        ax.plot(x, X.real, "-", label="x (real part)")
        ax.plot(x, Y.real, "--", label="y (real part)")
        major = 0.5 * (np.abs(X + 1j * Y) + np.abs(X - 1j * Y))
        ax.plot(x, major, ":", color="k", lw=0.8, label="orbit semi-major axis")
        ax.set_ylabel(f"{unit.show(m['omega']):.4g} {unit.freq}\n{m['whirl']}", fontsize=8)
        ax.axhline(0, color="0.7", lw=0.5)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("x (m)")
    fig.suptitle(f"mode shapes at {unit.show(doc['speed']):.5g} {unit.name}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def cmd_rotor_ucs(a):
    """The undamped critical speed map of a rotor file (CSV, plot, JSON)."""
    from ...sweep import parse_axis
    from .physics import undamped_critical_map
    from .rotorfile import load_rotor
    u = Unit(a.speed_unit)
    rf = load_rotor(a.source)
    supports = [n for n, _b in rf.rotor.bearings if n not in set(rf.seals)]
    cm = undamped_critical_map(rf.rotor, parse_axis(a.k), a.modes, supports)
    names = dict(rf.bearing_names)
    doc = {"stiffness_N_per_m": cm.stiffness.tolist(), "omega_rad_s": cm.omega.tolist(),
           "crossings": [{"bearing": names.get(n, f"node {n}"), "mode": j, "k_N_per_m": k, "omega_rad_s": w}
                         for n, j, k, w in cm.crossings]}
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        with open(os.path.join(a.out, "ucs.csv"), "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["k (N/m)"] + [f"mode {j + 1} ({u.freq})" for j in range(a.modes)])
            for i, k in enumerate(cm.stiffness):
                w.writerow([k] + [u.show(cm.omega[j, i]) for j in range(a.modes)])
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(7, 4.8))
        for j in range(a.modes):
            ax.loglog(cm.stiffness, u.show(cm.omega[j]), label=f"mode {j + 1}")
        for c in doc["crossings"]:
            ax.plot([c["k_N_per_m"]], [u.show(c["omega_rad_s"])], "kx")
        ax.set_xlabel("support stiffness k (N/m)")
        ax.set_ylabel(f"undamped natural frequency ({u.freq})")
        ax.set_title("undamped critical speed map (x: where a bearing's own k is met)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        doc["plot"] = os.path.join(a.out, "ucs.png")
        fig.savefig(doc["plot"], dpi=110)
        plt.close(fig)
        doc["csv"] = os.path.join(a.out, "ucs.csv")
    if a.json:
        return doc
    lines = [f"undamped critical speed map: {cm.stiffness.size} stiffnesses {cm.stiffness[0]:.3g} .. "
             f"{cm.stiffness[-1]:.3g} N/m, {a.modes} modes"]
    lines += [f"  {c['bearing']}: mode {c['mode']} at k = {c['k_N_per_m']:.4g} N/m, "
              f"{u.show(c['omega_rad_s']):.5g} {u.freq}" for c in doc["crossings"]]
    return "\n".join(lines)


def cmd_rotor_draw(a):
    """The rotor of a file drawn to scale: its sections (outer and inner
    diameters), disks, bearings (seals hatched) and probes."""
    import matplotlib

    from .rotorfile import load_rotor
    matplotlib.use("Agg")
    from matplotlib.patches import Rectangle
    import matplotlib.pyplot as plt
    rf = load_rotor(a.source)
    r, g = rf.rotor, rf.rotor.geom
    x = g.nodes_x
    fig, ax = plt.subplots(figsize=(9, 3.2))
    for e, layers in enumerate(g.per_element):
        for s in layers:
            for sign in (1, -1):
                y0 = s.id / 2 if sign > 0 else -s.od / 2
                ax.add_patch(Rectangle((x[e], y0), x[e + 1] - x[e], (s.od - s.id) / 2, fc="0.75", ec="0.4", lw=0.4))
    top = g.diameter / 2
    tall = top
    for n, d in r.disks:         # a disk's radius from its inertia (a solid disk's: I_p = m R² / 2)
        h = max(math.sqrt(2 * d.ip / d.m) if d.m > 0 and d.ip > 0 else top * 1.2, top * 1.2)
        tall = max(tall, h)
        ax.add_patch(Rectangle((x[n] - 0.006, -h), 0.012, 2 * h, fc="firebrick", ec="k", lw=0.5))
    seals = set(rf.seals)
    for node, name in rf.bearing_names:
        ax.plot([x[node]], [-top * 1.3], marker="^", ms=10, color="0.3" if node in seals else "tab:blue")
        ax.annotate(name, (x[node], -top * 1.3), textcoords="offset points", xytext=(0, -14), ha="center",
                    fontsize=7)
    for name, node, _angle in rf.probes:
        ax.plot([x[node]], [top * 1.3], marker="v", ms=8, color="tab:green")
        ax.annotate(name, (x[node], top * 1.3), textcoords="offset points", xytext=(0, 6), ha="center", fontsize=7)
    ax.set_xlim(x[0] - 0.05 * g.length, x[-1] + 0.05 * g.length)
    ax.set_ylim(-max(tall * 1.15, top * 1.8), max(tall * 1.15, top * 1.8))
    ax.set_aspect("auto")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("radius (m)")
    ax.set_title(f"{os.path.basename(a.source)}: {g.elements} elements, {len(r.disks)} disks, "
                 f"{len(r.bearings)} bearings and seals")
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    plt.close(fig)
    return {"plot": a.out} if a.json else f"wrote {a.out}"


def _vary_spec(text):
    path, sep, axis = text.partition("=")
    if not sep or not path or not axis:
        raise argparse.ArgumentTypeError(f"expected PATH=A:B:N[:log] (bearings.drive_end.k=1e6:1e8:5:log), "
                                         f"got {text!r}")
    return path, axis


def cmd_rotor_sweep(a):
    from ... import sweep
    from .sweep import make_spec
    spec = make_spec(a.source, dict(a.vary), speeds=a.speed, modes=a.modes, criticals=a.criticals,
                     samples=a.samples, seed=a.seed)
    return sweep.run_and_report(spec, a)


def _verb(verbs, name, help, func, source="IN.yaml", out=None, out_help=None):
    """A `fracdamp rotor` verb on a file: its source, --out (required when
    ``out`` names the file it writes; optional when it is a folder, with
    ``out_help``) and --json."""
    q = verbs.add_parser(name, help=help)
    q.add_argument("source", metavar=source)
    if out is not None:
        q.add_argument("--out", required=True, metavar=out)
    elif out_help is not None:
        q.add_argument("--out", default=None, help=out_help)
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=func)
    return q


def register(sub):
    from ...cliargs import finite, sweep_run_args
    p = sub.add_parser("rotor", help="rotor files: import a ROSS rotor, export one for ROSS, static deflection, "
                                     "mode shapes, a drawing")
    verbs = p.add_subparsers(dest="verb", required=True)
    q = _verb(verbs, "modes", "the modes at one speed with their shapes (CSV, plot)", cmd_rotor_modes,
              out_help="folder for mode_shapes.csv and mode_shapes.png")
    q.add_argument("--speed", type=finite("speed"), required=True)
    q.add_argument("--modes", type=int, default=6)
    q.add_argument("--speed-unit", choices=tuple(SPEED_UNITS), default="rad/s")
    q = verbs.add_parser("sweep", help="design maps of a rotor file on Dask: critical speeds, log decrements, "
                                       "AF and separation margins, instability onset, peak response")
    q.add_argument("source", metavar="IN.yaml")
    q.add_argument("--vary", action="append", type=_vary_spec, default=[], metavar="PATH=A:B:N[:log]",
                   help="a number of the rotor file (bearings.<name>.k, disks.0.m, sections.1.od, ...); repeatable")
    q.add_argument("--speed", default="0:1000:21", metavar="A:B:N", help="the speed range (rad/s)")
    q.add_argument("--modes", type=int, default=8)
    q.add_argument("--criticals", type=int, default=4, help="critical speeds kept per point")
    q.add_argument("--samples", type=int, default=0, help="Monte Carlo: this many samples instead of the grid")
    q.add_argument("--seed", type=int, default=0)
    sweep_run_args(q, batch=2, where_example="af_1 < 2.5 and critical_1 > 500")
    q.set_defaults(func=cmd_rotor_sweep)
    q = _verb(verbs, "ucs", "the undamped critical speed map (frequencies against support stiffness)", cmd_rotor_ucs,
              out_help="folder for ucs.csv and ucs.png")
    q.add_argument("--k", default="1e6:1e10:30:log", metavar="A:B:N[:log]", help="support stiffness (N/m)")
    q.add_argument("--modes", type=int, default=4)
    q.add_argument("--speed-unit", choices=tuple(SPEED_UNITS), default="rad/s")
    _verb(verbs, "draw", "the rotor drawn to scale (PNG)", cmd_rotor_draw, out="OUT.png")
    _verb(verbs, "static", "static deflection and bearing loads under gravity (rigid supports)", cmd_rotor_static)
    _verb(verbs, "export", "a rotor file as a TOML file that ROSS 2.3.0's Rotor.load reads", cmd_rotor_export,
          out="OUT.toml")
    q = _verb(verbs, "import", "a ROSS 2.3.0 Rotor.save TOML as a rotor file", cmd_rotor_import, source="IN.toml",
              out="OUT.yaml")
    q.add_argument("--fractional", action="append", type=_fractional_spec, default=[], metavar="TAG:ALPHA",
                   help="make the direct dampers of the ROSS bearing TAG fractional of order ALPHA; repeatable")
    p = sub.add_parser("campbell", help="Campbell diagram, critical speeds and stability of the spinning rotor")
    rotor_args(p)
    p.add_argument("--speed", type=speed_spec, default=speed_spec("0:1000:21"), metavar="A:B:N")
    p.add_argument("--modes", type=int, default=8, help="poles with Im s > 0 per speed")
    p.set_defaults(func=cmd_campbell)
    p = sub.add_parser("unbalance", help="steady unbalance response (Bode) of the spinning rotor")
    rotor_args(p)
    p.add_argument("--node", type=int, default=None, help="node of the unbalance (default: the --rotor file's)")
    p.add_argument("--magnitude", type=finite("magnitude"), default=None, help="m e (kg m)")
    p.add_argument("--phase", type=finite("phase"), default=0.0, help="rad")
    p.add_argument("--speed", type=speed_spec, required=True, metavar="A:B:N")
    p.add_argument("--probe", type=int, action="append", default=None, help="node to report; repeatable")
    p.set_defaults(func=cmd_unbalance)
