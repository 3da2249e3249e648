"""Benchmark of `fracdamp sweep` on Dask: points per second with 1 and 2
local workers, and the overhead per point against the serial library call.

    python bench/bench_sweep.py        # writes bench/results_sweep.json

A 6 × 6 grid (α × c, k = 1e4), 3 modes and the release response (32
substeps) per point, batches of 4 points per task, on a warm local cluster
(its start-up, about a second, is not counted); medians of 3 runs.  The
serial figure is the same points evaluated one by one in this process
(single-threaded BLAS, as the workers are).
"""
from __future__ import annotations

import datetime
import json
import os
import statistics
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")      # as the Dask workers
os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from fracdamp_ros import sweep  # noqa: E402

SPEC = sweep.make_spec({"alpha": "0.1:1.0:6", "c": "10:2000:6:log", "k": "1e4"}, modes=3)
REPEATS = 3


def main():
    pts = sweep.points(SPEC)
    serial = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        for p in pts:
            sweep.evaluate(p, SPEC)
        serial.append((time.perf_counter() - t) / len(pts))
    res = {"date": datetime.date.today().isoformat(), "cpus": os.cpu_count(), "points": len(pts),
           "batch": 4, "serial_s_per_point": statistics.median(serial)}
    import dask
    from distributed import LocalCluster
    one_thread = {"OMP_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1, "MKL_NUM_THREADS": 1}
    for workers in (1, 2):
        with dask.config.set({"distributed.nanny.pre-spawn-environ": one_thread}), \
                LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                             dashboard_address=None, host="127.0.0.1") as cluster:
            addr = cluster.scheduler_address
            with tempfile.TemporaryDirectory() as d:      # warm-up: imports, first propagators
                sweep.run_sweep(sweep.make_spec({"alpha": "0.5:1:2"}, modes=3), d, scheduler=addr,
                                progress=False)
            rates = []
            for _ in range(REPEATS):
                with tempfile.TemporaryDirectory() as d:
                    t = time.perf_counter()
                    sweep.run_sweep(SPEC, d, scheduler=addr, batch=4, progress=False)
                    rates.append(len(pts) / (time.perf_counter() - t))
        res[f"points_per_s_{workers}_workers"] = statistics.median(rates)
        print(f"{workers} worker(s): {statistics.median(rates):.2f} points/s", flush=True)
    res["speedup_2_vs_1"] = res["points_per_s_2_workers"] / res["points_per_s_1_workers"]
    # with one (warm) worker, what the cluster adds to each point
    res["overhead_s_per_point_1_worker"] = 1 / res["points_per_s_1_workers"] - res["serial_s_per_point"]
    print(f"serial {1e3 * res['serial_s_per_point']:.1f} ms/point; 2 vs 1 workers {res['speedup_2_vs_1']:.2f}x; "
          f"overhead {1e3 * res['overhead_s_per_point_1_worker']:.1f} ms/point")
    with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_sweep.json"), "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
