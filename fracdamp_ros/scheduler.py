"""When the plant steps: the node's schedules as pure Python (no rclpy, no
threads, the clock passed in), so that they can be unit-tested with a fake
clock.  The node's simulation thread asks them what to do and does it.

* :class:`RealTime`: steps owed against a wall clock scaled by the
  real-time factor (no drift: counted from the start, not per wake), the
  wake times of the ticks, and the late ticks and wakes.
* :func:`steps_until` : the steps left before ``run.duration``.
* :class:`Answers`: lockstep, which topics have answered the pending sample.
* :class:`Follow`: follow, how far the inputs' stamps let the plant run.
"""
from __future__ import annotations

import math

# A fast end_displacement is published as it happens: the plant wakes at
# every sample (a plain subscriber then receives a 1 kHz sample 0.7 ms after
# its stamp, median; with 5-sample bursts it was 3.6 ms), but not more often
# than every MIN_TICK_S of wall time (a 10 kHz output comes in bursts of 10).
MIN_TICK_S = 1e-3


class RealTime:
    """Steps owed = (now - t0) · rtf / dt - steps done, for a clock ``now``
    in seconds (time.monotonic in the node).

    It wakes every ``tick``: the publish period, or the end_displacement
    period when that is shorter, but at least MIN_TICK_S of wall time; a
    wake later than a publish period counts as a late tick, one later than
    a tick as a late wake.
    """

    def __init__(self, dt: float, rtf: float, steps_per_pub: int, steps_per_end: int, now: float):
        self.dt, self.rtf = float(dt), float(rtf)
        floor = math.ceil(MIN_TICK_S * self.rtf / self.dt - 1e-9)       # steps in MIN_TICK_S
        self.tick = min(steps_per_pub, max(steps_per_end, floor)) * self.dt / self.rtf
        self.pub_period = steps_per_pub * self.dt / self.rtf
        self.late_ticks = self.late_wakes = 0
        self.stall_s = 0.0          # the longest stall (a wake that late, s of wall time) since the start
        self.restart(now)

    def restart(self, now: float) -> None:
        """Count from ``now`` again (a reset: the plant's clock restarts)."""
        self.t0, self.done = now, 0
        self.next_wake = now + self.tick

    def timeout(self, now: float) -> float:
        """Seconds to sleep until the next wake (≤ 0: due)."""
        return self.next_wake - now

    def due(self, now: float) -> int:
        """Steps the clock has reached since the start."""
        return int((now - self.t0) * self.rtf / self.dt + 1e-9)

    def owed(self, now: float) -> int:
        """Steps the clock has reached and the plant has not taken."""
        return self.due(now) - self.done

    def woke(self, now: float) -> int:
        """A wake at ``now``: counts every publish period it missed as a late
        tick (a stall of 2 s at 100 Hz: 199), a wake later than a tick as a
        late wake, and keeps the longest stall; returns the steps owed."""
        late = now - self.next_wake
        if late > self.pub_period:
            self.late_ticks += int(late / self.pub_period + 1e-9)
            self.stall_s = max(self.stall_s, late)
        if late > self.tick:
            self.late_wakes += 1
        return self.owed(now)

    def behind(self, now: float) -> bool:
        """More than a publish period of steps owed: still catching up."""
        return self.owed(now) * self.dt / self.rtf > self.pub_period

    def took(self, n: int) -> None:
        self.done += int(n)

    def may_lead(self, now: float) -> bool:
        """An input may be taken one step ahead of the clock, never more."""
        return self.done <= self.due(now)

    def schedule(self, now: float) -> None:
        """The next wake: the next tick boundary after ``now`` (a missed
        tick is not made up by waking twice)."""
        self.next_wake = self.t0 + (math.floor((now - self.t0) / self.tick) + 1) * self.tick


def steps_until(duration: float, run_time: float, dt: float, n: int) -> int:
    """Of ``n`` steps, how many may be taken before ``duration`` (s) of run
    time (0 = no limit)."""
    if duration <= 0:
        return n
    return max(0, min(n, int(round((duration - run_time) / dt))))


class Answers:
    """Lockstep: the sample pending at t_n (``expect``) is released once
    every topic in ``topics`` has sent, while it was pending, a message
    stamped within its period [t_n, t_n + period) (a thousandth of a step
    of slack for the rounding of stamps to nanoseconds).  A zero stamp
    ("now") answers sample 0 only.  A message
    answers at most one sample: the one whose period holds its stamp.  One
    stamped ahead of the pending sample (a source such as ``excite`` that
    sends ahead) acts at its own step and answers its own sample when that
    one is pending (a single message stamped 5 s ahead cannot open the loop
    for 5 s, only release the sample at 5 s); one stamped before acts at
    once, late.  The timeout counts only once some answer was seen (discovery
    does not trip it)."""

    def __init__(self, topics, dt: float, period: float | None = None):
        self.topics = tuple(topics)
        self.dt = float(dt)
        self.period = float(period if period is not None else dt)
        self.t_n = 0.0
        self.got = set()
        self.seen = False
        self.early = {t: set() for t in self.topics}     # per topic: indices of samples answered ahead

    MAX_EARLY = 100_000          # samples answered ahead that are kept, per topic (oldest dropped first)

    def _index(self, s: float) -> int:
        """The sample whose period [t_k, t_k + period) holds stamp s."""
        return int(math.floor((s + 1e-3 * self.dt) / self.period))

    def expect(self, t_n: float) -> None:
        """Sample t_n (run time, s) is published and waits for its answers
        (those that came ahead of it count)."""
        if t_n != self.t_n:
            self.t_n, self.got = float(t_n), set()
            k = self._index(t_n)
            for topic, ahead in self.early.items():
                if k in ahead:
                    self.got.add(topic)
                for old in [i for i in ahead if i <= k]:
                    ahead.discard(old)

    def answer(self, topic: str, stamp: float | None) -> bool:
        """A message on ``topic`` stamped ``stamp`` (run time; None: "now");
        True if it answers the pending sample."""
        if topic not in self.topics:
            return False
        self.seen = True
        s = 0.0 if stamp is None else stamp          # "now": sample 0's answer
        slack = 1e-3 * self.dt
        if self.t_n - slack <= s < self.t_n + self.period - slack:
            self.got.add(topic)
            return True
        if s >= self.t_n + self.period - slack:      # ahead: its own sample's answer, once that one is pending
            ahead = self.early[topic]
            if len(ahead) >= self.MAX_EARLY:
                ahead.discard(min(ahead))
            ahead.add(self._index(s))
        return False

    def answered(self) -> bool:
        return all(t in self.got for t in self.topics)

    def timed_out(self, waited: float, timeout: float) -> bool:
        return self.seen and timeout > 0 and waited > timeout


class Follow:
    """Follow: an open-loop source (``excite``, a replay) stamps its inputs
    ahead of the plant; the plant may run up to the newest stamp that every
    topic in ``topics`` has sent, never past it, so that every input acts at
    its stamp's step however fast or slow the source and the machine are.
    Each input is given as the run step it acts from (``InputSchedule.add``
    names it); an unstamped input covers nothing."""

    def __init__(self, topics):
        self.newest = {t: None for t in topics}

    def answer(self, topic: str, step: int | None) -> None:
        if topic in self.newest and step is not None:
            old = self.newest[topic]
            self.newest[topic] = step if old is None else max(old, step)

    def limit(self) -> int | None:
        """The run step the plant may run up to (it may take the steps
        before it); None until every topic has sent a stamped input."""
        if any(s is None for s in self.newest.values()):
            return None
        return min(self.newest.values())
