"""Benchmark of the running plant (a separate process over DDS):
late ticks, CPU share, drift of the simulation clock, and the latency from
a `force` message to the first published response.

    python bench/bench_node.py --seconds 600      # writes bench/results_node.json

Needs the environment of scripts/setup.sh (installed package, ROS wheels).
"""
from __future__ import annotations

import argparse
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
from geometry_msgs.msg import PointStamped, WrenchStamped  # noqa: E402
from installed import NODE_EXE, SHAFT_CONFIG, cpu_seconds  # noqa: E402
import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sim_time_mode(exe, cfg, tmp, seconds):
    """Run the node as fast as it can (publishing /clock, MCAP on) and read
    the real-time factor it reached from its last /diagnostics."""
    proc = subprocess.Popen([exe, "--ros-args", "--params-file", cfg, "-r", "__ns:=/benchfast",
                             "-p", f"mcap.directory:={tmp}", "-p", "real_time_factor:=0.0",
                             "-p", f"run.duration:={1e6}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(seconds)
    cpu = cpu_seconds(proc.pid)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    import glob

    from mcap_ros2.reader import read_ros2_messages
    f = max(glob.glob(os.path.join(tmp, "*.mcap")), key=os.path.getmtime)
    last = None
    for m in read_ros2_messages(f, topics=["/diagnostics"]):
        for st in m.ros_msg.status:
            if st.hardware_id == "/benchfast/shaft":
                last = {kv.key: kv.value for kv in st.values}
    return {"seconds": seconds, "real_time_factor": float(last["real_time_factor_run"]),
            "sim_time_s": float(last["sim_time_s"]), "cpu_s": cpu, "mcap": last["mcap_status"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--pulses", type=int, default=1000, help="at most one every 3 s")
    ap.add_argument("--end-rate", type=float, default=1000.0, help="end_displacement_rate (Hz)")
    ap.add_argument("--fast-seconds", type=float, default=20.0,
                    help="then run in sim-time mode (real_time_factor 0) this long; 0 = skip")
    ap.add_argument("--cpu-repeats", type=int, default=3,
                    help="CPU share measured this many times (the first with the pulses; the figure is the median)")
    ap.add_argument("--extra", action="store_true",
                    help="append to results_node.json as an extra run instead of replacing it")
    a = ap.parse_args()
    exe, cfg = NODE_EXE, SHAFT_CONFIG
    tmp = tempfile.mkdtemp(prefix="fracdamp-bench-")
    plant_cmd = [exe, "--ros-args", "--params-file", cfg, "-r", "__ns:=/bench",
                 "-p", f"mcap.directory:={tmp}", "-p", f"end_displacement_rate:={a.end_rate}"]
    proc = subprocess.Popen(plant_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sys.setswitchinterval(5e-4)   # the spin thread stamps arrivals promptly
    rclpy.init()
    node = rclpy.create_node("bench_client")
    last = {}
    diag = {}
    ends = []

    stamps = []

    def on_end(m):
        now = time.monotonic()
        ends.append((now, m.point.y))
        st = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
        if not stamps or now - stamps[-1][0] > 1.0:
            stamps.append((now, st))   # sparse (1 Hz) pairs for the drift
        if len(ends) > 200_000:
            del ends[:100_000]

    def on_diag(m):
        for st in m.status:
            if st.hardware_id == "/bench/shaft":
                diag.update({kv.key: kv.value for kv in st.values})
                last["t"] = time.monotonic()
    node.create_subscription(PointStamped, "/bench/end_displacement", on_end,
                             QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    pub = node.create_publisher(WrenchStamped, "/bench/force", 10)
    # callbacks run on their own thread, so arrival times are taken on arrival
    import threading

    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spin_thread = threading.Thread(target=ex.spin, daemon=True)
    spin_thread.start()
    t_wait = time.monotonic()
    while (not diag or pub.get_subscription_count() == 0) and time.monotonic() - t_wait < 30:
        time.sleep(0.05)
    if not diag:
        sys.exit("the node did not come up")
    late0, steps0, ticks0 = int(diag["late_ticks"]), int(diag["steps"]), int(diag["ticks"])
    wakes0 = int(diag.get("late_wakes", 0))
    stamps.clear()
    wall0, cpu0 = time.monotonic(), cpu_seconds(proc.pid)
    latencies = []
    # 3 s apart: the previous pulse's vibration has decayed by e^-15 (bearing modes decay ~5/s)
    pulse_every = max(a.seconds / max(a.pulses, 1), 3.0)
    next_pulse = wall0 + 1.0
    sign = 1.0
    while time.monotonic() - wall0 < a.seconds:
        time.sleep(0.01)
        if time.monotonic() < next_pulse or len(latencies) >= a.pulses or not ends:
            continue
        msg = WrenchStamped()
        msg.header.frame_id = "node_60"
        msg.wrench.force.y = 50.0 * sign
        k0 = len(ends)
        prev = ends[-1][1]
        t_send = time.monotonic()
        pub.publish(msg)
        # the first message after the send whose increment follows the force
        # (a 50 N step moves the end by 10.8 µm in its first step; the
        # residual vibration of the previous pulse, < 0.01 µm per step)
        found = None
        while found is None and time.monotonic() - t_send < 0.5:
            time.sleep(0.0002)
            for tr, v in ends[k0:]:
                if tr >= t_send and (v - prev) * sign > 5e-6:
                    found = tr
                    break
        if found is not None:
            latencies.append((found - t_send) * 1e3)
        sign = -sign
        next_pulse = time.monotonic() + pulse_every
    wall = time.monotonic() - wall0
    cpu = cpu_seconds(proc.pid) - cpu0
    time.sleep(2.5)          # one more /diagnostics
    late, steps = int(diag["late_ticks"]) - late0, int(diag["steps"]) - steps0
    ticks = int(diag["ticks"]) - ticks0
    # clock drift from end_displacement stamps (sim time) against arrival (wall)
    drift = (stamps[-1][1] - stamps[0][1]) - (stamps[-1][0] - stamps[0][0])
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=30)
    # the CPU share again, the same plant and subscriber without the pulses (the VM is noisy)
    cpu_runs = [cpu / wall]
    for _ in range(a.cpu_repeats - 1):
        p2 = subprocess.Popen(plant_cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t_up = time.monotonic()
        while (not ends or ends[-1][0] < t_up + 1.0) and time.monotonic() - t_up < 30:
            time.sleep(0.1)                      # discovered, its first modes solved, publishing
        c0, w0 = cpu_seconds(p2.pid), time.monotonic()
        time.sleep(min(a.seconds, 60.0))
        cpu_runs.append((cpu_seconds(p2.pid) - c0) / (time.monotonic() - w0))
        p2.send_signal(signal.SIGTERM)
        p2.wait(timeout=30)
    res = {"date": time.strftime("%Y-%m-%d"), "seconds": wall, "steps": steps,
           "late_ticks": late, "publish_periods": int(wall * 100), "ticks": ticks,
           "late_tick_fraction": late / (wall * 100),
           "late_wakes": int(diag.get("late_wakes", 0)) - wakes0,
           "cpu_fraction_of_one_core": statistics.median(cpu_runs), "cpu_runs": cpu_runs,
           "end_displacement_rate_hz": a.end_rate,
           "sim_minus_wall_s": drift, "latency_ms_median": statistics.median(latencies) if latencies else None,
           "latency_ms_p95": sorted(latencies)[int(0.95 * (len(latencies) - 1))] if latencies else None,
           "pulses": len(latencies), "step_cost_us": float(diag["step_cost_us"]),
           "mcap": diag.get("mcap_status")}
    if a.fast_seconds > 0:
        res["sim_time_mode"] = sim_time_mode(exe, cfg, tmp, a.fast_seconds)
    out = os.path.join(ROOT, "bench", "results_node.json")
    if a.extra and os.path.exists(out):
        main_res = json.load(open(out))
        main_res.setdefault("extra_runs", []).append(res)
        res_to_write = main_res
    else:
        res_to_write = res
    with open(out, "w") as f:
        json.dump(res_to_write, f, indent=1)
    for k, v in res.items():
        print(f"{k:28s} {v}")
    ex.shutdown(timeout_sec=2.0)
    spin_thread.join(timeout=5.0)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
