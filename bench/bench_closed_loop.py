"""Benchmark of a controller in the loop (plant and controller as separate
processes over DDS, the velocity-feedback example):

* real time, end_displacement at 1 kHz: from a sample's stamp to the
  plant's receipt of the force that answers it (median, p99), commands sent
  against commands that reached the plant, CPU share of each process;
  ``--repeats`` runs (the VM is noisy: the summary is the median of the
  runs' figures, every run is kept);
* lockstep at real_time_factor 0: samples per second (the loop as fast as
  it closes) and the same CPU shares.

    python bench/bench_closed_loop.py --seconds 30 --repeats 3    # writes bench/results_closed_loop.json

Needs the environment of scripts/setup.sh (installed package, ROS wheels).
"""
from __future__ import annotations

import argparse
import glob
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
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "bench"))
from installed import NODE_EXE, SHAFT_CONFIG, cpu_seconds  # noqa: E402


def run(exe, cfg, tmp, seconds, extra, ns):
    plant = subprocess.Popen([exe, "--ros-args", "--params-file", cfg, "-r", f"__ns:={ns}",
                              "-p", f"mcap.directory:={tmp}", "-p", "end_displacement_rate:=1000.0",
                              "-p", "seismic.start_on_launch:=true", *extra],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(2.0)                     # discovery, and the plant's first modes
    ctrl = subprocess.Popen([sys.executable, os.path.join(ROOT, "examples", "velocity_feedback.py"),
                             "--ros-args", "-r", f"__ns:={ns}", "-p", "gain:=20.0", "-p", "node:=60"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    c0p, c0c, t0 = cpu_seconds(plant.pid), cpu_seconds(ctrl.pid), time.monotonic()
    time.sleep(seconds)
    cpu_p, cpu_c, wall = cpu_seconds(plant.pid) - c0p, cpu_seconds(ctrl.pid) - c0c, time.monotonic() - t0
    ctrl.send_signal(signal.SIGINT)
    ctrl.wait(timeout=30)
    plant.send_signal(signal.SIGINT)
    plant.wait(timeout=60)
    from mcap_ros2.reader import read_ros2_messages
    f = max(glob.glob(os.path.join(tmp, "*.mcap")), key=os.path.getmtime)
    lat, ends, diag = [], 0, {}
    for m in read_ros2_messages(f, topics=[f"{ns}/force", f"{ns}/end_displacement", "/diagnostics"]):
        if m.channel.topic.endswith("/force"):
            st = m.ros_msg.header.stamp
            lat.append(m.log_time_ns * 1e-9 - (st.sec + 1e-9 * st.nanosec))
        elif m.channel.topic.endswith("/end_displacement"):
            ends += 1
        else:
            for s in m.ros_msg.status:
                if s.hardware_id == f"{ns}/shaft":
                    diag = {kv.key: kv.value for kv in s.values}
    lat.sort()
    return {"seconds": wall, "commands_recorded": len(lat), "samples": ends,
            "inputs_received": int(diag.get("inputs_received", 0)),
            "inputs_applied": int(diag.get("inputs_applied", 0)),
            "inputs_superseded": int(diag.get("inputs_superseded", 0)),
            "late_inputs": int(diag.get("late_inputs", 0)), "sync_timeouts": int(diag.get("sync_timeouts", 0)),
            "latency_ms_median": 1e3 * statistics.median(lat) if lat else None,
            "latency_ms_p99": 1e3 * lat[int(0.99 * (len(lat) - 1))] if lat else None,
            "cpu_plant": cpu_p / wall, "cpu_controller": cpu_c / wall,
            "real_time_factor": float(diag.get("real_time_factor_run", 0.0))}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    exe, cfg = NODE_EXE, SHAFT_CONFIG
    res = {"date": time.strftime("%Y-%m-%d")}
    runs = []
    for i in range(a.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            runs.append(run(exe, cfg, tmp, a.seconds, [], f"/cl_rt{i}"))
            print("real time:", json.dumps(runs[-1]), flush=True)
    res["real_time_runs"] = runs
    res["real_time"] = {k: statistics.median(r[k] for r in runs) for k in runs[0]
                        if all(isinstance(r[k], (int, float)) for r in runs)}
    res["real_time"]["repeats"] = len(runs)
    res["real_time"]["all_received"] = all(r["inputs_received"] == r["commands_recorded"] for r in runs)
    with tempfile.TemporaryDirectory() as tmp:
        res["lockstep"] = run(exe, cfg, tmp, a.seconds, ["-p", "sync.mode:=lockstep", "-p", "real_time_factor:=0.0"],
                              "/cl_ls")
        res["lockstep"]["samples_per_s"] = res["lockstep"]["samples"] / res["lockstep"]["seconds"]
        print("lockstep:", json.dumps(res["lockstep"]), flush=True)
    with open(os.path.join(ROOT, "bench", "results_closed_loop.json"), "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
