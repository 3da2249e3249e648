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


# ------------------------------------------------------------- the readers
from geometry_msgs.msg import Vector3Stamped, WrenchStamped  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402


@pytest.mark.parametrize("frame", ["", "node_60", "ünïcode_frame"])
def test_read_wrench_and_vector_stamped_equal_rclpy(frame):
    rng = np.random.default_rng(2)
    for ns in STAMPS:
        w = WrenchStamped()
        w.header.stamp, w.header.frame_id = messages.stamp_msg(ns), frame
        vals = rng.standard_normal(6)
        (w.wrench.force.x, w.wrench.force.y, w.wrench.force.z,
         w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z) = vals
        assert messages.read_wrench_stamped(serialize_message(w)) == (
            (w.header.stamp.sec, w.header.stamp.nanosec), frame, tuple(vals))
        v = Vector3Stamped()
        v.header.stamp, v.header.frame_id = messages.stamp_msg(ns), frame
        v.vector.x, v.vector.y, v.vector.z = vals[:3]
        assert messages.read_vector3_stamped(serialize_message(v)) == (
            (v.header.stamp.sec, v.header.stamp.nanosec), frame, tuple(vals[:3]))


@pytest.mark.parametrize("n,dims", [(0, []), (1, []), (2, [("bearing", 2)]), (7, [("x", 7), ("y", 1)])])
def test_read_float64_array_equals_rclpy(n, dims):
    data = np.random.default_rng(3).standard_normal(n).tolist()
    m = Float64MultiArray(data=data)
    m.layout.dim = [MultiArrayDimension(label=label, size=s, stride=s) for label, s in dims]
    m.layout.data_offset = 3
    assert messages.read_float64_array(serialize_message(m)) == tuple(data)


def test_readers_refuse_bytes_that_are_not_their_type():
    w = serialize_message(WrenchStamped())
    with pytest.raises(messages.CdrError):        # cut short
        messages.read_wrench_stamped(w[:-8])
    with pytest.raises(messages.CdrError):        # no encapsulation header
        messages.read_wrench_stamped(b"\x07" + w[1:])
    s = serialize_message(String(data="not a wrench"))
    with pytest.raises(messages.CdrError):
        messages.read_wrench_stamped(s)
    big = serialize_message(Float64MultiArray(data=[1.0, 2.0]))
    lying = big[:12] + (10**6).to_bytes(4, "little") + big[16:]     # a count past the end
    with pytest.raises(messages.CdrError):
        messages.read_float64_array(lying)


def test_shaft_markers_equal_the_message_built_from_objects():
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import MarkerArray
    x = np.linspace(0.0, 1.0, 61)
    mk = messages.LineMarkers(x, 0.04, [0.0, 1.0], "shaft")
    y = np.random.default_rng(4).standard_normal(61) * 0.05
    for ns in STAMPS:
        arr = deserialize_message(mk.build(ns, y).data, MarkerArray)
        assert len(arr.markers) == 3
        assert all(m.header.stamp == messages.stamp_msg(ns) and m.header.frame_id == "shaft" for m in arr.markers)
        line = arr.markers[0]
        assert line.points == [Point(x=float(a), y=float(b), z=0.0) for a, b in zip(x, y)]
        assert line.scale.x == 0.04 and line.ns == "shaft"
        assert [m.pose.position.x for m in arr.markers[1:]] == [0.0, 1.0]
        assert arr.markers[1].pose.position.y == -2.5 * 0.04 and arr.markers[2].scale.z == 0.08
    u = np.zeros(2 * x.size)
    for peak, scale in ((0.05 * 3.1, 0.1 / (0.05 * 3.1)), (1e-5, 100.0)):    # magnified to 0.1 m, at most 100x
        u[0::2] = y / np.max(np.abs(y)) * peak
        line = deserialize_message(mk.drawing(STAMPS[0], u, 0.1).data, MarkerArray).markers[0]
        assert np.allclose([p.y for p in line.points], u[0::2] * scale, rtol=1e-15, atol=0)
