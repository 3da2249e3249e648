"""Benchmark of the numerical core: step cost against run length for both
fractional histories, eigenmode query time, and the bounded history's error.

    python bench/bench_core.py            # writes bench/results.json

60 elements, Δt = 1 ms, medians over repeats; ratios come from one run.
"""
from __future__ import annotations

import json
import os
import platform
import statistics
import sys
import time

import numpy as np
import scipy

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from fracdamp_ros import __version__  # noqa: E402
from fracdamp_ros.core.eigen import complex_modes  # noqa: E402
from fracdamp_ros.core.fractional import gl_coefficients  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402

BEARING = Bearing(1e4, 1000.0, 0.6)
REPEATS = 7


def soe_step_cost(marks=(10**3, 10**4, 10**5, 10**6)):
    """Median µs per step of advance(1000) after the plant has run `mark` steps."""
    p = ShaftPlant(ShaftGeometry(), BEARING, BEARING, history="soe", substeps=1)
    p.seismic_start(3e-3)
    out, done = {}, 0
    for mark in marks:
        while done < mark:
            n = min(100_000, mark - done)
            p.advance(n)
            done += n
        ts = []
        for _ in range(REPEATS):
            t = time.perf_counter()
            p.advance(1000)
            ts.append((time.perf_counter() - t) / 1000 * 1e6)
            done += 1000
        out[mark] = {"us_per_step": statistics.median(ts), "history_bytes": p.integrator.hist.nbytes()}
    tick = []
    for _ in range(50):
        t = time.perf_counter()
        p.advance(10)
        tick.append((time.perf_counter() - t) * 1e6)
    return out, statistics.median(tick), p.integrator.history_error_bound()


def full_step_cost(marks=(10**3, 10**4, 10**5, 10**6)):
    """Median µs per explicit step of the full-GL integrator at step `mark`
    (the history is filled with `mark` samples first: the cost of one step
    depends only on how many samples it sums)."""
    out = {}
    for mark in marks:
        p = ShaftPlant(ShaftGeometry(), BEARING, BEARING, history="full", substeps=1)
        p.seismic_start(3e-3)
        h = p.integrator.hist
        cap = mark + 1024
        h._z = np.zeros((2, cap))
        h._z[:, :mark] = np.random.default_rng(0).standard_normal((2, mark)) * 1e-6
        h._n = mark
        h._g = np.vstack([gl_coefficients(a, cap + 1) for a in h.alphas])
        ts = []
        for _ in range(REPEATS):
            t = time.perf_counter()
            for _ in range(20):
                p.integrator.step(p.force, p.base)
            ts.append((time.perf_counter() - t) / 20 * 1e6)
        out[mark] = {"us_per_step": statistics.median(ts), "history_bytes": h.nbytes()}
    return out


def soe_vs_full_error(steps=20000):
    res = {}
    for hist in ("full", "soe"):
        p = ShaftPlant(ShaftGeometry(), BEARING, Bearing(2e4, 300.0, 0.35), history=hist, substeps=1)
        p.seismic_start(3e-3)
        p.set_force(20, 5.0)
        res[hist] = (p.advance(steps), p.integrator.history_error_bound())
    df = np.max(np.abs(res["full"][0].bearing_forces - res["soe"][0].bearing_forces))
    dw = np.max(np.abs(res["full"][0].end_displacement - res["soe"][0].end_displacement))
    return {"steps": steps, "max_bearing_force_diff_N": float(df), "max_end_disp_diff_m": float(dw),
            "stated_bound_N": float(res["soe"][1])}


def eigen_times():
    rows = []
    for alpha in (0.3, 0.6, 1.0):
        for c in (50.0, 1000.0, 5000.0):
            shaft = Shaft(ShaftGeometry(), Bearing(1e4, c, alpha))
            complex_modes(shaft, 10)
            ts = []
            for _ in range(REPEATS):
                s = Shaft(ShaftGeometry(), Bearing(1e4, c, alpha))   # fresh: includes undamped basis
                t = time.perf_counter()
                r = complex_modes(s, 10)
                ts.append((time.perf_counter() - t) * 1e3)
            rows.append({"alpha": alpha, "c": c, "ms": statistics.median(ts),
                         "max_iterations": max(m.iterations for m in r.modes),
                         "max_backward_error": max(m.residual for m in r.modes)})
    return rows


def main():
    t0 = time.time()
    soe, tick_us, bound = soe_step_cost()
    full = full_step_cost()
    err = soe_vs_full_error()
    eig = eigen_times()
    res = {
        "date": time.strftime("%Y-%m-%d"),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version(),
                    "numpy": np.__version__, "scipy": scipy.__version__, "fracdamp_ros": __version__},
        "shaft": "60 elements, dt = 1 ms, bearings k=1e4 c=1000 alpha=0.6",
        "soe_step_cost": soe, "soe_tick_10_steps_us": tick_us, "full_step_cost": full,
        "soe_cost_ratio_1e6_vs_1e3": soe[10**6]["us_per_step"] / soe[10**3]["us_per_step"],
        "full_cost_ratio_1e6_vs_1e3": full[10**6]["us_per_step"] / full[10**3]["us_per_step"],
        "history_error": err, "soe_error_bound_N_after_1e6": bound,
        "eigen_10_modes": eig, "wall_s": time.time() - t0,
    }
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_core.json")
    with open(out, "w") as f:
        json.dump(res, f, indent=1, default=str)
    print(f"{'run length':>12} {'SOE us/step':>12} {'SOE bytes':>10} {'full-GL us/step':>16} {'full bytes':>12}")
    for m in soe:
        print(f"{m:12d} {soe[m]['us_per_step']:12.2f} {soe[m]['history_bytes']:10d} "
              f"{full[m]['us_per_step']:16.1f} {full[m]['history_bytes']:12d}")
    print(f"SOE cost ratio step 1e6 / 1e3: {res['soe_cost_ratio_1e6_vs_1e3']:.3f}; "
          f"full GL: {res['full_cost_ratio_1e6_vs_1e3']:.1f}")
    print(f"SOE: a 10-step tick costs {tick_us:.0f} us; real-time factor in bulk "
          f"{1000 / soe[10**6]['us_per_step']:.0f}x")
    print(f"SOE vs full GL over {err['steps']} steps: bearing force diff {err['max_bearing_force_diff_N']:.2e} N "
          f"(stated bound {err['stated_bound_N']:.2e} N), end displacement diff {err['max_end_disp_diff_m']:.2e} m")
    for r in eig:
        print(f"eigen 10 modes alpha={r['alpha']:.1f} c={r['c']:6.0f}: {r['ms']:6.1f} ms "
              f"(max {r['max_iterations']} iterations, backward error {r['max_backward_error']:.1e})")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
