"""joint_commands (sensor_msgs/JointState): an effort on w_<n> is a force at
node n, on theta_<n> a moment, the joints not named keep their loads; bad
messages are rejected and counted.  The installed plant over DDS, in follow
mode (every input at its stamp's step), against the library."""
import json

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosutil import recorded, running_node, spin_until, stamp  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from fracdamp_ros.core.newmark import DEFAULT_SUBSTEPS  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("joints")]
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _joints(t, names, efforts):
    m = JointState()
    m.header.stamp = stamp(t)
    m.name = list(names)
    m.effort = [float(e) for e in efforts]
    return m


def test_joint_efforts_act_as_the_same_force_and_moment(install, tmp_path, ros):
    """200 steps: w_30 a ramp of forces from step 0, theta_30 a moment from
    step 50 (w_30 kept), then w_30 alone again from step 120 (the moment
    kept); five bad messages between.  The recording equals the library's
    run of the same set_force calls, and the bad ones are counted."""
    ns = "/joints"
    n = 200
    force = np.linspace(0.0, 40.0, n)
    with running_node(install, tmp_path, ros, "sync.mode:=follow", "sync.inputs:=[joint_commands]",
                      "end_displacement_rate:=1000.0", "real_time_factor:=0.0", "run.duration:=0.2", ns=ns) as proc:
        ends = []
        ros.create_subscription(PointStamped, f"{ns}/end_displacement", lambda m: ends.append(m), RELIABLE)
        pub = ros.create_publisher(JointState, f"{ns}/joint_commands", RELIABLE)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and ends, 30), "no match (hang?)"
        bad = [_joints(0.0005, ["w_30"], []),                # no effort
               _joints(0.0005, ["w_99"], [1.0]),             # no such joint
               _joints(0.0005, ["w_30", "w_30"], [1.0, 2.0]),
               _joints(0.0005, ["w_30"], [float("nan")]),
               _joints(0.0005, ["theta_30"], [1e9])]          # beyond limits.max_moment
        for k in range(n):
            if k == 1:
                for m in bad:
                    pub.publish(m)
            if k < 50 or k >= 120:
                pub.publish(_joints(k * 1e-3, ["w_30"], [force[k]]))
            else:
                pub.publish(_joints(k * 1e-3, ["w_30", "theta_30"], [force[k], 3.0]))
        pub.publish(_joints(n * 1e-3, ["w_30"], [0.0]))      # covers the last step
        assert spin_until(ros, lambda: proc.poll() is not None, 120), "the plant did not reach run.duration (hang?)"
    mcap = next(tmp_path.glob("*.mcap"))
    plant = ShaftPlant(ShaftGeometry(), Bearing(1e4, 50.0, 1.0), dt=1e-3, substeps=DEFAULT_SUBSTEPS)
    ref = [plant.end_displacement]
    for k in range(n):
        plant.set_force(30, force[k], 3.0 if 50 <= k else 0.0)       # the moment is kept after step 120
        ref.append(plant.advance(1).end_displacement[-1])
    got = np.array([m.ros_msg.point.y for m in recorded(mcap, "end_displacement")])
    assert got.size == n + 1
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * np.max(np.abs(ref)))
    applied = [r for m in recorded(mcap, "applied_inputs") for r in json.loads(m.ros_msg.data)]
    assert [r["step"] for r in applied if r["topic"] == "joint_commands"][:n] == list(range(n))
    from mcap_ros2.reader import read_ros2_messages
    last = {}                     # the final /diagnostics (published as the plant stops)
    for m in read_ros2_messages(str(mcap), topics=["/diagnostics"]):
        for st in m.ros_msg.status:
            if st.hardware_id == f"{ns}/shaft":
                last = {kv.key: kv.value for kv in st.values}
    assert int(last["inputs_rejected"]) == 5, last


def test_ros2_control_topic_interfaces_drive_the_plant_and_read_joint_states(install, tmp_path, ros):
    """What the two topic-based ros2_control hardware interfaces publish,
    over DDS: PickNik's (every interface of every joint, 0.0 where it
    commands nothing: the message the plant used to refuse) for 60 steps,
    then ros-controls' (only effort, the interface these joints have) for
    60: the recording equals the library's run of the same forces, nothing
    is rejected, and the state comes back on joint_states with the names
    the commands use."""
    ns = "/ctl"
    n = 120
    force = np.linspace(0.0, 30.0, n)
    with running_node(install, tmp_path, ros, "sync.mode:=follow", "sync.inputs:=[joint_commands]",
                      "end_displacement_rate:=1000.0", "real_time_factor:=0.0", "run.duration:=0.12", ns=ns) as proc:
        ends, states = [], []
        ros.create_subscription(PointStamped, f"{ns}/end_displacement", lambda m: ends.append(m), RELIABLE)
        ros.create_subscription(JointState, f"{ns}/joint_states", lambda m: states.append(m), RELIABLE)
        pub = ros.create_publisher(JointState, f"{ns}/joint_commands", RELIABLE)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and ends, 30), "no match (hang?)"
        for k in range(n + 1):
            f = force[k] if k < n else 0.0
            m = _joints(k * 1e-3, ["w_30", "theta_30"], [f, 1.0])
            if k < 60:
                m.position, m.velocity = [0.0, 0.0], [0.0, 0.0]
            pub.publish(m)
        assert spin_until(ros, lambda: proc.poll() is not None, 120), "the plant did not reach run.duration (hang?)"
        spin_until(ros, lambda: False, 0.5)
    mcap = next(tmp_path.glob("*.mcap"))
    plant = ShaftPlant(ShaftGeometry(), Bearing(1e4, 50.0, 1.0), dt=1e-3, substeps=DEFAULT_SUBSTEPS)
    ref = [plant.end_displacement]
    for k in range(n):
        plant.set_force(30, force[k], 1.0)
        ref.append(plant.advance(1).end_displacement[-1])
    got = np.array([m.ros_msg.point.y for m in recorded(mcap, "end_displacement")])
    assert got.size == n + 1
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * np.max(np.abs(ref)))
    rec_states = recorded(mcap, "joint_states")
    assert rec_states and "w_30" in rec_states[-1].ros_msg.name and "theta_30" in rec_states[-1].ros_msg.name
    assert states and list(states[-1].name) == list(rec_states[-1].ros_msg.name)
    from mcap_ros2.reader import read_ros2_messages
    last = {}
    for m in read_ros2_messages(str(mcap), topics=["/diagnostics"]):
        for st in m.ros_msg.status:
            if st.hardware_id == f"{ns}/shaft":
                last = {kv.key: kv.value for kv in st.values}
    assert int(last["inputs_rejected"]) == 0, last
