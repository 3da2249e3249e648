"""How fast the plant may step: the pacing strategies of the node's one
simulation loop (pure Python, no rclpy, no threads: the clock is passed in,
so each is tested with a fake clock and a fake plant, test_pacing.py).

The loop (``ros.simulation.Simulation.loop``) asks its strategy, over and
over::

    start(now)              at the start, and again after a reset
    n = steps(now)          how many steps may run now (0: none)
    took(taken, now)        after it ran them (taken < n: paused, or at run.duration)
    wait(now)               when none may: how long to wait for an input

and the strategy uses these of the simulation (``sim``): ``run_step()``
(the run step it takes next), ``publish_sample()``, ``republish_pending()``,
``publish_clock()``, and per strategy ``now_input``, ``input_due_now()``,
``respond_next()``, ``answered()``, ``count_sync_timeout()``,
``wait_for_system()``, ``follow_limit()``, ``anchor(ros_now)``.

* :class:`RealTimePacing`: against the wall clock × real_time_factor;
* :class:`FastPacing`: as fast as the core goes (real_time_factor 0);
* :class:`ExternalClockPacing`: as the domain's /clock advances (use_sim_time);
* :class:`LockstepPacing`: each end_displacement sample held until answered;
* :class:`FollowPacing`: up to the newest stamp every sync.inputs topic sent;
* :class:`Held`: none (an inactive lifecycle node).
"""
from __future__ import annotations

from .scheduler import RealTime

FAST_TICKS = 10     # publish ticks per advance when not paced by the wall clock
REPUBLISH_S = 0.5   # a waiting plant republishes its pending sample this often (wall s)
PAUSED_S = 0.05     # wait after an advance that took nothing (paused, run.duration)


def _topics(sim) -> str:
    """The sync.inputs topics, for a waiting message."""
    return ", ".join(getattr(sim, "params", {}).get("sync.inputs", ())) or "the sync.inputs topics"


class _Pacing:
    """What every strategy has: a wait of its own (after an advance that
    took nothing, or to keep a lockstep run no faster than
    real_time_factor), and the steps its clock has reached that the plant
    has not taken (an unstamped input acts from there; 0 but in real time)."""

    until = 0.0
    schedule = None     # real time: its scheduler.RealTime (late ticks, stalls)
    waiting = ""        # what its clock waits for now, said on /diagnostics ('' when stepping)
    holds = False       # Held: takes no steps (and anchors no clock)

    def owed(self, now: float) -> int:
        return 0

    def hold(self, now: float, seconds: float) -> None:
        self.until = now + max(0.0, seconds)

    def holding(self, now: float) -> bool:
        return now < self.until

    def left(self, now: float) -> float:
        return max(0.0, self.until - now)


class RealTimePacing(_Pacing):
    """Steps owed against the wall clock (scheduler.RealTime: no drift,
    late ticks counted).  It wakes at every tick, and when an input
    arrives: a stamped one acts from its step at the tick (the simulation
    trails the clock by less than a tick), an unstamped one ("now") gets,
    after the owed steps, one step of its own published at once (the
    simulation may lead the clock by one step, never more)."""

    def __init__(self, sim, dt, rtf, steps_per_pub, steps_per_end):
        self.sim, self.args = sim, (dt, rtf, steps_per_pub, steps_per_end)
        self.schedule = None        # scheduler.RealTime: its counts are the node's late ticks
        self._woken, self._woke_at = False, 0.0

    def start(self, now: float) -> None:
        if self.schedule is None:
            self.sim.publish_sample()      # the state at t = 0
            self.schedule = RealTime(*self.args, now)
        else:
            self.schedule.restart(now)
        self._woken = False

    def steps(self, now: float) -> int:
        c, sim = self.schedule, self.sim
        if not self._woken:
            if c.timeout(now) > 0 and not sim.now_input:
                return 0                   # woken early by a stamped input: it acts at the tick
            self._woken, self._woke_at = True, now
            owed = c.woke(now)
            if owed > 0:
                return owed                # the elapsed time, each input from its step
        if sim.now_input and sim.input_due_now() and c.may_lead(now):
            sim.respond_next()             # the first step with the new input, published at once
            return 1
        # the next tick after this wake (not after now: a stall during the
        # steps just taken must show at the next wake, late)
        c.schedule(self._woke_at)
        self._woken = False
        return 0

    def took(self, n: int, now: float) -> None:
        self.schedule.took(n)

    def owed(self, now: float) -> int:
        return max(0, self.schedule.owed(now)) if self.schedule is not None else 0

    def wait(self, now: float) -> float:
        return max(0.0, self.schedule.timeout(now))


