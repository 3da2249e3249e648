"""A controller closing the loop through the plant: velocity feedback
F = -gain · dw/dt at one node, dw/dt by finite difference of consecutive
end_displacement samples, each answer stamped with the sample it answers.

Run it beside a plant (same namespace and domain), in free mode or in
lockstep (the plant then waits for every answer: delay exactly zero):

    ros2 run fracdamp_ros shaft_node --ros-args --params-file config/shaft.yaml \\
        -p sync.mode:=lockstep -p end_displacement_rate:=1000.0 -p real_time_factor:=0.0 \\
        -p seismic.start_on_launch:=true
    python examples/velocity_feedback.py --ros-args -p gain:=20.0 -p node:=60 -p period:=0.001

Parameters: gain (N s/m), node (where the force acts), period (s: the
sample period, used for the finite difference so that the law does not
depend on how stamps round), samples (stop after that many answers; 0 =
run until stopped).  The same law offline: fracdamp_ros.core.plant.closed_loop
(see velocity_feedback_law below).
"""
import sys
import time

from geometry_msgs.msg import PointStamped, WrenchStamped
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy


def velocity_feedback_law(gain: float, node: int, period: float):
    """law(t, w) for closed_loop: F = -gain (w_n - w_prev) / Δt, 0 for the
    first sample.  Δt is a whole number of sample periods (one in lockstep;
    more when a real-time controller skipped stale samples), so that the law
    does not depend on how stamps round."""
    prev = []

    def law(t, w):
        if not prev:
            force = 0.0
        else:
            t_prev, w_prev = prev[-1]
            gaps = 1 if t is None or t_prev is None else max(1, round((t - t_prev) / period))
            force = -gain * (w - w_prev) / (gaps * period)
        prev[:] = [(t, w)]
        return {"force": {node: (force, 0.0)}}
    return law


class VelocityFeedback(Node):
    def __init__(self):
        super().__init__("velocity_feedback")
        self.gain = float(self.declare_parameter("gain", 20.0).value)
        self.node_id = int(self.declare_parameter("node", 60).value)
        self.period = float(self.declare_parameter("period", 0.001).value)
        self.limit = int(self.declare_parameter("samples", 0).value)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(WrenchStamped, "force", qos)
        # only the newest sample: a controller that fell behind answers the
        # present, not a backlog (in lockstep there is only ever one pending)
        newest = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(PointStamped, "end_displacement", self.on_sample, newest)
        self.law = velocity_feedback_law(self.gain, self.node_id, self.period)
        self.last = None        # (stamp, answer): a republished sample gets the same answer
        self.answered = 0

    def on_sample(self, m: PointStamped):
        stamp = (m.header.stamp.sec, m.header.stamp.nanosec)
        if self.last is not None and stamp <= self.last[0]:
            if stamp == self.last[0]:
                self.pub.publish(self.last[1])        # the plant is still waiting for it
            return
        force = self.law(stamp[0] + 1e-9 * stamp[1], m.point.y)["force"][self.node_id][0]
        out = WrenchStamped()
        out.header.stamp = m.header.stamp           # the sample it answers: acts over [t_n, t_n+1)
        out.header.frame_id = f"node_{self.node_id}"
        out.wrench.force.y = force
        self.pub.publish(out)
        self.last = (stamp, out)
        self.answered += 1


def main(args=None):
    rclpy.init(args=args)
    node = VelocityFeedback()
    last, said = time.monotonic(), -1
    try:
        while rclpy.ok() and (node.limit == 0 or node.answered < node.limit):
            rclpy.spin_once(node, timeout_sec=0.1)
            if time.monotonic() - last >= 2.0 and node.answered != said:    # progress every 2 s
                last, said = time.monotonic(), node.answered
                node.get_logger().info(f"{node.answered} samples answered")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if rclpy.ok():
            rclpy.get_global_executor().shutdown()   # a wait it stopped in may hold the node's entities
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
