"""Validation of plant inputs, on plain Python values (no rclpy), so that it
can be fuzzed and unit-tested.  The node converts messages to these values,
and applies an input only if the function returns without raising.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import re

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


def check_stamp(stamp_s: float, clocks, tolerance_s: float = 3600.0) -> None:
    """Reject a stamp more than ``tolerance_s`` from every one of ``clocks``
    (e.g. the node's ROS clock and the plant's run time: users stamp with
    either); a zero stamp means 'now'."""
    if stamp_s == 0.0:
        return
    if not math.isfinite(stamp_s) or all(abs(stamp_s - c) > tolerance_s for c in clocks):
        raise InputRejected(f"header.stamp {stamp_s:.3f} s is more than {tolerance_s:g} s from "
                            f"the plant clocks ({', '.join(f'{c:.3f}' for c in clocks)} s)")
