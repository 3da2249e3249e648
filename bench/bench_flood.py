"""Benchmark: a real-time plant under a 10 kHz `force` flood from another
process, against two baselines of the same run: the plant alone, and the
plant beside the same flooder publishing to a topic nobody subscribes to
(the same CPU taken from the machine, no inputs to take).  Late ticks (a
100 Hz publish period missed), the plant's real-time factor and CPU share,
the flood's rate, and whether the last value won; medians of the repeats,
the conditions interleaved.

    python bench/bench_flood.py [--seconds 10] [--repeats 3]   # writes bench/results_flood.json

Needs the environment of scripts/setup.sh (installed package, ROS wheels).
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from installed import NODE_EXE, SHAFT_CONFIG, cpu_seconds, spin_for  # noqa: E402
import rclpy  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HERE = os.path.dirname(os.path.abspath(__file__))
NS = "/benchflood"

FLOODER = os.path.join(HERE, "flooder.py")     # 10 kHz, then 25 N: the last value


class Diagnostics:
    """The plant's newest /diagnostics values, and when they arrived (1 Hz)."""

    def __init__(self, node):
        self.values, self.seen, self.count = {}, 0.0, 0
        node.create_subscription(DiagnosticArray, "/diagnostics", self._cb, 10)

    def _cb(self, m):
        for s in m.status:
            if s.hardware_id == f"{NS}/shaft":
                self.values = {kv.key: kv.value for kv in s.values}
                self.seen, self.count = time.monotonic(), self.count + 1

    def fresh(self, node):
        """The next message's (arrival, late ticks, sim time, inputs received)."""
        n = self.count
        end = time.monotonic() + 30
        while self.count == n and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        v = self.values
        return self.seen, int(v["late_ticks"]), float(v["sim_time_s"]), int(v["inputs_received"])


def window(node, diag, plant_pid, seconds, flood_topic=None):
    """One measured window, between two diagnostics messages: late ticks per
    publish period, real-time factor, the plant's CPU share; with a flooder
    on ``flood_topic`` meanwhile."""
    t0, late0, sim0, rec0 = diag.fresh(node)
    cpu0 = cpu_seconds(plant_pid)
    out = {}
    if flood_topic is None:
        spin_for(node, seconds)
    else:
        fl = subprocess.Popen([sys.executable, FLOODER, flood_topic, str(seconds)]
                              + ([] if flood_topic.endswith("/force") else ["nowait"]),
                              stdout=subprocess.PIPE, text=True)
        while fl.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.05)
        out["flood_rate_hz"] = float(fl.stdout.read().strip().splitlines()[-1])
    t1, late1, sim1, rec1 = diag.fresh(node)
    cpu1 = cpu_seconds(plant_pid)
    wall = t1 - t0
    out.update(late_fraction=(late1 - late0) / (wall * 100), real_time_factor=(sim1 - sim0) / wall,
               plant_cpu=(cpu1 - cpu0) / wall, inputs_received=rec1 - rec0)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    exe, cfg = NODE_EXE, SHAFT_CONFIG
    tmp = tempfile.mkdtemp(prefix="fracdamp-bench-")
    plant = subprocess.Popen([exe, "--ros-args", "--params-file", cfg, "-r", f"__ns:={NS}",
                              "-p", f"mcap.directory:={tmp}", "-p", "mcap.enabled:=false",
                              "-p", "end_displacement_rate:=1000.0"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node("bench_flood")
    diag = Diagnostics(node)
    try:
        end = time.monotonic() + 60
        while not diag.values and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not diag.values:
            raise SystemExit("the plant published no diagnostics in 60 s")
        runs = {"quiet": [], "busy_elsewhere": [], "flood": []}
        for r in range(a.repeats):
            runs["quiet"].append(window(node, diag, plant.pid, a.seconds))
            runs["busy_elsewhere"].append(window(node, diag, plant.pid, a.seconds, "/bench_flood_sink"))
            runs["flood"].append(window(node, diag, plant.pid, a.seconds, f"{NS}/force"))
            print(f"repeat {r + 1}: " + ", ".join(f"{k} late {v[-1]['late_fraction']:.2%}" for k, v in runs.items()),
                  flush=True)
        # the last value wins: 2 s after the flood, the static deflection under 25 N
        from geometry_msgs.msg import PointStamped
        ends = []
        node.create_subscription(PointStamped, f"{NS}/end_displacement", lambda m: ends.append(m.point.y), 10)
        spin_for(node, 2.5)
    finally:
        plant.send_signal(signal.SIGINT)
        plant.wait(timeout=60)
    med = {k: {q: statistics.median(w[q] for w in v) for q in v[0]} for k, v in runs.items()}
    res = {"date": datetime.date.today().isoformat(), "seconds": a.seconds, "repeats": a.repeats,
           "median": med, "runs": runs, "w_end_after_flood_m": ends[-1] if ends else None,
           "late_fraction_flood_minus_busy": med["flood"]["late_fraction"] - med["busy_elsewhere"]["late_fraction"]}
    with open(os.path.join(HERE, "results_flood.json"), "w") as f:
        json.dump(res, f, indent=1)
    for k, m in med.items():
        print(f"{k:15s} late {m['late_fraction']:.3%}  rtf {m['real_time_factor']:.4f}  plant cpu "
              f"{m['plant_cpu']:.0%}" + (f"  flood {m['flood_rate_hz']:.0f} Hz" if "flood_rate_hz" in m else ""))
    print(f"end displacement after the flood: {res['w_end_after_flood_m']}")


if __name__ == "__main__":
    main()
