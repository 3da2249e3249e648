"""When the plant steps: the node's schedules as pure Python (no rclpy, no
threads, the clock passed in), so that they can be unit-tested with a fake
clock.  The node's simulation thread asks them what to do and does it.

* :class:`RealTime`: steps owed against a wall clock scaled by the
  real-time factor (no drift: counted from the start, not per wake), the
  wake times of the ticks, and the late ticks and wakes.
* :func:`steps_until` : the steps left before ``run.duration``.
* :class:`Answers`: lockstep, which topics have answered a sample.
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
        """A wake at ``now``: counts it if late; returns the steps owed."""
        late = now - self.next_wake
        if late > self.pub_period:
            self.late_ticks += 1
        if late > self.tick:
            self.late_wakes += 1
        return self.owed(now)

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
    """Lockstep: the newest stamp (run time) each topic in ``topics`` has
    sent.  Sample t_n is answered once every topic has a stamp ≥ t_n (half a
    step of slack for rounding); a zero stamp ("now") answers only sample 0.
    The timeout counts only once some answer was seen (discovery does not
    trip it)."""

    def __init__(self, topics, dt: float):
        self.newest = {t: -math.inf for t in topics}
        self.dt = float(dt)
        self.seen = False

    def answer(self, topic: str, stamp: float | None) -> None:
        if topic in self.newest:
            self.newest[topic] = max(self.newest[topic], 0.0 if stamp is None else stamp)
            self.seen = True

    def answered(self, t_n: float) -> bool:
        return all(s >= t_n - 0.5 * self.dt for s in self.newest.values())

    def timed_out(self, waited: float, timeout: float) -> bool:
        return self.seen and timeout > 0 and waited > timeout
