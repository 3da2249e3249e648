"""Benchmark of `fracdamp identify`: accuracy and time on the issue's
chirp runs, and the bias of a fit through a model of another step.

    python bench/bench_identify.py          # writes bench/results_identify.json

Runs: the integrator (Δt = 1 ms, 32 substeps, SOE history: what the node
steps) driven from rest by a 20 s logarithmic chirp, 1-200 Hz, 20 N, held
per step, 0.5 s of rest before and after; end displacement every step.
Cases: identical bearings (2e4, 300, 0.5) and (1e4, 1000, 0.3) with the
force at mid-span, fitted as one set; unequal bearings with the force at
node 15, fitted per bearing.  Noise: 1 % of the RMS end displacement,
white, over ``SEEDS`` draws (errors: the worst draw; time: the median).

Bias: the same (1e4, 1000, 0.3) run stepped at the paper's single step
(substeps 1), fitted through the stepped model at substeps 1 (the plant as
recorded) and at 64 (near the continuous model with the held input).
"""
from __future__ import annotations

import datetime
import json
import os
import platform
import statistics
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from fracdamp_ros.analysis.identify import RunData, identify  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402
from fracdamp_ros.signals import samples  # noqa: E402

SEEDS = (1, 2, 3)
CASES = {
    "identical (2e4, 300, 0.5)": ((2e4, 300.0, 0.5), (2e4, 300.0, 0.5), 30, True),
    "identical (1e4, 1000, 0.3)": ((1e4, 1000.0, 0.3), (1e4, 1000.0, 0.3), 30, True),
    "unequal, force at node 15": ((2e4, 300.0, 0.5), (1e4, 1000.0, 0.3), 15, False),
}


def chirp_run(left, right, node, substeps):
    geom = ShaftGeometry()
    p = ShaftPlant(geom, dt=1e-3, substeps=substeps,
                   bearings=[(0, Bearing(*left)), (geom.elements, Bearing(*right))])
    _tau, f = samples("chirp", 1000.0, 20.0, amplitude=20.0, f0=1.0, f1=200.0)
    n = f.size + 1000
    u = np.zeros(n)
    u[500:500 + f.size] = f
    y = np.zeros(n)
    for i in range(n - 1):
        p.set_force(node, u[i])
        p.advance(1)
        y[i + 1] = p.end_displacement
    sh = Shaft(geom, bearings=[(0, Bearing()), (geom.elements, Bearing())])   # the fit knows no bearings
    return RunData(sh, ["left", "right"], 1e-3, substeps, [("dof", sh.node_dof(node))], [f"force at node {node}"],
                   u[None], np.arange(n), y)


def errors(res, left, right):
    out = {}
    for side, truth in (("left", left), ("right", right)):
        b = res["bearings"][side]
        out[side] = {"k_pct": 100 * (b["k"] / truth[0] - 1), "c_pct": 100 * (b["c"] / truth[1] - 1),
                     "alpha": b["alpha"] - truth[2],
                     "truth_in_ci": all(b["ci"][q][0] <= v <= b["ci"][q][1]
                                        for q, v in zip(("k", "c", "alpha"), truth))}
    return out


def main():
    rows = {}
    for name, (left, right, node, symmetric) in CASES.items():
        data = chirp_run(left, right, node, 32)
        clean = identify(data, symmetric=symmetric)
        y0 = data.y.copy()
        noisy, times = [], []
        for seed in SEEDS:
            rng = np.random.default_rng(seed)
            data.y = y0 + 0.01 * np.sqrt(np.mean(y0**2)) * rng.standard_normal(y0.size)
            res = identify(data, symmetric=symmetric)
            noisy.append(errors(res, left, right))
            times.append(res["seconds"])
        worst = {side: {q: max((e[side][q] for e in noisy), key=abs) for q in ("k_pct", "c_pct", "alpha")}
                 for side in ("left", "right")}
        rows[name] = {"fit": clean["fit"], "noise_free": errors(clean, left, right),
                      "noise_free_seconds": clean["seconds"], "noisy_worst": worst,
                      "noisy_truth_in_ci": sum(e[s]["truth_in_ci"] for e in noisy for s in ("left", "right")),
                      "noisy_fits": 2 * len(noisy), "noisy_median_seconds": statistics.median(times),
                      "conditioning": clean["conditioning"]}
        print(name, json.dumps(rows[name]), flush=True)
    # the bias of a model of the wrong step
    left = right = (1e4, 1000.0, 0.3)
    data = chirp_run(left, right, 30, 1)
    bias = {}
    for label, s in (("stepped model (substeps 1, as recorded)", 1), ("model at 64 substeps (near continuous)", 64)):
        data.substeps = s
        bias[label] = errors(identify(data, symmetric=True), left, right)["left"]
        print(label, bias[label], flush=True)
    out = {"date": datetime.datetime.now().isoformat(timespec="seconds"), "machine": platform.platform(),
           "cpus": os.cpu_count(), "cases": rows, "bias_at_substeps_1": bias}
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_identify.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print("wrote", path)


if __name__ == "__main__":
    main()
