"""joint_commands as the two topic-based ros2_control hardware interfaces
write it, checked on the channel's validator itself (no DDS): PickNik's
topic_based_ros2_control (every interface of every joint, 0.0 where it
commands nothing; or, in its current write(), only the interfaces each
joint defines, so arrays shorter than ``name``) and ros-controls'
joint_state_topic_hardware_interface (NaN where a joint lacks the
interface).  The DDS path of the same validator: test_joint_commands.py."""
import math
from types import SimpleNamespace

import pytest

pytest.importorskip("rclpy")
from fracdamp_ros.inputs import InputRejected  # noqa: E402
from fracdamp_ros.ros.channels import _check_joints  # noqa: E402

NAN = float("nan")
JOINTS = ("x_6", "y_6", "rx_6", "spin")


def _ctx():
    desc = SimpleNamespace(velocity_joints=(("spin", 800.0),), joint_names=JOINTS,
                           joint_loads=("force", "force", "moment", "moment"))
    return SimpleNamespace(desc=desc, params={"limits.max_force": 1e4, "limits.max_moment": 1e3},
                           joint_index={n: i for i, n in enumerate(JOINTS)}, stamp_run=lambda s: None)


def _cmd(names, position=(), velocity=(), effort=()):
    return _check_joints(_ctx(), ((0, 0), "", list(names), list(position), list(velocity), list(effort)))


def _acts(result):
    (_kind, idx, kinds), vals, _stamp = result
    return {(JOINTS[i], k): v for i, k, v in zip(idx, kinds, vals)}


def test_picknik_fills_every_interface_with_zeros():
    # the reported refusal: "joint x_6 takes no velocity command"
    assert _acts(_cmd(["x_6"], [0.0], [0.0], [50.0])) == {("x_6", "effort"): 50.0}
    got = _acts(_cmd(["x_6", "spin"], [0.0, 0.0], [0.0, 300.0], [50.0, 0.0]))
    assert got == {("x_6", "effort"): 50.0, ("spin", "velocity"): 300.0}
    got = _acts(_cmd(["x_6", "spin"], [0.0, 0.0], [0.0, 0.0], [50.0, 2.0]))      # spin on torque
    assert got == {("x_6", "effort"): 50.0, ("spin", "effort"): 2.0}


def test_picknik_current_write_sends_only_the_defined_interfaces():
    # x_6: effort; spin: velocity -> effort [50], velocity [300] for two names
    got = _acts(_cmd(["x_6", "spin"], velocity=[300.0], effort=[50.0]))
    assert got == {("x_6", "effort"): 50.0, ("spin", "velocity"): 300.0}
    with pytest.raises(InputRejected, match="2 velocity values"):     # more than the joints that take one
        _cmd(["x_6", "y_6", "spin"], velocity=[1.0, 2.0], effort=[1.0, 2.0, 3.0])


def test_ros_controls_marks_missing_interfaces_nan():
    got = _acts(_cmd(["x_6", "rx_6", "spin"], velocity=[NAN, NAN, 250.0], effort=[10.0, 1.5, NAN]))
    assert got == {("x_6", "effort"): 10.0, ("rx_6", "effort"): 1.5, ("spin", "velocity"): 250.0}
    got = _acts(_cmd(["x_6", "spin"], position=[NAN, NAN], velocity=[NAN, NAN], effort=[5.0, 3.0]))
    assert got == {("x_6", "effort"): 5.0, ("spin", "effort"): 3.0}


@pytest.mark.parametrize("fields,says", [
    ((["x_6"], [0.0], [2.0], [50.0]), "takes no velocity"),          # a real velocity on a force joint
    ((["x_6"], [0.1], [0.0], [50.0]), "takes no position"),
    ((["spin"], [], [300.0], [2.0]), "a speed"),                       # both asked at once
    ((["spin"], [], [-5.0], [0.0]), "negative"),
    ((["x_6"], [], [], [NAN]), "asks nothing"),
    ((["x_6"], [], [], [math.inf]), "x_6"),
    ((["x_6"], [], [], [2e4]), "x_6"),
    ((["q_1"], [], [], [1.0]), "unknown joint"),
])
def test_what_asks_for_something_a_joint_cannot_do_is_refused(fields, says):
    with pytest.raises(InputRejected, match=says):
        _cmd(*fields)
