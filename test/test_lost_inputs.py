"""Inputs the middleware loses before they arrive (a sender's KEEP_LAST
queue overflowing while the plant cannot take them) are counted from the
subscription's message-lost event: the installed plant over DDS."""
import os
import signal
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosutil import Diag, running_node, spin_until  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("lost")]


def test_inputs_lost_by_the_sender_are_counted(install, tmp_path, ros):
    ns, sent = "/lossy", 3000
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns=ns) as proc:
        d = Diag(ros, f"{ns}/shaft")
        pub = ros.create_publisher(WrenchStamped, f"{ns}/force",
                                   QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                              history=HistoryPolicy.KEEP_LAST))
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and d.values, 30), "no match (hang?)"
        os.kill(proc.pid, signal.SIGSTOP)             # the plant cannot take anything now
        try:
            msg = WrenchStamped()
            msg.header.frame_id = "node_30"
            for k in range(sent):
                msg.wrench.force.y = float(k % 50)
                pub.publish(msg)
            time.sleep(0.5)                           # the stall itself, not a wait for anything
        finally:
            os.kill(proc.pid, signal.SIGCONT)

        def accounted():
            v = d.values
            return v and int(v["inputs_received"]) + int(v["inputs_rejected"]) + int(v["inputs_lost"]) >= sent
        assert spin_until(ros, accounted, 60), f"not every input accounted for: {d.values}"
        v = d.values
        assert int(v["inputs_lost"]) > 0 and int(v["inputs_received"]) < sent
        assert int(v["inputs_received"]) + int(v["inputs_rejected"]) + int(v["inputs_lost"]) == sent, v
        ros.destroy_subscription(d.sub)
