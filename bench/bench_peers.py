"""Side by side with the tools an engineer would otherwise use, in the
benchmark's own environment (never a test dependency):

* ROSS (ross-rotordynamics): modal analysis and time response of the same
  60-element shaft on viscous bearings (α = 1): frequencies and time per step.
* pycaputo: the fractional oscillator m x'' + c D^½ x + k x = 0 (x0 = 1), as
  the commensurate order-½ system [x, D^½x, x', D^{3/2}x], at equal accuracy
  against the exact inverse-Laplace solution: wall time compared.

    bench/run_peers.sh        # creates .venv-bench with the peers, runs this
"""
from __future__ import annotations

import json
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from fracdamp_ros.core.eigen import complex_modes  # noqa: E402
from fracdamp_ros.core.oscillator import OscillatorParams, exact_response, response  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_peers.json")


def _median_time(fn, repeats=5):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def vs_ross():
    import ross as rs
    g = ShaftGeometry()
    k, c = 1e4, 50.0
    steel = rs.Material(name="steel_fracdamp", rho=g.density, E=g.youngs_modulus, G_s=g.youngs_modulus / 2.6)
    le = g.length / g.elements
    shaft = [rs.ShaftElement(L=le, idl=0.0, odl=g.diameter, material=steel, shear_effects=False,
                             rotary_inertia=False, gyroscopic=False) for _ in range(g.elements)]
    bearings = [rs.BearingElement(n=0, kxx=k, cxx=c),
                rs.BearingElement(n=g.elements, kxx=k, cxx=c)]
    rotor = rs.Rotor(shaft_elements=shaft, bearing_elements=bearings)
    undamped = rs.Rotor(shaft_elements=shaft, bearing_elements=[
        rs.BearingElement(n=0, kxx=k, cxx=0.0), rs.BearingElement(n=g.elements, kxx=k, cxx=0.0)])
    nm = 10
    shaft_ours = Shaft(g, Bearing(k, c, 1.0))
    lam0, _ = shaft_ours.undamped_modes()
    w_ours = np.sqrt(lam0[:nm])
    ours = complex_modes(shaft_ours, nm)

    def nearest(values, targets):
        # ROSS has 6 dofs a node (two bending planes, axial, torsion): pick, for
        # each of our planar bending modes, the nearest ROSS frequency
        v = np.sort(np.asarray(values))
        return np.array([v[np.argmin(np.abs(v - x))] for x in targets])
    wn_pairs = nearest(undamped.run_modal(speed=0.0, num_modes=6 * nm).wn, w_ours)
    modal = rotor.run_modal(speed=0.0, num_modes=6 * nm)
    wd_pairs = nearest(modal.wd, ours.omega)
    # fresh objects each time: both sides assemble and solve (ROSS caches results)
    t_modal_ross = _median_time(lambda: rs.Rotor(shaft_elements=shaft, bearing_elements=bearings)
                                .run_modal(speed=0.0, num_modes=4 * nm), 3)
    t_modal_ours = _median_time(lambda: complex_modes(Shaft(g, Bearing(k, c, 1.0)), nm), 5)
    # time response: impulse-like force at the right end, 1 ms steps
    n_steps = 2000
    t = np.arange(n_steps) * 1e-3
    ndof = rotor.ndof
    F = np.zeros((n_steps, ndof))
    dof_y_end = rotor.number_dof * g.elements + 1     # y of the last node
    F[:, dof_y_end] = 10.0
    res = {}
    try:
        tr = _median_time(lambda: rotor.run_time_response(0.0, F, t, method="newmark"), 3)
        res["ross_newmark_s"] = tr
        res["ross_us_per_step"] = tr / n_steps * 1e6
    except TypeError:
        tr = _median_time(lambda: rotor.run_time_response(0.0, F, t), 3)
        res["ross_default_s"] = tr
        res["ross_us_per_step"] = tr / n_steps * 1e6
    plant = ShaftPlant(g, Bearing(k, c, 1.0), dt=1e-3, substeps=1)
    plant.set_force(g.elements, 10.0)
    plant.advance(10)

    def ours_run():
        p = ShaftPlant(g, Bearing(k, c, 1.0), dt=1e-3, substeps=1)
        p.set_force(g.elements, 10.0)
        p.advance(n_steps)
    tours = _median_time(ours_run, 5)
    res.update({
        "ross_version": rs.__version__, "ross_dofs": int(rotor.ndof), "ours_dofs": int(shaft_ours.N),
        "omega_undamped_ours": w_ours.tolist(),
        "omega_n_ross": wn_pairs.tolist(),
        "omega_undamped_rel_diff": (w_ours / wn_pairs - 1).tolist(),
        "omega_r_ours_complex": ours.omega.tolist(),
        "omega_d_ross": wd_pairs.tolist(),
        "modal_time_ross_s": t_modal_ross, "modal_time_ours_s": t_modal_ours,
        "ours_us_per_step_incl_build": tours / n_steps * 1e6,
        "time_response_steps": n_steps,
    })
    return res


