"""A real-time run-up of the shipped rotor (never a test): 150 → 350 → 150
rad/s at its drive's 100 rad/s², probes at 1 kHz, three times, each beside
a quiet window of the same length at constant speed in the same run; late
ticks and the longest stall (the node's /diagnostics) in each window, with
the step maps of the speed bands built ahead in a worker process
(``rotor.build_ahead``, the default) and built on the simulation thread
(false), interleaved.  Writes bench/results_runup.json.

    python bench/bench_runup.py [--repeats 3]

Needs the environment of scripts/setup.sh (installed package, ROS wheels).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from installed import CONFIG_DIR, NODE_EXE, provenance  # noqa: E402

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_runup.json")


class Rig:
    """One real-time rotor plant and a node that drives it and reads its diagnostics."""

    def __init__(self, ros, ns, ahead: bool, extra=()):
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        self.ros, self.ns = ros, ns
        args = [NODE_EXE, "--ros-args", "--params-file", os.path.join(CONFIG_DIR, "rotor.yaml"), "-r",
                f"__ns:={ns}", "-p", "mcap.enabled:=false", "-p", f"rotor.build_ahead:={str(ahead).lower()}"]
        for x in extra:
            args += ["-p", x]
        self.proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.diag, self.speed = {}, None
        self.subs = [ros.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10),
                     ros.create_subscription(JointState, f"{ns}/shaft_state", self._on_state, 10)]
        self.pub = ros.create_publisher(JointState, f"{ns}/joint_commands", 10)
        self._spin(lambda: self.diag and self.speed is not None and self.pub.get_subscription_count() > 0, 60)

    def _on_diag(self, m):
        for st in m.status:
            if st.hardware_id == f"{self.ns}/shaft":
                self.diag = {kv.key: kv.value for kv in st.values}

    def _on_state(self, m):
        self.speed = m.velocity[-1]

    def _spin(self, pred, timeout):
        import rclpy
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(self.ros, timeout_sec=0.02)
            if pred():
                return
        raise RuntimeError(f"{self.ns}: timed out")

    def counters(self):
        """late_ticks and stall_s after the next diagnostics (1 Hz)."""
        seen = dict(self.diag)
        self._spin(lambda: self.diag != seen, 10)
        return int(self.diag["late_ticks"]), float(self.diag["stall_s"]), self.diag

    def command(self, speed):
        from sensor_msgs.msg import JointState
        m = JointState()
        m.name, m.velocity = ["spin"], [float(speed)]
        self.pub.publish(m)

    def run_up(self):
        self.command(350.0)
        self._spin(lambda: abs(self.speed - 350.0) < 1e-6, 60)
        self.command(150.0)
        self._spin(lambda: abs(self.speed - 150.0) < 1e-6, 60)

    def close(self):
        for s in self.subs:
            self.ros.destroy_subscription(s)
        self.ros.destroy_publisher(self.pub)
        self.proc.send_signal(2)
        self.proc.wait(timeout=30)


def windows(rig, repeats):
    out = []
    for _ in range(repeats):
        l0, s0, _d = rig.counters()
        t0 = time.monotonic()
        rig.run_up()
        length = time.monotonic() - t0
        l1, s1, d = rig.counters()
        time.sleep(length)                  # the quiet window: the same length at constant speed
        l2, s2, d2 = rig.counters()
        out.append({"run_up_s": length, "late_run_up": l1 - l0, "late_quiet": l2 - l1,
                    "stall_s_so_far": s1, "maps_built": int(d2.get("step_maps_built", 0)),
                    "maps_ahead": int(d2.get("step_maps_built_ahead", 0))})
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--param", action="append", default=[], help="a further plant parameter NAME:=VALUE")
    ap.add_argument("--only", choices=("ahead", "on_thread"), default=None)
    a = ap.parse_args()
    import rclpy
    rclpy.init()
    ros = rclpy.create_node("bench_runup")
    res = {**provenance(), "repeats": a.repeats, "rotor": "config/rotor.yaml, 150 -> 350 -> 150 rad/s at 100 rad/s^2",
           "params": a.param}
    try:
        for ahead in (True, False):
            if a.only and a.only != ("ahead" if ahead else "on_thread"):
                continue
            rig = Rig(ros, f"/ru_{'ahead' if ahead else 'here'}", ahead, a.param)
            try:
                rig.counters()                     # past the start
                w = windows(rig, a.repeats)
            finally:
                rig.close()
            res["ahead" if ahead else "on_thread"] = {
                "windows": w, "late_run_up_median": statistics.median(x["late_run_up"] for x in w),
                "late_quiet_median": statistics.median(x["late_quiet"] for x in w)}
    finally:
        ros.destroy_node()
        rclpy.shutdown()
    print(json.dumps(res, indent=1))
    with open(OUT, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
