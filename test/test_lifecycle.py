"""shaft_lifecycle_node: the plant as a managed node, driven through its
change_state and get_state services over DDS (what `ros2 lifecycle set`
and `ros2 lifecycle get` call)."""
import signal

import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped, WrenchStamped  # noqa: E402
from lifecycle_msgs.msg import State, Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from rosutil import Diag, call, running_node, spin_until  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("lifecycle")]
NS = "/managed"


def _state(ros):
    return call(ros, GetState, f"{NS}/shaft/get_state").current_state.id


def _change(ros, transition):
    req = ChangeState.Request()
    req.transition.id = transition
    return call(ros, ChangeState, f"{NS}/shaft/change_state", req).success


def _publishers(ros, topic):
    return len(ros.get_publishers_info_by_topic(f"{NS}/{topic}"))


def test_lifecycle_transitions_over_dds(install, tmp_path, ros):
    with running_node(install, tmp_path, ros, "end_displacement_rate:=1000.0", ns=NS, exe="shaft_lifecycle_node",
                      stop_signal=signal.SIGINT):
        assert _state(ros) == State.PRIMARY_STATE_UNCONFIGURED
        assert _publishers(ros, "end_displacement") == 0 and not list(tmp_path.glob("*.mcap"))   # silent
        assert _change(ros, Transition.TRANSITION_CONFIGURE)
        assert _state(ros) == State.PRIMARY_STATE_INACTIVE
        assert spin_until(ros, lambda: _publishers(ros, "end_displacement") == 1, 30), "no publisher (hang?)"
        ends = []
        ros.create_subscription(PointStamped, f"{NS}/end_displacement", lambda m: ends.append(m), 100)
        d = Diag(ros, f"{NS}/shaft")
        assert _change(ros, Transition.TRANSITION_ACTIVATE)
        assert _state(ros) == State.PRIMARY_STATE_ACTIVE
        assert spin_until(ros, lambda: len(ends) > 50, 30), "no samples once active (hang?)"
        assert list(tmp_path.glob("*.mcap"))                    # recording from activation
        # inactive: the clock held (sim time still across two diagnostics), inputs refused and counted
        assert _change(ros, Transition.TRANSITION_DEACTIVATE)
        assert _state(ros) == State.PRIMARY_STATE_INACTIVE
        pub = ros.create_publisher(WrenchStamped, f"{NS}/force", 10)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0, 30)
        seen = []

        def held():
            v = d.values
            if v and "inactive" in d.message:
                seen.append((v["sim_time_s"], v["inputs_rejected"]))
            return len(seen) >= 2 and seen[-1][0] == seen[0][0] and int(seen[-1][1]) >= 1
        pub.publish(WrenchStamped())
        assert spin_until(ros, held, 30), f"clock not held or input not refused: {seen}"
        assert _change(ros, Transition.TRANSITION_ACTIVATE)          # resumes, its clock from now
        assert spin_until(ros, lambda: float(d.values["sim_time_s"]) > float(seen[-1][0]) + 0.5, 30)
        # cleanup finishes the MCAP while the process runs on (unconfigured)
        assert _change(ros, Transition.TRANSITION_DEACTIVATE) and _change(ros, Transition.TRANSITION_CLEANUP)
        assert _state(ros) == State.PRIMARY_STATE_UNCONFIGURED
        from fracdamp_ros.analysis.reader import open_run
        run = open_run(str(next(tmp_path.glob("*.mcap"))))     # finished: summary and statistics
        assert run.counts[f"{NS}/end_displacement"] > 50
        assert spin_until(ros, lambda: _publishers(ros, "end_displacement") == 0, 30)
        # configured and activated again: a second recording, finished by the shutdown transition
        assert _change(ros, Transition.TRANSITION_CONFIGURE) and _change(ros, Transition.TRANSITION_ACTIVATE)
        n = len(ends)
        assert spin_until(ros, lambda: len(ends) > n + 50, 30)
        assert _change(ros, Transition.TRANSITION_ACTIVE_SHUTDOWN)
        assert _state(ros) == State.PRIMARY_STATE_FINALIZED
        files = sorted(tmp_path.glob("*.mcap"))
        assert len(files) == 2
        for f in files:
            open_run(str(f))                                    # both finished, the process still running
        ros.destroy_subscription(d.sub)
