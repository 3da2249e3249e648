"""Benchmark of the internal substeps: accuracy of the four seismic cases
against the exact (Laplace-domain) solution, and what the substeps cost.

    python bench/bench_substeps.py          # writes bench/results_substeps.json

Per substep count s: max |w_end - exact| over 1 s at Δt = 1 ms, as % of the
3 mm release; the build of the maps (ms); the cost of an output step in bulk
(advance(1000)) and of single steps (advance(1), what an input between ticks
takes).  Medians over repeats; the ratios come from the same run.
"""
from __future__ import annotations

import datetime
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from fracdamp_ros.core.exact import shaft_exact_response  # noqa: E402
from fracdamp_ros.core.newmark import DEFAULT_SUBSTEPS  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import SEISMIC_CASES, ShaftPlant, run_seismic_case  # noqa: E402

SUBSTEPS = (1, 8, 16, 32, 64, 128)
REPEATS = 5


def accuracy():
    rows = {}
    for case, cfg in SEISMIC_CASES.items():
        b = Bearing(cfg["k"], cfg["c"], cfg["alpha"])
        sh = Shaft(ShaftGeometry(), b, b)
        ref = shaft_exact_response(sh, 1.0, 1e-3, x0=sh.static_deflection(3e-3)).x
        rows[case] = {s: 100 * float(np.max(np.abs(run_seismic_case(case, history="soe", substeps=s)[1][1:] - ref)))
                      / 3e-3 for s in SUBSTEPS}
        print(f"case {case}: " + ", ".join(f"s={s}: {e:.3f} %" for s, e in rows[case].items()), flush=True)
    return rows


def cost():
    b = Bearing(1e5, 50.0, 0.6)
    out = {}
    for s in SUBSTEPS:
        build, bulk, single = [], [], []
        for _ in range(REPEATS):
            t = time.perf_counter()
            p = ShaftPlant(ShaftGeometry(), b, b, dt=1e-3, substeps=s)
            build.append((time.perf_counter() - t) * 1e3)
            p.advance(200)
            t = time.perf_counter()
            p.advance(1000)
            bulk.append((time.perf_counter() - t) / 1000 * 1e6)
            t = time.perf_counter()
            for _ in range(100):
                p.advance(1)
            single.append((time.perf_counter() - t) / 100 * 1e6)
        out[s] = {"build_ms": statistics.median(build), "bulk_us_per_step": statistics.median(bulk),
                  "single_step_us": statistics.median(single), "state_dim": int(p.integrator._prop.dim)}
        print(f"s={s}: {out[s]}", flush=True)
    return out


def main():
    acc = accuracy()
    c = cost()
    d = DEFAULT_SUBSTEPS
    res = {"date": datetime.date.today().isoformat(),
           "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
           "default_substeps": d, "substeps": list(SUBSTEPS),
           "error_pct_of_release": {str(k): {str(s): v for s, v in r.items()} for k, r in acc.items()},
           "cost": {str(s): v for s, v in c.items()},
           "bulk_cost_ratio_default_vs_1": c[d]["bulk_us_per_step"] / c[1]["bulk_us_per_step"],
           "single_cost_ratio_default_vs_1": c[d]["single_step_us"] / c[1]["single_step_us"]}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_substeps.json")
    with open(path, "w") as f:
        json.dump(res, f, indent=1)
    print(f"bulk cost at s={d} / s=1: {res['bulk_cost_ratio_default_vs_1']:.2f}; "
          f"single step: {res['single_cost_ratio_default_vs_1']:.2f}; written {path}")


if __name__ == "__main__":
    main()
