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


# the lifecycle state machine: (state, transition) -> the state it leads to
_VALID = {(State.PRIMARY_STATE_UNCONFIGURED, Transition.TRANSITION_CONFIGURE): State.PRIMARY_STATE_INACTIVE,
          (State.PRIMARY_STATE_INACTIVE, Transition.TRANSITION_CLEANUP): State.PRIMARY_STATE_UNCONFIGURED,
          (State.PRIMARY_STATE_INACTIVE, Transition.TRANSITION_ACTIVATE): State.PRIMARY_STATE_ACTIVE,
          (State.PRIMARY_STATE_ACTIVE, Transition.TRANSITION_DEACTIVATE): State.PRIMARY_STATE_INACTIVE}


def test_any_sequence_of_transitions_is_answered_and_never_ends_the_process(install, tmp_path, ros):
    """Random sequences of configure/cleanup/activate/deactivate (three
    seeds, 14 requests each, most of them invalid from the state they find):
    each is answered, success exactly when the transition exists from the
    present state, and the state is the state machine's; the process lives
    on (rclpy 7.1.6 let the invalid ones end it, ros2/rclpy#1209).  Inputs
    sent after configure and before the first activate are refused and
    counted, and /diagnostics says "inactive"."""
    import random
    with running_node(install, tmp_path, ros, "end_displacement_rate:=100.0", ns=NS, exe="shaft_lifecycle_node",
                      stop_signal=signal.SIGINT) as proc:
        state = _state(ros)
        assert state == State.PRIMARY_STATE_UNCONFIGURED
        assert _change(ros, Transition.TRANSITION_ACTIVATE) is False            # the reported crash
        assert _state(ros) == state and proc.poll() is None
        assert _change(ros, Transition.TRANSITION_CONFIGURE)
        d = Diag(ros, f"{NS}/shaft")
        pub = ros.create_publisher(WrenchStamped, f"{NS}/force", 10)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0, 30)
        for _ in range(3):
            pub.publish(WrenchStamped())
        assert spin_until(ros, lambda: d.values and "inactive" in d.message and int(d.values["inputs_rejected"]) >= 3
                          and int(d.values["inputs_applied"]) == 0, 30), (d.message, d.values)
        assert _change(ros, Transition.TRANSITION_ACTIVATE)     # the refused inputs do not act now
        seen = []
        assert spin_until(ros, lambda: d.values and "inactive" not in d.message and
                          seen.append(int(d.values["inputs_applied"])) is None and len(seen) >= 20, 30)
        assert set(seen) == {0}
        state = State.PRIMARY_STATE_ACTIVE
        for seed in (1, 2, 3):
            rng = random.Random(seed)
            for _ in range(14):
                tr = rng.choice([Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_CLEANUP,
                                 Transition.TRANSITION_ACTIVATE, Transition.TRANSITION_DEACTIVATE])
                expected = _VALID.get((state, tr))
                assert _change(ros, tr) is (expected is not None), (seed, state, tr)
                state = expected if expected is not None else state
                assert _state(ros) == state and proc.poll() is None, (seed, tr)
        ros.destroy_subscription(d.sub)