class FastPacing(_Pacing):
    """As fast as the core goes: ``chunk`` steps per advance (the Python
    cost of an advance shared by FAST_TICKS publish ticks; inputs still act
    from their steps, and the executor gets the interpreter between advances)."""

    def __init__(self, sim, chunk):
        self.sim, self.chunk = sim, int(chunk)
        self.started = False

    def start(self, now: float) -> None:
        if not self.started:               # the state at t = 0 (a reset: the next advance shows it)
            self.started = True
            self.sim.publish_sample()

    def steps(self, now: float) -> int:
        return 0 if self.holding(now) else self.chunk

    def took(self, n: int, now: float) -> None:
        if not n:
            self.hold(now, 0.01)           # paused, or at run.duration

    def wait(self, now: float) -> float:
        return self.left(now)


class ExternalClockPacing(_Pacing):
    """Steps as the domain's /clock advances (``ros_now()``: the node's ROS
    clock).  The first clock value seen is run time 0 (the run clock is
    anchored there and sample 0 published); a clock that goes back is
    waited for, and warned about once (``warn(text)``)."""

    def __init__(self, sim, dt, ros_now, warn, chunk=1000):
        self.sim, self.dt, self.ros_now, self.warn = sim, float(dt), ros_now, warn
        self.chunk = int(chunk)     # steps per turn at most: a clock far ahead is caught up turn by turn
        self.started = self.warned = False

    def start(self, now: float) -> None:
        pass                                # a reset keeps the anchor: the domain's clock goes on

    def steps(self, now: float) -> int:
        ros = self.ros_now()
        if ros <= 0.0:
            self.waiting = "waiting for /clock (use_sim_time: true and no clock received)"
            return 0                        # no /clock yet
        self.waiting = ""
        sim = self.sim
        if not self.started:
            self.started = True
            sim.anchor(ros)
            sim.publish_sample()            # the state at t = 0, stamped with the first clock
        owed = int((ros - sim.stamp_now()) / self.dt + 1e-9)
        if owed < -1 and not self.warned:
            self.warned = True
            self.warn(f"/clock went back to {ros:.3f} s (plant at {sim.stamp_now():.3f} s): waiting for it")
        # at most a chunk per turn: the loop sees a stop, a reset or a new
        # pacing in between (the clock source switched back to the system's
        # reads the system time here until the loop takes the new pacing)
        return min(max(owed, 0), self.chunk)

    def took(self, n: int, now: float) -> None:
        pass

    def wait(self, now: float) -> float:
        return 0.002


class LockstepPacing(_Pacing):
    """Sample n (every end_displacement period, ``period`` steps) is
    published, then held until every sync.inputs topic has answered it
    (``sim.answered()``: a message stamped within its period) or
    ``timeout`` wall seconds passed after the first answer ever seen; then
    the inputs act from their stamps' steps.  With real_time_factor > 0
    the run is kept no faster than that.  A bearing change acts from the
    next sample (``wait_for_system``)."""

    def __init__(self, sim, dt, period, timeout, rtf):
        self.sim, self.dt, self.period, self.timeout, self.rtf = sim, float(dt), int(period), timeout, rtf
        self.wall0 = self.since = self.last = 0.0
        self.run0 = 0

    def start(self, now: float) -> None:
        self.sim.publish_sample()
        self.wall0, self.run0 = now, self.sim.run_step()
        self._expect(now)

    def _expect(self, now):
        self.since = self.last = now
        self.sim.expect(self.sim.run_step() * self.dt)

    def steps(self, now: float) -> int:
        sim = self.sim
        if self.holding(now):
            return 0
        if not sim.answered():
            if not sim.answers_timed_out(now - self.since, self.timeout):
                if now - self.last >= REPUBLISH_S:     # a controller that started late gets it
                    self.last = now
                    sim.republish_pending()
                if now - self.since >= REPUBLISH_S:
                    self.waiting = (f"waiting for an answer on {_topics(sim)} (lockstep) "
                                    f"to the sample at {sim.run_step() * self.dt:.3f} s for {now - self.since:.1f} s")
                return 0
            sim.count_sync_timeout()                 # go on with the held inputs
        self.waiting = ""
        sim.wait_for_system()
        return self.period

    def took(self, n: int, now: float) -> None:
        if not n:
            self.hold(now, PAUSED_S)                 # paused (divergence), or at run.duration
            return
        if self.rtf > 0:
            self.hold(now, (self.sim.run_step() - self.run0) * self.dt / self.rtf - (now - self.wall0))
        self._expect(now)

    def wait(self, now: float) -> float:
        return self.left(now) if self.holding(now) else PAUSED_S


