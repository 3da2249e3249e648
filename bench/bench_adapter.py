"""What the ROS adapter costs, as ratios against baselines measured in the
same run (the machine's speed changes from day to day; the ratios do not):

1. **sim-time speed**: the node at real_time_factor 0 with the shipped
   config and MCAP on (steps per second of wall time, from its
   /diagnostics) against the core's own bulk stepping of the same plant
   (``ShaftPlant.advance`` in 1000-step calls, no ROS);
2. **CPU at 1 kHz**: the node publishing end_displacement at 1 kHz (real
   time, MCAP on) against a plain rclpy process publishing PointStamped at
   1 kHz from a timer (each alone, CPU from /proc over the same seconds);
3. **closed-loop delay**: from a sample's stamp to the receipt of the force
   that answers it (the velocity-feedback example as the controller),
   the node against a trivial rclpy plant (a 1 kHz PointStamped timer that
   notes when each answer arrives), answered by the same controller.

Medians over ``--repeats``.  Writes bench/results_adapter.json.

    python bench/bench_adapter.py --seconds 20 --repeats 3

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
import textwrap
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "bench"))
from installed import NODE_EXE, SHAFT_CONFIG, cpu_seconds  # noqa: E402

CONTROLLER = os.path.join(ROOT, "examples", "velocity_feedback.py")

# a trivial rclpy plant: end_displacement at 1 kHz from a timer, stamped in
# ROS time; every force received noted as (receipt - its stamp) in a file
TRIVIAL = textwrap.dedent("""
    import sys, time
    import rclpy
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    rclpy.init()
    n = rclpy.create_node("trivial_plant")
    pub = n.create_publisher(PointStamped, "end_displacement", 10)
    lat = open(sys.argv[1], "w")
    def on_force(m):
        now = n.get_clock().now().nanoseconds * 1e-9
        lat.write(f"{now - (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)}\\n")
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    n.create_subscription(WrenchStamped, "force", on_force, deep)
    k = [0]
    def tick():
        m = PointStamped()
        m.header.stamp = n.get_clock().now().to_msg()
        k[0] += 1
        m.point.y = 1e-6 * (k[0] % 7)
        pub.publish(m)
    n.create_timer(1e-3, tick)
    try:
        rclpy.spin(n)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        lat.close()
""")


def _node(tmp, ns, *params):
    args = [NODE_EXE, "--ros-args", "--params-file", SHAFT_CONFIG, "-r", f"__ns:={ns}", "-p", f"mcap.directory:={tmp}"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _stop(proc):
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)


def _last_diag(tmp, hw):
    from mcap_ros2.reader import read_ros2_messages
    f = max(glob.glob(os.path.join(tmp, "*.mcap")), key=os.path.getmtime)
    last = {}
    for m in read_ros2_messages(f, topics=["/diagnostics"]):
        for st in m.ros_msg.status:
            if st.hardware_id == hw:
                last = {kv.key: kv.value for kv in st.values}
    return last


def core_bulk_steps_per_s(seconds=3.0):
    from fracdamp_ros.params import build_plant, file_values, plant_config
    plant = build_plant(plant_config(file_values(SHAFT_CONFIG)))
    plant.set_force(plant.describe().n_nodes - 1, 10.0)
    plant.advance(1000)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        plant.advance(1000)
        n += 1000
    return n / (time.perf_counter() - t0)


def sim_time_speed(seconds, dt=1e-3):
    """Steps per wall second of the node at real_time_factor 0 (its run
    average, from the clock's start), and that real-time factor."""
    with tempfile.TemporaryDirectory() as tmp:
        proc = _node(tmp, "/ad_fast", "real_time_factor:=0.0")
        time.sleep(seconds)
        _stop(proc)
        rtf = float(_last_diag(tmp, "/ad_fast/shaft")["real_time_factor_run"])
    return rtf / dt, rtf


def cpu_share(cmd_or_proc, seconds, settle=3.0):
    proc = cmd_or_proc
    time.sleep(settle)                       # discovery, the first modes, publishing
    c0, w0 = cpu_seconds(proc.pid), time.monotonic()
    time.sleep(seconds)
    share = (cpu_seconds(proc.pid) - c0) / (time.monotonic() - w0)
    _stop(proc)
    return share


def closed_loop_delay(seconds, trivial: bool):
    with tempfile.TemporaryDirectory() as tmp:
        ns = "/ad_cl_t" if trivial else "/ad_cl_n"
        lat_file = os.path.join(tmp, "lat.txt")
        if trivial:
            plant = subprocess.Popen([sys.executable, "-c", TRIVIAL, lat_file, "--ros-args", "-r", f"__ns:={ns}"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        else:
            plant = _node(tmp, ns, "end_displacement_rate:=1000.0", "seismic.start_on_launch:=true")
        time.sleep(2.0)
        ctrl = subprocess.Popen([sys.executable, CONTROLLER, "--ros-args", "-r", f"__ns:={ns}", "-p", "gain:=20.0",
                                 "-p", "node:=60"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(seconds)
        _stop(ctrl)
        _stop(plant)
        if trivial:
            lat = [float(x) for x in open(lat_file) if x.strip()]
        else:
            from mcap_ros2.reader import read_ros2_messages
            f = max(glob.glob(os.path.join(tmp, "*.mcap")), key=os.path.getmtime)
            lat = [m.log_time_ns * 1e-9 - (m.ros_msg.header.stamp.sec + 1e-9 * m.ros_msg.header.stamp.nanosec)
                   for m in read_ros2_messages(f, topics=[f"{ns}/force"])]
    return 1e3 * statistics.median(lat) if lat else float("nan"), len(lat)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    rows = []
    for i in range(a.repeats):
        core = core_bulk_steps_per_s()
        node_speed, rtf = sim_time_speed(a.seconds)
        with tempfile.TemporaryDirectory() as tmp:
            cpu_node = cpu_share(_node(tmp, f"/ad_cpu{i}", "end_displacement_rate:=1000.0"), a.seconds)
        cpu_plain = cpu_share(subprocess.Popen([sys.executable, "-c", TRIVIAL, os.devnull, "--ros-args", "-r",
                                                f"__ns:=/ad_plain{i}"], stdout=subprocess.DEVNULL,
                                               stderr=subprocess.DEVNULL), a.seconds)
        d_node, n_node = closed_loop_delay(a.seconds, trivial=False)
        d_triv, n_triv = closed_loop_delay(a.seconds, trivial=True)
        rows.append({"core_bulk_steps_per_s": core, "node_sim_time_steps_per_s": node_speed,
                     "node_real_time_factor": rtf, "sim_speed_ratio": node_speed / core,
                     "cpu_node_1khz": cpu_node, "cpu_plain_rclpy_1khz": cpu_plain, "cpu_ratio": cpu_node / cpu_plain,
                     "delay_ms_node": d_node, "delay_ms_trivial": d_triv, "delay_ratio": d_node / d_triv,
                     "answers_node": n_node, "answers_trivial": n_triv})
        print(json.dumps(rows[-1]), flush=True)
    res = {"date": time.strftime("%Y-%m-%d"), "seconds": a.seconds, "repeats": a.repeats, "runs": rows,
           "median": {k: statistics.median(r[k] for r in rows) for k in rows[0]}}
    with open(os.path.join(ROOT, "bench", "results_adapter.json"), "w") as f:
        json.dump(res, f, indent=1)
    for k, v in res["median"].items():
        print(f"{k:28s} {v:.4g}")


if __name__ == "__main__":
    main()
