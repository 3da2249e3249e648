"""The node's schedules with a fake clock (no ROS, no threads)."""
import pytest

from fracdamp_ros.scheduler import Answers, RealTime, steps_until


def test_steps_owed_follow_the_clock_without_drift():
    clock = RealTime(dt=1e-3, rtf=1.0, steps_per_pub=10, steps_per_end=10, now=100.0)
    assert clock.tick == pytest.approx(0.01) and clock.timeout(100.0) == pytest.approx(0.01)
    now, total = 100.0, 0
    for k in range(1, 1001):                 # wakes a little late every time
        now = 100.0 + k * 0.01 + 0.0007
        owed = clock.woke(now)
        clock.took(owed)
        total += owed
        clock.schedule(now)
    assert total == 10000                    # steps = elapsed time / dt (10.0007 s): no lateness accumulated
    assert clock.late_ticks == 0 and clock.late_wakes == 0
    assert clock.next_wake == pytest.approx(100.0 + 10.01)


def test_late_ticks_and_wakes_are_counted_and_not_made_up_twice():
    clock = RealTime(dt=1e-3, rtf=2.0, steps_per_pub=10, steps_per_end=1, now=0.0)
    # samples every 0.5 ms of wall time: woken every 1 ms (MIN_TICK_S), two at a time
    assert clock.tick == pytest.approx(1e-3) and clock.pub_period == pytest.approx(5e-3)
    assert clock.woke(0.0015) == 3 and clock.late_wakes == 0           # 0.5 ms late: fine
    clock.took(3)
    clock.schedule(0.0015)
    assert clock.next_wake == pytest.approx(0.0020)
    owed = clock.woke(0.0200)                                          # an 18 ms stall
    assert (clock.late_ticks, clock.late_wakes, owed) == (1, 1, 37)
    clock.took(owed)
    clock.schedule(0.0200)
    assert clock.next_wake == pytest.approx(0.0210)                    # the next boundary, not the missed ones


@pytest.mark.parametrize("dt,rtf,spp,spe,tick", [(1e-3, 1.0, 10, 1, 1e-3),     # 1 kHz samples: every sample
                                                 (1e-4, 1.0, 100, 1, 1e-3),    # 10 kHz: bursts of 10
                                                 (1e-3, 1.0, 10, 10, 1e-2),    # the publish period
                                                 (1e-3, 0.1, 10, 1, 1e-2)])    # slowed down: every sample
def test_the_tick_is_the_sample_period_but_at_least_a_millisecond(dt, rtf, spp, spe, tick):
    assert RealTime(dt, rtf, spp, spe, now=0.0).tick == pytest.approx(tick)


def test_an_input_may_lead_the_clock_by_one_step_only():
    clock = RealTime(dt=1e-3, rtf=1.0, steps_per_pub=10, steps_per_end=10, now=0.0)
    clock.took(clock.woke(0.0105))
    assert clock.may_lead(0.0105)
    clock.took(1)                            # the step with the new input, ahead of the clock
    assert not clock.may_lead(0.0105) and clock.may_lead(0.0111)


def test_restart_counts_from_the_new_start():
    clock = RealTime(dt=1e-3, rtf=1.0, steps_per_pub=10, steps_per_end=10, now=0.0)
    clock.took(clock.woke(5.0))
    clock.restart(7.0)
    assert clock.woke(7.02) == 20 and clock.timeout(7.0) == pytest.approx(0.01)


@pytest.mark.parametrize("duration, run_time, n, expect", [
    (0.0, 123.0, 10, 10), (1.0, 0.995, 10, 5), (1.0, 1.0, 10, 0), (1.0, 2.0, 10, 0), (1.0, 0.5, 10, 10)])
def test_steps_until_the_run_duration(duration, run_time, n, expect):
    assert steps_until(duration, run_time, 1e-3, n) == expect


def test_lockstep_answers():
    a = Answers(["force", "base_excitation_stamped"], dt=1e-3)
    assert not a.answered(0.0) and not a.timed_out(10.0, 1.0)           # nothing seen: no timeout yet
    a.answer("force", None)                                            # "now" answers sample 0 only
    assert not a.answered(0.0)
    a.answer("base_excitation_stamped", 0.0)
    assert a.answered(0.0) and not a.answered(0.001)
    a.answer("force", 0.003)                                           # queued ahead: answers up to 3 ms
    a.answer("base_excitation_stamped", 0.003 - 1e-12)                # (rounding slack)
    assert a.answered(0.003) and not a.answered(0.004)
    a.answer("force", 0.001)                                           # an older one does not go back
    assert a.answered(0.003)
    a.answer("not_a_sync_topic", 99.0)
    assert not a.answered(0.004)
    assert a.timed_out(1.5, 1.0) and not a.timed_out(0.5, 1.0) and not a.timed_out(1e9, 0.0)