def vs_pycaputo():
    from pycaputo.controller import make_fixed_controller
    from pycaputo.derivatives import CaputoDerivative
    from pycaputo.fode import caputo
    from pycaputo.stepping import evolve
    m, c, k, T = 1.0, 1.0, 1.0, 20.0
    p = OscillatorParams(m, c, k, 0.5)
    t_chk = np.linspace(1.0, T, 20)
    ref = exact_response(p, t_chk, "ic", x0=1.0)

    def rhs(t, y):
        # y = [x, D^½ x, x', D^{3/2} x]; D^½ y_i = y_{i+1}, D^½ y_3 = x''
        return np.array([y[1], y[2], y[3], (-c * y[1] - k * y[0]) / m])

    def run_pycaputo(dt):
        st = caputo.PECE(ds=(CaputoDerivative(0.5),) * 4,
                         control=make_fixed_controller(dt, tstart=0.0, tfinal=T),
                         source=rhs, y0=(np.array([1.0, 0.0, 0.0, 0.0]),), corrector_iterations=1)
        ts, xs = [0.0], [1.0]
        for ev in evolve(st):
            if hasattr(ev, "y"):
                ts.append(ev.t)
                xs.append(ev.y[0])
        return np.interp(t_chk, ts, xs)

    def run_ours(dt):
        r = response(p, "ic", x0=1.0, dt=dt, t_end=T, history="soe", substeps=1)
        return np.interp(t_chk, r.t, r.x)

    rows = []
    for name, fn, dts in (("pycaputo PECE", run_pycaputo, (0.1, 0.05, 0.025, 0.0125, 0.00625)),
                          ("fracdamp Newmark-GL (SOE)", run_ours, (0.02, 0.01, 5e-3, 2.5e-3, 1.25e-3, 6.25e-4))):
        for dt in dts:
            x = fn(dt)
            err = float(np.max(np.abs(x - ref)))
            tm = _median_time(lambda fn=fn, dt=dt: fn(dt), 3)
            rows.append({"solver": name, "dt": dt, "max_error": err, "wall_s": tm})
    # equal accuracy: interpolate each solver's wall time at the target error
    target = 1e-3
    eq = {}
    for name in {r["solver"] for r in rows}:
        rr = sorted((r for r in rows if r["solver"] == name), key=lambda r: r["max_error"])
        errs = np.log([r["max_error"] for r in rr])
        times = np.log([r["wall_s"] for r in rr])
        if errs.min() <= math.log(target) <= errs.max():
            eq[name] = float(np.exp(np.interp(math.log(target), errs, times)))
    from importlib.metadata import version
    return {"pycaputo_version": version("pycaputo"), "rows": rows,
            "target_error": target, "wall_s_at_target": eq}


def main():
    out = {"date": time.strftime("%Y-%m-%d")}
    for name, fn in (("ross", vs_ross), ("pycaputo", vs_pycaputo)):
        try:
            out[name] = fn()
        except ImportError as e:
            out[name] = {"skipped": f"not installed: {e}"}
        print(name, json.dumps(out[name], indent=1, default=float)[:3000])
    with open(OUT, "w") as f:
        json.dump(out, f, indent=1, default=float)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
