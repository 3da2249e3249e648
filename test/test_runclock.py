"""The run clock (fracdamp_ros.runclock) and the pacing strategies
(fracdamp_ros.pacing) with a fake clock and a fake plant: pure Python."""
import pytest

from fracdamp_ros.pacing import ExternalClockPacing, FastPacing, FollowPacing, LockstepPacing, RealTimePacing, choose
from fracdamp_ros.runclock import RunClock
from fracdamp_ros.scheduler import Answers, Follow


def test_steps_stamps_and_run_time_across_resets():
    c = RunClock(1e-3, offset=100.0)
    assert c.run_step(250) == 250 and c.stamp(0.25) == pytest.approx(100.25, abs=1e-12)
    c.reset(250)                                      # the plant goes back to 0 steps; the run goes on
    assert c.run_step(0) == 250 and c.run_time(0.0) == pytest.approx(0.25)
    assert c.stamp(0.1) == pytest.approx(100.35, abs=1e-12)
    assert c.stamp_of_step(c.run_step(100)) == pytest.approx(c.stamp(0.1), abs=1e-12)
    assert c.to_run(c.stamp(0.1)) == pytest.approx(c.run_time(0.1), abs=1e-12)
    c.reset(100)
    assert c.run_step(5) == 355


def test_anchor_makes_the_present_the_given_ros_time():
    c = RunClock(1e-3)
    c.reset(1000)
    c.anchor(5000.0, plant_t=0.5)                     # 1.5 s of run time is now ROS time 5000 s
    assert c.stamp(0.5) == pytest.approx(5000.0, abs=1e-9)
    assert c.offset == pytest.approx(4998.5, abs=1e-9)
    assert c.to_run(5000.0) == pytest.approx(1.5, abs=1e-9)


class FakeSim:
    """What a pacing strategy asks of the simulation, with a plant that only counts."""

    def __init__(self, dt=1e-3, topics=("force",), period=10):
        self.dt, self.k, self.clock = dt, 0, RunClock(dt)
        self.samples = self.republished = self.clocks = self.timeouts = 0
        self.now_input, self.responded = False, 0
        self.due = False
        self.answers, self.follower = Answers(topics, dt, period * dt), Follow(topics)
        self.ran = []

    def run_step(self):
        return self.k

    def stamp_now(self):
        return self.clock.stamp(self.k * self.dt)

    def anchor(self, ros_now):
        self.clock.anchor(ros_now, self.k * self.dt)

    def publish_sample(self):
        self.samples += 1

    def republish_pending(self):
        self.republished += 1

    def publish_clock(self):
        self.clocks += 1

    def input_due_now(self):
        return self.due

    def respond_next(self):
        self.responded += 1
        self.now_input = False

    def expect(self, t_n):
        self.answers.expect(t_n)

    def answered(self):
        return self.answers.answered()

    def answers_timed_out(self, waited, timeout):
        return self.answers.timed_out(waited, timeout)

    def count_sync_timeout(self):
        self.timeouts += 1

    def wait_for_system(self):
        pass

    def follow_limit(self):
        return self.follower.limit()

    def run(self, n):
        self.k += n
        self.ran.append(n)
        return n


def turn(p, sim, now):
    """One turn of the simulation loop: the steps allowed now, run; or the wait."""
    n = p.steps(now)
    if n:
        p.took(sim.run(n), now)
        return n
    return -p.wait(now)


def test_real_time_owes_the_elapsed_steps_and_gives_a_now_input_one_step_ahead():
    sim = FakeSim()
    p = RealTimePacing(sim, 1e-3, 1.0, 10, 10)
    p.start(0.0)
    assert sim.samples == 1                           # t = 0 published at the start
    assert turn(p, sim, 0.004) == pytest.approx(-0.006)   # before the first tick: wait for it
    assert turn(p, sim, 0.0105) == 10                 # the tick: the 10 elapsed steps
    assert turn(p, sim, 0.0105) < 0 and sim.k == 10
    sim.now_input = sim.due = True                    # an unstamped input at 12.5 ms
    assert turn(p, sim, 0.0125) == 2                  # the steps owed first ...
    assert turn(p, sim, 0.0125) == 1 and sim.responded == 1   # ... then one of its own, published at once
    assert turn(p, sim, 0.0125) < 0
    assert p.owed(0.0125) == 0 and p.owed(0.0175) == 4
    p.start(1.0)                                      # a reset: counts from 1 s again, no second sample 0
    assert sim.samples == 1 and p.owed(1.002) == 2


def test_real_time_counts_a_stall_as_late_ticks():
    sim = FakeSim()
    p = RealTimePacing(sim, 1e-3, 1.0, 10, 10)
    p.start(0.0)
    assert turn(p, sim, 2.0) > 0
    assert p.schedule.late_ticks >= 198 and p.schedule.stall_s > 1.9


def test_fast_runs_chunks_and_waits_when_paused():
    sim = FakeSim()
    p = FastPacing(sim, 100)
    p.start(0.0)
    assert turn(p, sim, 0.0) == 100 and turn(p, sim, 0.0) == 100
    p.took(0, 1.0)                                   # paused or at run.duration
    assert p.steps(1.005) == 0 and p.wait(1.005) == pytest.approx(0.005)
    assert p.steps(1.02) == 100
    p.start(2.0)
    assert sim.samples == 1


