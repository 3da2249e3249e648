"""How often the 95 % intervals of `fracdamp identify` hold the truth: the
unequal rig of the issue (left 2e4, 300, 0.5; right 1e4, 1000, 0.3; a 20 s
chirp at node 15, fitted per bearing), white output noise of 1 % and 2 %
of the RMS end displacement, ``--draws`` draws each (two processes).
Writes bench/results_identify_coverage.json.

    python bench/bench_identify_coverage.py [--draws 20]
"""
from __future__ import annotations

import argparse
import datetime
import json
from multiprocessing import get_context
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_identify import CASES, chirp_run  # noqa: E402

from fracdamp_ros.analysis.identify import identify  # noqa: E402

NAME = "unequal, force at node 15"
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_identify_coverage.json")


def one(args):
    level, seed = args
    left, right, node, symmetric = CASES[NAME]
    data = chirp_run(left, right, node, 32)
    y0 = data.y.copy()
    rng = np.random.default_rng(1000 + seed)
    data.y = y0 + level * np.sqrt(np.mean(y0 ** 2)) * rng.standard_normal(y0.size)
    res = identify(data, symmetric=symmetric)
    held = {}
    for side, truth in (("left", left), ("right", right)):
        ci = res["bearings"][side]["ci"]
        for q, v in zip(("k", "c", "alpha"), truth):
            held[f"{side}.{q}"] = bool(ci[q][0] <= v <= ci[q][1])
    return level, seed, held


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--draws", type=int, default=20)
    a = ap.parse_args()
    jobs = [(level, seed) for level in (0.01, 0.02) for seed in range(a.draws)]
    with get_context("spawn").Pool(2) as pool:
        results = pool.map(one, jobs)
    out = {"date": datetime.date.today().isoformat(), "case": NAME, "draws": a.draws, "levels": {}}
    for level in (0.01, 0.02):
        rows = [h for lv, _s, h in results if lv == level]
        per = {q: sum(r[q] for r in rows) / len(rows) for q in rows[0]}
        allq = sum(v for r in rows for v in r.values()) / (len(rows) * len(rows[0]))
        out["levels"][f"{level:g}"] = {"coverage": allq, "per_parameter": per}
        print(f"noise {level:.0%}: {allq:.1%} of {len(rows) * len(rows[0])} intervals hold the truth;",
              ", ".join(f"{q} {v:.0%}" for q, v in per.items()), flush=True)
    with open(OUT, "w") as f:
        json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
