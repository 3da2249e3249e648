"""Benchmark of `model: rotor` in the node, against the planar shaft, each
with its shipped configuration, measured in one run (ratios of the same
machine's same minutes; medians over repeats):

* real time at 1 kHz: late ticks of a 10 s run at constant speed (the
  rotor's probes and the shaft's end displacement both at 1 kHz);
* sim-time speed: the real-time factor reached at real_time_factor 0;
* a run-up (the speed changing at every step): the README's run-up
  (examples/run_up.py, follow mode), its wall time per simulated second,
  and the library's cost per step while the speed changes against at a
  constant speed.

    python bench/bench_rotor_node.py [--repeats 3]    # writes bench/results_rotor_node.json

Needs the environment of scripts/setup.sh (installed package, ROS wheels).
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from installed import CONFIG_DIR, NODE_EXE  # noqa: E402

CFG = {"rotor": os.path.join(CONFIG_DIR, "rotor.yaml"), "shaft": os.path.join(CONFIG_DIR, "shaft.yaml")}


def _run(model, tmp, ns, *params):
    """The node with its shipped file until its run.duration; its last diagnostics and the wall time."""
    args = [NODE_EXE, "--ros-args", "--params-file", CFG[model], "-r", f"__ns:={ns}", "-p", f"mcap.directory:={tmp}",
            "-p", "end_displacement_rate:=1000.0"]
    for p in params:
        args += ["-p", p]
    t0 = time.perf_counter()
    subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600, check=True)
    wall = time.perf_counter() - t0
    from mcap_ros2.reader import read_ros2_messages
    f = max(glob.glob(os.path.join(tmp, "*.mcap")), key=os.path.getmtime)
    last = {}
    for m in read_ros2_messages(f, topics=["/diagnostics"]):
        for st in m.ros_msg.status:
            last = {kv.key: kv.value for kv in st.values}
    return last, wall


def real_time(model, seconds=10.0):
    with tempfile.TemporaryDirectory() as tmp:
        d, _ = _run(model, tmp, f"/rt_{model}", f"run.duration:={seconds}")
    return int(d["late_ticks"])


def sim_time(model, seconds=20.0):
    with tempfile.TemporaryDirectory() as tmp:
        d, _ = _run(model, tmp, f"/fast_{model}", "real_time_factor:=0.0", f"run.duration:={seconds}")
    return float(d["real_time_factor_run"])


def run_up_wall():
    """The README's run-up (8 s of plant time) driven by examples/run_up.py: wall seconds."""
    with tempfile.TemporaryDirectory() as tmp:
        args = [NODE_EXE, "--ros-args", "--params-file", CFG["rotor"], "-r", "__ns:=/ru",
                "-p", f"mcap.directory:={tmp}",
                "-p", "sync.mode:=follow", "-p", "real_time_factor:=0.0", "-p", "run.duration:=8.0"]
        node = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, os.path.join(ROOT, "examples", "run_up.py"), "--namespace", "/ru"],
                       stdout=subprocess.DEVNULL, timeout=600, check=True)
        node.wait(timeout=120)
        return time.perf_counter() - t0


def real_time_run_up(modes_step):
    """A real-time run-up 150 → 350 rad/s (an unstamped speed command 1 s
    into a 6 s run): late ticks and the longest stall, with the modes
    following the speed at ``modes_step``."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    with tempfile.TemporaryDirectory() as tmp:
        args = [NODE_EXE, "--ros-args", "--params-file", CFG["rotor"], "-r", "__ns:=/rtru",
                "-p", f"mcap.directory:={tmp}",
                "-p", "run.duration:=6.0", "-p", f"rotor.modes_speed_step:={modes_step}"]
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        n = rclpy.create_node("rtru_cmd")
        pub = n.create_publisher(JointState, "/rtru/joint_commands",
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        end = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            rclpy.spin_once(n, timeout_sec=0.1)
        time.sleep(1.0)
        pub.publish(JointState(name=["spin"], velocity=[350.0]))
        proc.wait(timeout=120)
        n.destroy_node()
        from mcap_ros2.reader import read_ros2_messages
        f = max(glob.glob(os.path.join(tmp, "*.mcap")), key=os.path.getmtime)
        last = {}
        for m in read_ros2_messages(f, topics=["/diagnostics"]):
            last = {kv.key: kv.value for kv in m.ros_msg.status[0].values}
    return int(last["late_ticks"]), float(last["stall_s"])


def library_step_costs():
    """µs per step of the shipped rotor in the library: at constant speed
    (bulk), while the speed changes (step by step, maps cached), and a new
    speed band's map (s)."""
    from fracdamp_ros.params import build_plant, file_values, plant_config
    plant = build_plant(plant_config(file_values(CFG["rotor"])))
    spin = plant.describe().joint_names.index("spin")
    plant.advance(1000)
    t0 = time.perf_counter()
    plant.advance(5000)
    constant = (time.perf_counter() - t0) / 5000 * 1e6
    plant.command_joints([spin], ["velocity"], [350.0])        # 2 s of ramp: ten bands, each map built once
    t0 = time.perf_counter()
    plant.advance(2000)
    ramp_first = (time.perf_counter() - t0) / 2000 * 1e6
    maps = plant.stepper.maps_built
    plant.command_joints([spin], ["velocity"], [150.0])        # down through the same bands: maps cached
    t0 = time.perf_counter()
    plant.advance(2000)
    ramp_cached = (time.perf_counter() - t0) / 2000 * 1e6
    return {"constant_us": constant, "ramp_us_new_bands": ramp_first, "ramp_us_cached_bands": ramp_cached,
            "map_s": (ramp_first - ramp_cached) * 2000 / 1e6 / max(maps - 1, 1)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    med = statistics.median
    late = {m: [] for m in CFG}
    fast = {m: [] for m in CFG}
    runup, rt_runup = [], {"0.01": [], "1.0": []}
    import rclpy
    rclpy.init()
    for _ in range(a.repeats):            # interleaved: the machine's speed drifts
        for m in CFG:
            late[m].append(real_time(m))
            fast[m].append(sim_time(m))
        runup.append(run_up_wall())
        for step in rt_runup:
            rt_runup[step].append(real_time_run_up(float(step)))
    rclpy.shutdown()
    lib = library_step_costs()
    res = {"date": time.strftime("%Y-%m-%d"), "repeats": a.repeats, "late_runs": late, "sim_time_runs": fast,
           "late_ticks_10s_1kHz": {m: med(v) for m, v in late.items()},
           "sim_time_rtf": {m: med(v) for m, v in fast.items()},
           "sim_time_ratio_rotor_to_shaft": med(fast["rotor"]) / med(fast["shaft"]),
           "run_up_wall_s_per_sim_s": med(runup) / 8.0,
           "real_time_run_up": {step: {"late_ticks": med(r[0] for r in v), "stall_s": med(r[1] for r in v)}
                                for step, v in rt_runup.items()},
           "library": lib,
           "ramp_to_constant_step_cost": lib["ramp_us_cached_bands"] / lib["constant_us"]}
    print(json.dumps(res, indent=1))
    with open(os.path.join(ROOT, "bench", "results_rotor_node.json"), "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
