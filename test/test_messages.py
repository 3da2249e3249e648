"""The node's hand-built CDR equals rclpy's serialisation (same length,
same bytes but for alignment padding, which rclpy leaves uninitialised
and this module zeroes) and decodes to the same message with rclpy's own
deserialiser."""
import numpy as np
import pytest

pytest.importorskip("rclpy")
from geometry_msgs.msg import Point, PointStamped  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String  # noqa: E402

from fracdamp_ros.mcap_log.schemas import exact_cdr  # noqa: E402
from fracdamp_ros.ros import messages  # noqa: E402


def same_cdr(ours: bytes, msg) -> bool:
    ref = exact_cdr(msg)
    return len(ours) == len(ref) and all(a == b or a == 0 for a, b in zip(ours, ref))


STAMPS = [0, 1, 999_999_999, 1_797_307_545_686_492_889, 12_345_678_901]


@pytest.mark.parametrize("ns", STAMPS)
def test_point_stamped(ns):
    raw = messages.point_stamped(ns, "shaft", 1.0, -3.25e-4, 0.0)
    m = PointStamped()
    m.header.stamp = messages.stamp_msg(ns)
    m.header.frame_id = "shaft"
    m.point = Point(x=1.0, y=-3.25e-4, z=0.0)
    assert same_cdr(raw.data, m)
    assert deserialize_message(raw.data, PointStamped) == m


@pytest.mark.parametrize("dims", [[("bearing", 2)], [("mode", 10), ("quantity:omega,eta,q,qd,energy", 5)],
                                  [("pole", 0)], [("x", 3), ("y", 1), ("zz", 2)]])
def test_table(dims):
    sizes = [s for _l, s in dims]
    data = np.random.default_rng(0).standard_normal(int(np.prod(sizes)))
    raw = messages.table(dims, data)
    m = Float64MultiArray(data=data.tolist())
    m.layout.dim = [MultiArrayDimension(label=label, size=s, stride=int(np.prod(sizes[i:])))
                    for i, (label, s) in enumerate(dims)]
    assert same_cdr(raw.data, m)
    assert deserialize_message(raw.data, Float64MultiArray) == m


@pytest.mark.parametrize("frame", ["shaft", "", "a_longer_frame"])
def test_joint_state(frame):
    names = [f"{q}_{i}" for i in range(61) for q in ("w", "theta")]
    js = messages.JointStates(names, frame)
    rng = np.random.default_rng(1)
    u, v = rng.standard_normal(122), rng.standard_normal(122)
    for ns in STAMPS:
        raw = js.build(ns, u, v)
        m = JointState(name=names, position=u.tolist(), velocity=v.tolist())
        m.header.stamp = messages.stamp_msg(ns)
        m.header.frame_id = frame
        assert same_cdr(raw.data, m)
        assert deserialize_message(raw.data, JointState) == m


def test_clock_and_string():
    assert same_cdr(messages.clock(STAMPS[3]).data, Clock(clock=messages.stamp_msg(STAMPS[3])))
    for text in ["", "x", '[{"topic": "force", "step": 12}]', "ünïcode"]:
        assert same_cdr(messages.string(text).data, String(data=text))
        assert deserialize_message(messages.string(text).data, String).data == text