class FollowPacing(_Pacing):
    """Follow (an open-loop source: excite, a replay): the plant runs up to
    the newest stamp every sync.inputs topic has sent (``follow_limit()``,
    scheduler.Follow), never past it, and not faster than real_time_factor
    allows, so every input acts at its stamp's step however late it arrives;
    a parameter change made while it waits acts from the step it waits at
    (``wait_for_system``).  /clock is published at the end of every advance; while waiting, the
    pending sample and /clock are republished every REPUBLISH_S."""

    def __init__(self, sim, dt, chunk, rtf, idle_wait):
        self.sim, self.dt, self.chunk, self.rtf, self.idle_wait = sim, float(dt), int(chunk), rtf, idle_wait
        self.wall0 = self.last = 0.0
        self.run0 = 0
        self.stuck = None            # since when the sources have kept it waiting (wall s)

    def start(self, now: float) -> None:
        self.sim.publish_sample()
        self.wall0, self.run0, self.last = now, self.sim.run_step(), now

    def steps(self, now: float) -> int:
        sim = self.sim
        if self.holding(now):
            return 0
        limit, k = sim.follow_limit(), sim.run_step()
        allowed = 0 if limit is None else limit - k
        if allowed > 0 and self.rtf > 0:
            allowed = min(allowed, int((now - self.wall0) * self.rtf / self.dt + 1e-9) - (k - self.run0))
        if allowed > 0:
            self.waiting, self.stuck = "", None
            sim.wait_for_system()        # a change made while it waited acts from where it waited
            return min(allowed, self.chunk)
        if limit is None or limit <= k:  # the sources are behind (not the real-time factor)
            self.stuck = now if self.stuck is None else self.stuck
            if now - self.stuck >= REPUBLISH_S:
                what = "the first input" if limit is None else f"inputs past {k * self.dt:.3f} s"
                self.waiting = (f"waiting for {what} on {_topics(sim)} (follow) "
                                f"for {now - self.stuck:.1f} s")
        if now - self.last >= REPUBLISH_S:
            self.last = now
            sim.republish_pending()
        return 0

    def took(self, n: int, now: float) -> None:
        if not n:
            self.hold(now, PAUSED_S)
            return
        self.sim.publish_clock()                     # how far it got, for a source on sim time
        self.last = now

    def wait(self, now: float) -> float:
        return self.left(now) if self.holding(now) else self.idle_wait


class Held(_Pacing):
    """An inactive plant (lifecycle ``deactivate``): no steps until another
    pacing is handed over (which counts from then)."""

    holds = True

    def start(self, now: float) -> None:
        pass

    def steps(self, now: float) -> int:
        return 0

    def took(self, n: int, now: float) -> None:
        pass

    def wait(self, now: float) -> float:
        return PAUSED_S


def choose(sim, *, mode: str, follow_clock: bool, dt: float, rtf: float, steps_per_pub: int,
           steps_per_end: int, sync_timeout: float, ros_now, warn):
    """The strategy of a run: lockstep and follow as ``sync.mode`` says;
    otherwise an external /clock when the plant follows one, as fast as
    possible at real_time_factor 0, else real time."""
    chunk = steps_per_pub * FAST_TICKS
    if mode == "lockstep":
        return LockstepPacing(sim, dt, steps_per_end, sync_timeout, rtf)
    if mode == "follow":
        idle = 0.05 if rtf == 0 else max(1e-3, min(0.05, steps_per_end * dt / rtf))
        return FollowPacing(sim, dt, chunk, rtf, idle)
    if follow_clock:
        return ExternalClockPacing(sim, dt, ros_now, warn, chunk)
    if rtf == 0:
        return FastPacing(sim, chunk)
    return RealTimePacing(sim, dt, rtf, steps_per_pub, steps_per_end)
