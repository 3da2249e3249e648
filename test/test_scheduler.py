"""The node's schedules with a fake clock (no ROS, no threads)."""
import pytest

from fracdamp_ros.scheduler import Answers, Follow, RealTime, steps_until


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
    assert (clock.late_ticks, clock.late_wakes, owed) == (3, 1, 37)           # 18 ms: 3 periods of 5 ms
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


def test_lockstep_answers_release_only_the_pending_sample():
    a = Answers(["force", "base_excitation_stamped"], dt=1e-3, period=2e-3)
    a.expect(0.0)
    assert not a.answered() and not a.timed_out(10.0, 1.0)             # nothing seen: no timeout yet
    assert a.answer("force", None)                                     # "now" answers sample 0 only
    assert not a.answered()
    assert a.answer("base_excitation_stamped", 0.0019)                 # within [t_0, t_0 + period)
    assert a.answered()
    a.expect(0.002)
    assert not a.answered()
    assert not a.answer("force", None)                                 # "now" no longer answers
    assert not a.answer("force", 5.0)                                  # 5 s ahead: releases nothing ...
    assert not a.answer("force", 0.001)                                # ... nor does a late one
    assert a.answer("force", 0.002 - 1e-12)                            # (rounding slack)
    assert a.answer("base_excitation_stamped", 0.003)
    assert a.answered()
    a.expect(0.004)
    for t in (0.004, 0.006, 0.008):                                    # one message per sample at most:
        a.answer("force", t)                                           # the later ones answer theirs,
        a.answer("base_excitation_stamped", t)                         # once each is pending
    assert a.answered()
    a.expect(0.006)
    assert a.answered()                                                # sent ahead (excite's lead): they count
    a.expect(0.008)
    assert a.answered()
    a.expect(0.010)
    assert not a.answered()                                            # none came for 10 ms
    assert not a.answer("not_a_sync_topic", 0.006)
    a.expect(5.0)                                                      # the message stamped 5 s ahead,
    assert "force" in a.got and not a.answered()                       # its own sample's answer only
    assert a.timed_out(1.5, 1.0) and not a.timed_out(0.5, 1.0) and not a.timed_out(1e9, 0.0)


def test_follow_runs_up_to_the_newest_stamp_every_topic_has_covered():
    # each input as the step its stamp names (dt = 1 ms: InputSchedule.add's ceil(stamp / dt))
    f = Follow(["force", "base_excitation_stamped"])
    assert f.limit() is None
    f.answer("force", 10)                                              # stamped 10 ms
    f.answer("force", None)                                            # unstamped: covers nothing
    assert f.limit() is None                                           # the base has sent nothing yet
    f.answer("base_excitation_stamped", 5)                             # stamped 4.5 ms
    assert f.limit() == 5                                              # the step its stamp acts from
    f.answer("base_excitation_stamped", 20)
    f.answer("force", 2)                                               # an older stamp does not go back
    assert f.limit() == 10
    f.answer("other", 99_000)
    assert f.limit() == 10


def test_a_stall_counts_every_publish_period_it_missed():
    clock = RealTime(dt=1e-3, rtf=1.0, steps_per_pub=10, steps_per_end=10, now=0.0)
    clock.took(clock.woke(0.01))
    clock.schedule(0.01)
    owed = clock.woke(2.02)                                            # stopped for 2 s (SIGSTOP)
    assert clock.late_ticks == 200 and clock.stall_s == pytest.approx(2.0)
    assert clock.behind(2.02)
    clock.took(owed)
    assert not clock.behind(2.02)