def test_external_clock_starts_at_its_first_value_and_waits_when_it_goes_back():
    sim, ros = FakeSim(), [0.0]
    warned = []
    p = ExternalClockPacing(sim, 1e-3, lambda: ros[0], warned.append)
    assert turn(p, sim, 0.0) < 0 and sim.samples == 0   # no /clock yet
    ros[0] = 1000.0
    assert p.steps(0.0) == 0 and sim.samples == 1       # anchored: run time 0 = 1000 s
    assert sim.stamp_now() == pytest.approx(1000.0)
    ros[0] = 1000.0305
    assert turn(p, sim, 0.0) == 30                      # 30 whole steps
    ros[0] = 999.0
    assert p.steps(0.0) == 0 and len(warned) == 1 and "went back" in warned[0]
    assert p.steps(0.0) == 0 and len(warned) == 1       # said once


def test_lockstep_holds_each_sample_until_answered_and_counts_timeouts():
    sim = FakeSim(period=10)
    p = LockstepPacing(sim, 1e-3, 10, 1.0, 0.0)
    p.start(0.0)
    assert sim.samples == 1 and p.steps(0.0) == 0
    assert p.steps(0.6) == 0 and sim.republished == 1   # the pending sample again for a late peer
    sim.answers.answer("force", 0.015)                 # stamped in the next period: releases nothing now ...
    assert p.steps(0.7) == 0
    sim.answers.answer("force", 0.0)
    assert turn(p, sim, 0.7) == 10 and sim.k == 10
    assert turn(p, sim, 0.8) == 10 and sim.k == 20     # ... and answers sample 1 once that one is pending
    assert p.steps(0.9) == 0                           # sample 2 waits for its own answer
    assert p.steps(2.0) == 10 and sim.timeouts == 1    # 1 s after it: go on with the held inputs


def test_lockstep_is_kept_no_faster_than_the_real_time_factor():
    sim = FakeSim(period=10)
    p = LockstepPacing(sim, 1e-3, 10, 0.0, 1.0)
    p.start(0.0)
    sim.answers.answer("force", 0.0)
    assert turn(p, sim, 0.0) == 10
    sim.answers.answer("force", 0.010)
    assert p.steps(0.005) == 0 and p.wait(0.005) == pytest.approx(0.005)   # 10 ms of run take 10 ms
    assert p.steps(0.0101) == 10


def test_follow_runs_up_to_the_newest_stamp_every_topic_covered():
    sim = FakeSim(topics=("force", "base_excitation_stamped"))
    p = FollowPacing(sim, 1e-3, 1000, 0.0, 0.05)
    p.start(0.0)
    sim.follower.answer("force", 500)
    assert p.steps(0.0) == 0                           # the other topic has sent nothing yet
    sim.follower.answer("base_excitation_stamped", 300)
    assert turn(p, sim, 0.1) == 300 and sim.clocks == 1
    assert p.steps(0.1) == 0
    assert p.steps(0.7) == 0 and sim.republished == 1
    rt = FollowPacing(sim, 1e-3, 1000, 1.0, 0.01)      # real_time_factor 1: not faster than the wall clock
    rt.start(10.0)
    sim.follower.answer("force", 900)
    sim.follower.answer("base_excitation_stamped", 900)
    assert rt.steps(10.2) == 200


def test_choose_takes_the_strategy_the_parameters_name():
    sim = FakeSim()
    args = dict(dt=1e-3, rtf=1.0, steps_per_pub=10, steps_per_end=10, sync_timeout=1.0, ros_now=lambda: 0.0,
                warn=print)
    assert isinstance(choose(sim, mode="lockstep", follow_clock=True, **args), LockstepPacing)
    assert isinstance(choose(sim, mode="follow", follow_clock=False, **args), FollowPacing)
    assert isinstance(choose(sim, mode="free", follow_clock=True, **args), ExternalClockPacing)
    assert isinstance(choose(sim, mode="free", follow_clock=False, **args), RealTimePacing)
    assert isinstance(choose(sim, mode="free", follow_clock=False, **{**args, "rtf": 0.0}), FastPacing)


def test_real_time_counts_a_stall_during_its_steps():
    """A stall that falls while the owed steps run (SIGSTOP mid-advance)
    shows at the next wake: the next tick is scheduled from the wake, not
    from after the steps."""
    sim = FakeSim()
    p = RealTimePacing(sim, 1e-3, 1.0, 10, 10)
    p.start(0.0)
    assert p.steps(0.010) == 10
    p.took(10, 0.010)
    assert p.steps(2.010) == 0                        # the stall happened while the steps ran
    assert p.steps(2.011) > 0 and p.schedule.stall_s > 1.9 and p.schedule.late_ticks >= 198


def test_external_clock_far_ahead_is_caught_up_a_chunk_per_turn():
    """A clock that jumps hours ahead (or the system time read while the
    source switches back) never asks for more than a chunk at once: the
    loop sees a stop or a new pacing between turns."""
    sim, ros = FakeSim(), [100.0]
    p = ExternalClockPacing(sim, 1e-3, lambda: ros[0], print, chunk=1000)
    p.steps(0.0)
    ros[0] = 1.8e9
    assert p.steps(0.0) == 1000
