"""Benchmark: what one 100 Hz tick of a real-time plant costs, and why.

1. The core alone, the shipped shaft (the installed config/shaft.yaml): the tick's
   advance (ten steps, the state formed at the tick, as the node asks for
   it) in a loop, against the same advance followed each time by a 10 ms
   sleep (the node's rhythm), and the bare product with the map T^10 both
   ways: thread CPU per call, medians of the repeats.
2. The node, in this process with its default configuration (MCAP on, a
   scratch folder), 10 s in real time after a 3 s start: the simulation
   thread's CPU per tick, split into the advance, the publishing and the
   waits (each call timed with the thread's CPU clock), and the process's
   share of a core; each repeat in a process of its own.

    python bench/bench_tick.py [--repeats 3] [--seconds 10]   # writes bench/results_tick.json

Part 2 needs the environment of scripts/setup.sh (installed package, ROS wheels).
"""
from __future__ import annotations

import argparse
import collections
import datetime
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time

from installed import SHAFT_CONFIG

HERE = os.path.dirname(os.path.abspath(__file__))


def _per_call(fn, calls: int, sleep_s: float) -> float:
    """Median thread CPU (µs) of fn(), each call followed by sleep_s."""
    cpu = []
    for _ in range(calls):
        t = time.thread_time()
        fn()
        cpu.append(time.thread_time() - t)
        if sleep_s:
            time.sleep(sleep_s)
    return 1e6 * statistics.median(cpu)


def core(repeats: int, calls: int = 300) -> dict:
    from fracdamp_ros.params import build_plant, file_values, plant_config

    plant = build_plant(plant_config(file_values(SHAFT_CONFIG)))
    prop = plant.integrator._propagator()
    T10, X = prop.powers[10][0], prop.pack()
    plant.advance(10, at=[10])
    rows = collections.defaultdict(list)
    for _ in range(repeats):                     # the conditions interleaved
        for sleep_s, tag in ((0.0, "loop"), (0.01, "after_10ms_sleep")):
            rows[f"advance_{tag}_us"].append(_per_call(lambda: plant.advance(10, at=[10]), calls, sleep_s))
            rows[f"map_product_{tag}_us"].append(_per_call(lambda: T10 @ X, calls, sleep_s))
    return {"state_dim": prop.dim, "map_bytes": T10.nbytes, "calls": calls,
            "median": {k: statistics.median(v) for k, v in rows.items()}, "runs": dict(rows)}


def node_run(seconds: float) -> dict:
    """One node run in this process (the --node-run child): per-tick CPU of its parts."""
    from fracdamp_ros.core import plant as plant_mod
    from fracdamp_ros.ros import inbox, simulation

    calls, cpu = collections.Counter(), collections.Counter()

    def timed(cls, name, label):
        f = getattr(cls, name)

        def wrapper(*a, **k):
            t = time.thread_time()
            try:
                return f(*a, **k)
            finally:
                calls[label] += 1
                cpu[label] += time.thread_time() - t
        setattr(cls, name, wrapper)

    timed(simulation.Simulation, "_step", "tick")
    timed(plant_mod.PlantBase, "advance", "advance")
    timed(simulation.Simulation, "_publish_steps", "publish")
    timed(inbox.Inbox, "wait", "wait")
    out = {}

    def measure():
        time.sleep(3.0)                                # started, discovery done
        calls.clear()
        cpu.clear()
        t0, p0 = time.monotonic(), time.process_time()
        time.sleep(seconds)
        wall, proc = time.monotonic() - t0, time.process_time() - p0
        ticks = calls["tick"] or 1
        out.update({f"{k}_us_per_tick": 1e6 * cpu[k] / ticks for k in ("tick", "advance", "publish", "wait")})
        out.update(ticks_per_s=calls["tick"] / wall, waits_per_tick=calls["wait"] / ticks,
                   process_cpu_share=proc / wall)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=measure, daemon=True).start()
    from fracdamp_ros.ros.shaft_node import main
    sys.argv = ["shaft_node", "--ros-args", "--params-file", SHAFT_CONFIG]
    try:
        main()
    except SystemExit:
        pass
    return out


def node(repeats: int, seconds: float) -> dict:
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    env.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
    runs = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as scratch:
            r = subprocess.run([sys.executable, os.path.abspath(__file__), "--node-run", str(seconds)],
                               cwd=scratch, env=env, capture_output=True, text=True, timeout=seconds + 120)
        line = [x for x in r.stdout.splitlines() if x.startswith("{")]
        if r.returncode != 0 or not line:
            raise RuntimeError(f"node run failed ({r.returncode}): {r.stderr[-2000:]}")
        runs.append(json.loads(line[-1]))
    return {"seconds": seconds, "median": {k: statistics.median(r[k] for r in runs) for k in runs[0]}, "runs": runs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--node-run", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.node_run:
        print(json.dumps(node_run(args.node_run)), flush=True)
        return
    res = {"date": datetime.date.today().isoformat(), "repeats": args.repeats,
           "core": core(args.repeats), "node": node(args.repeats, args.seconds)}
    c, n = res["core"]["median"], res["node"]["median"]
    print(f"core, the tick's advance: {c['advance_loop_us']:.0f} µs in a loop, "
          f"{c['advance_after_10ms_sleep_us']:.0f} µs after a 10 ms sleep "
          f"(the map product alone: {c['map_product_loop_us']:.0f} / {c['map_product_after_10ms_sleep_us']:.0f} µs; "
          f"map {res['core']['map_bytes'] / 1e6:.1f} MB)")
    print(f"node, per tick ({n['ticks_per_s']:.0f} ticks/s): simulation thread {n['tick_us_per_tick']:.0f} µs "
          f"(advance {n['advance_us_per_tick']:.0f}, publishing {n['publish_us_per_tick']:.0f}) + waits "
          f"{n['wait_us_per_tick']:.0f} µs ({n['waits_per_tick']:.1f} per tick); "
          f"process {100 * n['process_cpu_share']:.1f} % of a core")
    with open(os.path.join(HERE, "results_tick.json"), "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
