"""Stamped inputs: the step each acts from, late and superseded ones (no ROS)."""
import pytest

from fracdamp_ros.inputs import InputRejected, InputSchedule


def test_a_stamp_acts_from_the_first_step_starting_at_or_after_it():
    s = InputSchedule(1e-3)
    assert s.add("force", ("force", 3), (1.0, 0.0), 0.0105, next_step=2).step == 11
    assert s.add("force", ("force", 3), (2.0, 0.0), 0.011, next_step=2).step == 11    # exactly t_11
    assert s.add("base_excitation_stamped", ("base",), (1e-3, 0.0), None, next_step=2).step == 2
    assert s.next_step() == 2
    first = s.due(10)
    assert [r.topic for r in first] == ["base_excitation_stamped"] and not first[0].superseded
    got = s.due(11)
    assert [(r.value[0], r.superseded) for r in got] == [(1.0, True), (2.0, False)]   # last arrival wins
    assert s.counts == {"received": 3, "applied": 2, "superseded": 1, "late": 0}
    assert s.next_step() is None


def test_old_stamps_act_at_once_and_count_late_and_far_ones_are_refused():
    s = InputSchedule(1e-3, horizon_s=10.0)
    r = s.add("force", ("force", 0), (1.0, 0.0), 0.004, next_step=100)
    assert r.step == 100 and r.late
    with pytest.raises(InputRejected):
        s.add("force", ("force", 0), (1.0, 0.0), 0.1 + 10.5, next_step=100)
    (a,) = s.due(100)
    assert a.late and not a.superseded and s.counts["late"] == 1
