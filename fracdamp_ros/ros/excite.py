"""`ros2 run fracdamp_ros excite`: an excitation for the plant.

    ros2 run fracdamp_ros excite --ros-args -p signal:=chirp -p target:=force -p node:=30 \\
        -p amplitude:=20.0 -p f0:=1.0 -p f1:=200.0 -p duration:=20.0 [-r __ns:=/rig1]

Publishes a signal (``fracdamp_ros.signals``) at ``rate`` on the relative
``force`` (frame ``node_<node>``) or ``base_excitation_stamped`` (two-column
files: y_left, y_right), each message stamped with the ROS time it must act
at and sent ``lead`` seconds ahead; the plant holds each value until the
next (its stamped-input semantics).  Follows /clock with use_sim_time (a
sim-time or lockstep plant).  Exits 0 when done.
"""
from __future__ import annotations

import sys

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time

from ..signals import SIGNALS, samples

TARGETS = ("force", "base")


class Excite(Node):
    def __init__(self):
        super().__init__("excite")
        params = {name: self.declare_parameter(name, default).value for name, default in (
            ("signal", "sine"), ("target", "force"), ("node", 30), ("amplitude", 1.0), ("f0", 1.0),
            ("f1", 100.0), ("duration", 10.0), ("rate", 1000.0), ("lead", 0.05), ("width", 0.001),
            ("period", 1.0), ("seed", 0), ("file", ""), ("scale", 1.0))}
        if params["signal"] not in SIGNALS or params["target"] not in TARGETS:
            raise ValueError(f"signal must be one of {SIGNALS} and target one of {TARGETS}")
        self.params = p = params
        self.tau, self.values = samples(p["signal"], float(p["rate"]), float(p["duration"]),
                                        amplitude=float(p["amplitude"]), f0=float(p["f0"]),
                                        f1=float(p["f1"]), width=float(p["width"]),
                                        period=float(p["period"]), seed=int(p["seed"]), path=p["file"],
                                        scale=float(p["scale"]))
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
        if p["target"] == "force":
            self.pub = self.create_publisher(WrenchStamped, "force", qos)
        else:
            self.pub = self.create_publisher(Vector3Stamped, "base_excitation_stamped", qos)
        self.lead_ns = int(float(p["lead"]) * 1e9)   # sent this far ahead of the time it acts
        self.sent = 0
        self.t_start = None        # ROS time of τ = 0

    def message(self, k: int, stamp_ns: int):
        v = self.values[k]
        if self.params["target"] == "force":
            m = WrenchStamped()
            m.header.frame_id = f"node_{int(self.params['node'])}"
            m.wrench.force.y = float(v)
        else:
            m = Vector3Stamped()
            m.vector.x, m.vector.y = (float(v[0]), float(v[1])) if getattr(v, "ndim", 0) else (float(v), float(v))
        m.header.stamp = Time(nanoseconds=stamp_ns).to_msg()
        return m

    def step(self) -> bool:
        """Send every sample due within ``lead``; False when all are sent."""
        now = self.get_clock().now().nanoseconds
        if self.t_start is None:
            if now == 0 or self.pub.get_subscription_count() == 0:
                return True                  # no clock yet, or no plant yet
            self.t_start = now + self.lead_ns
        while self.sent < self.tau.size:
            stamp = self.t_start + int(round(self.tau[self.sent] * 1e9))
            if stamp - self.lead_ns > now:
                break
            self.pub.publish(self.message(self.sent, stamp))
            self.sent += 1
        return self.sent < self.tau.size


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = Excite()
        tty = sys.stdout.isatty()
        while rclpy.ok() and node.step():
            rclpy.spin_once(node, timeout_sec=0.0005)
            if tty and node.sent % 200 == 0:
                print(f"\rexcite {node.params['signal']}: {node.sent}/{node.tau.size}", end="", flush=True)
        end = node.get_clock().now().nanoseconds + int(0.5e9)   # let the reliable writer deliver
        while rclpy.ok() and node.get_clock().now().nanoseconds < end:
            rclpy.spin_once(node, timeout_sec=0.01)
        if tty:
            print(f"\rexcite {node.params['signal']}: {node.sent}/{node.tau.size} sent")
    except ValueError as e:
        print(f"excite: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
