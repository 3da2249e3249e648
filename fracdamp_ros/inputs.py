"""Validation of plant inputs, on plain Python values (no rclpy), so that it
can be fuzzed and unit-tested.  The node converts messages to these values,
and applies an input only if the function returns without raising.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
import math
import re
from typing import NamedTuple

# Limits that separate a plausible input from garbage.  A 1 m, 40 mm steel
# shaft deflects ~0.1 mm under 100 N; 1e5 N (10 t) or 0.05 m of base motion
# (50 × a typical bearing clearance) is far past anything physical here.
DEFAULT_MAX_FORCE = 1e5      # N
DEFAULT_MAX_MOMENT = 1e4     # N m
DEFAULT_MAX_BASE = 0.05      # m
# ASCII digits only, nothing after them (not even a newline): fullmatch, not $
_FRAME = re.compile(r"node_([0-9]{1,6})")


class InputRejected(ValueError):
    """An input that cannot be applied; the message says why."""


@dataclass(frozen=True)
class ForceInput:
    node: int
    force: float
    moment: float


def _finite(name, x, limit):
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise InputRejected(f"{name} is not a number: {x!r}") from None
    if not math.isfinite(x):
        raise InputRejected(f"{name} is not finite: {x!r}")
    if abs(x) > limit:
        raise InputRejected(f"{name} = {x:g} exceeds the limit {limit:g}")
    return x


def parse_base_excitation(data, n_bearings: int = 2, max_base: float = DEFAULT_MAX_BASE):
    """``[y_left, y_right]`` (m), or one value that moves both bearings."""
    try:
        values = list(data)
    except TypeError:
        raise InputRejected("base_excitation data is not a sequence") from None
    if len(values) == 1:
        values = values * n_bearings
    if len(values) != n_bearings:
        raise InputRejected(f"base_excitation needs 1 or {n_bearings} values, got {len(values)}")
    return tuple(_finite(f"base_excitation[{i}]", v, max_base) for i, v in enumerate(values))


def parse_base_vector(x, y, z, n_bearings: int = 2, max_base: float = DEFAULT_MAX_BASE):
    """base_excitation_stamped's vector: x = y_left, y = y_right (m); z must
    be finite (unused); a one-bearing plant (the oscillator) takes x, y = 0."""
    if n_bearings == 1 and y != 0.0:
        raise InputRejected("the oscillator has one base: vector.y must be 0")
    values = parse_base_excitation((x,) if n_bearings == 1 else (x, y), n_bearings, max_base)
    _finite("vector.z", z, math.inf)
    return values


def parse_force(frame_id: str, force_y, torque_z, *, default_node: int, n_nodes: int,
                max_force: float = DEFAULT_MAX_FORCE, max_moment: float = DEFAULT_MAX_MOMENT,
                other_components=()) -> ForceInput:
    """A transverse force and bending moment at ``node_<i>`` (0-based) or, for
    an empty frame_id, at ``default_node``.  Other wrench components must be
    finite (they are ignored: the model is planar)."""
    if not isinstance(frame_id, str):
        raise InputRejected("frame_id is not a string")
    if frame_id == "":
        node = default_node
    else:
        m = _FRAME.fullmatch(frame_id)
        if m is None:
            raise InputRejected(f"frame_id {frame_id!r} is not of the form node_<i>")
        node = int(m.group(1))
    if not 0 <= node < n_nodes:
        raise InputRejected(f"node {node} does not exist (nodes 0..{n_nodes - 1})")
    for i, v in enumerate(other_components):
        _finite(f"wrench component {i}", v, math.inf)
    return ForceInput(node, _finite("force.y", force_y, max_force),
                      _finite("torque.z", torque_z, max_moment))


def check_effort(name: str, value, limit: float) -> float:
    """A joint effort: finite and within ``limit``."""
    return _finite(f"effort on {name}", value, limit)


def check_command(what: str, value, limit: float) -> float:
    """A commanded value (a speed): finite and within ``limit``."""
    return _finite(what, value, limit)


def check_stamp(stamp_s: float, clocks, tolerance_s: float = 3600.0) -> None:
    """Reject a stamp more than ``tolerance_s`` from every one of ``clocks``
    (e.g. the node's ROS clock and the plant's run time: users stamp with
    either); a zero stamp means 'now'."""
    if stamp_s == 0.0:
        return
    if not math.isfinite(stamp_s) or all(abs(stamp_s - c) > tolerance_s for c in clocks):
        raise InputRejected(f"header.stamp {stamp_s:.3f} s is more than {tolerance_s:g} s from "
                            f"the plant clocks ({', '.join(f'{c:.3f}' for c in clocks)} s)")


class Applied(NamedTuple):
    """An input as it acted (or was superseded): the applied_inputs record
    (a NamedTuple: one per command, at 1 kHz)."""

    topic: str            # "force", "base_excitation", "base_excitation_stamped"
    key: tuple            # what it sets: ("force", node) or ("base",)
    value: tuple          # (force, moment) or the base displacements
    step: int             # run step from which it acts: the step that starts at step·dt
    stamp: float | None   # its stamp in run time (s); None: "now" (stamp 0 or no header)
    late: bool            # stamped before the step it could still act from
    superseded: bool      # replaced by a later input for the same key acting from the same step

    def as_dict(self, dt: float, t0: float = 0.0) -> dict:
        """The record in JSON form; times (s) in run time + ``t0`` (the ROS time of run time 0)."""
        return {"topic": self.topic, "key": list(self.key), "value": list(self.value), "step": self.step,
                "t": t0 + self.step * dt, "stamp": None if self.stamp is None else t0 + self.stamp,
                "late": self.late, "superseded": self.superseded}


class InputSchedule:
    """Inputs waiting for the step they act from (pure Python, no rclpy).

    A stamped input acts from the first step that starts at or after its
    stamp (zero-order hold from there); a stamp before the next step acts
    at once and counts as late; no stamp ("now") acts from the next step.
    Inputs for the same key acting from the same step: the last to arrive
    wins, the others count as superseded.  Stamps more than ``horizon_s``
    ahead are refused, and at most ``max_pending`` inputs wait.

    Not thread-safe by itself: the node calls it under its lock.
    """

    def __init__(self, dt: float, horizon_s: float = 10.0, max_pending: int = 100_000):
        self.dt = float(dt)
        self.horizon_s = float(horizon_s)
        self.max_pending = int(max_pending)
        self._pending = []          # (step, seq, Applied), sorted: seq breaks ties, so no Applied is compared
        self._seq = 0
        self.counts = {"received": 0, "applied": 0, "superseded": 0, "late": 0}

    def add(self, topic: str, key: tuple, value: tuple, stamp: float | None, next_step: int) -> Applied:
        """Queue an input; ``stamp`` in run time (s) or None; ``next_step``
        the run step the plant takes next.  Raises InputRejected."""
        if stamp is None:
            step, late = next_step, False
        else:
            if not math.isfinite(stamp):
                raise InputRejected(f"stamp {stamp!r} is not finite")
            step = math.ceil(stamp / self.dt - 1e-9)
            if step - next_step > self.horizon_s / self.dt:
                raise InputRejected(f"stamp {stamp:.6f} s is more than {self.horizon_s:g} s ahead of the plant "
                                    f"({next_step * self.dt:.6f} s)")
            late = step < next_step
            step = max(step, next_step)
        if len(self._pending) >= self.max_pending:
            raise InputRejected(f"{self.max_pending} inputs already wait for their steps")
        rec = Applied(topic, key, tuple(value), int(step), stamp, late, False)
        self._seq += 1
        bisect.insort(self._pending, (rec.step, self._seq, rec))
        self.counts["received"] += 1
        return rec

    def next_step(self) -> int | None:
        """The earliest step an input waits for (None if none waits)."""
        return self._pending[0][0] if self._pending else None

    def due(self, step: int) -> list[Applied]:
        """Take every input acting at or before ``step``, returned as acting
        from ``step`` (where the plant took them): per key the last one
        acts, the earlier ones are returned superseded."""
        n = bisect.bisect_right(self._pending, (step, math.inf))
        taken, self._pending = [e[2] for e in self._pending[:n]], self._pending[n:]
        last = {}
        for rec in taken:                       # (step, arrival) order: the last wins
            last[rec.key] = rec
        out = []
        for rec in taken:
            sup = last[rec.key] is not rec
            out.append(rec._replace(step=step, superseded=sup))
            self.counts["superseded" if sup else "applied"] += 1
            self.counts["late"] += int(rec.late)      # applied or superseded: late is apart
        return out

    def clear(self) -> None:
        self._pending = []
