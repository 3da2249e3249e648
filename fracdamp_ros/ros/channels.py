"""The node's topics as two tables: what comes in and what goes out.

**Inputs** (:data:`INPUTS`): one row per input topic — its name (the
*role*: the topic before remapping, the name ``sync.inputs`` and
``applied_inputs`` use), message type, the CDR reader of its bytes, the
validator that turns the fields into (key, value, stamp) or raises
InputRejected, the plant input it sets (the model's description must have
it), the plant setter, and whether lockstep/follow may wait for it.

**Outputs** (:data:`OUTPUTS`): one row per published topic — role, type,
QoS, when it is published, what the model must have for it to exist, and
its builder (a method of :class:`Builders`).

A new input topic is a row here, a validator and (for a new kind of input)
a plant setter; a new published quantity is a row and a builder.  The node
(``shaft_node``), the publishing (``outputs``) and the simulation thread
(``simulation``) read only these tables and the model's description.
"""
from __future__ import annotations

from collections.abc import Callable
import json
from typing import NamedTuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

from ..inputs import InputRejected, check_effort, parse_base_excitation, parse_base_vector, parse_force
from . import messages

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# Inputs: reliable, 3000 deep (3 s at 1 kHz): a 1 kHz command stream is not
# cut when the simulation thread falls behind, and a flood stays bounded
# (KEEP_ALL queued ~50 000 of a 10 kHz flood, which then acted seconds late).
INPUT_QOS = QoSProfile(depth=3000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
QOS = {"sample": 10, "deep": 1000, "latched": LATCHED}

MODAL_FIELDS = ("omega", "loss_factor", "q", "q_dot", "energy")
# pole_re/pole_im: the true pole s_r when pole_oscillatory = 1; otherwise the
# first real pole found (rigid body: 0) and pole_im = 0.  Never NaN.
EIGEN_FIELDS = ("omega", "loss_factor", "lambda_re", "lambda_im", "iterations", "residual", "rigid_body",
                "pole_re", "pole_im", "pole_oscillatory")
POLE_FIELDS = "re1,im1,re2,im2,omega_d,decay_rate,residual"


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def to_json(doc) -> str:
    """Strict JSON: a non-finite number raises ValueError (JSON has no NaN)."""
    return json.dumps(doc, allow_nan=False)


# ------------------------------------------------------------------ inputs
# A validator gets the simulation (``ctx``: its ``desc``, ``params`` and
# ``stamp_run``) and the reader's fields; returns (key, value, stamp): the
# plant input's key, its value, and the stamp as run time (None: "now").

def _check_base(ctx, data):
    """Unstamped: acts from the next step ("now")."""
    return ("base",), parse_base_excitation(data, len(ctx.desc.bearing_names), ctx.params["limits.max_base"]), None


def _check_base_stamped(ctx, fields):
    """x = the first bearing's base, y = the second's (m), acting from its
    stamp (two bearings, or one: the oscillator; more: base_excitation_joints)."""
    stamp, _frame, (x, y, z) = fields
    n = len(ctx.desc.bearing_names)
    if n > 2:
        raise InputRejected(f"base_excitation_stamped carries two bearings (x, y); this plant has {n}: "
                            f"use base_excitation_joints")
    value = parse_base_vector(x, y, z, n, ctx.params["limits.max_base"])
    return ("base",), value, ctx.stamp_run(stamp)


def _check_force(ctx, fields):
    """force.y (N) and torque.z (N m) at node_<i> (empty frame: force.node)."""
    stamp, frame, (fx, fy, fz, tx, ty, tz) = fields
    n_nodes, p = ctx.desc.n_nodes, ctx.params
    default = p["force.node"] if p["force.node"] >= 0 else n_nodes - 1
    f = parse_force(frame, fy, tz, default_node=default, n_nodes=n_nodes, max_force=p["limits.max_force"],
                    max_moment=p["limits.max_moment"], other_components=(fx, fz, tx, ty))
    return ("force", f.node), (f.force, f.moment), ctx.stamp_run(stamp)


def _check_joints(ctx, fields):
    """effort[i] on name[i]: a force (N) on a displacement joint (``w_<n>``),
    a moment (N m) on a rotation (``theta_<n>``); the joints not named keep
    their loads.  A message without efforts, with an unknown or repeated
    name, or a non-finite or too large effort is rejected."""
    stamp, _frame, names, _pos, _vel, effort = fields
    desc, p = ctx.desc, ctx.params
    if not names or len(effort) != len(names):
        raise InputRejected(f"joint_commands needs one effort per name ({len(names)} names, {len(effort)} efforts)")
    if len(set(names)) != len(names):
        raise InputRejected("joint_commands names a joint twice")
    index = ctx.joint_index
    idx, vals = [], []
    for name, e in zip(names, effort):
        j = index.get(name)
        if j is None:
            raise InputRejected(f"unknown joint {name!r} (joints: {desc.joint_names[0]} .. {desc.joint_names[-1]})")
        limit = p["limits.max_moment"] if desc.joint_loads[j] == "moment" else p["limits.max_force"]
        idx.append(j)
        vals.append(check_effort(name, e, limit))
    return ("joints", tuple(idx)), tuple(vals), ctx.stamp_run(stamp)


def _check_base_joints(ctx, fields):
    """position[i] = the base displacement (m) under bearing name[i]; the
    bearings not named keep theirs; acts from its stamp."""
    stamp, _frame, names, position, _vel, _eff = fields
    bearings = ctx.desc.bearing_names
    if not names or len(position) != len(names):
        raise InputRejected(f"base_excitation_joints needs one position per name ({len(names)} names, "
                            f"{len(position)} positions)")
    if len(set(names)) != len(names):
        raise InputRejected("base_excitation_joints names a bearing twice")
    unknown = [n for n in names if n not in bearings]
    if unknown:
        raise InputRejected(f"unknown bearing(s) {unknown} (bearings: {list(bearings)})")
    idx = tuple(bearings.index(n) for n in names)
    vals = tuple(check_effort(f"base under {n}", y, ctx.params["limits.max_base"]) for n, y in zip(names, position))
    return ("base_at", idx), vals, ctx.stamp_run(stamp)


def _set_base_at(plant, key, value):
    plant.set_base_at(key[1], value)


def _set_joints(plant, key, value):
    plant.set_joint_efforts(key[1], value)


def _set_base(plant, key, value):
    plant.set_base(*value)


def _set_force(plant, key, value):
    plant.set_force(key[1], *value)


class InputTopic(NamedTuple):
    role: str
    type: type
    read: Callable            # CDR bytes -> fields (raises messages.CdrError)
    check: Callable           # (ctx, fields) -> (key, value, stamp); raises InputRejected
    sets: str                 # the description's input it sets
    setter: Callable          # (plant, key, value): the value acts from now on
    lockstep: bool            # may be a sync.inputs topic


INPUTS = (
    InputTopic("base_excitation", Float64MultiArray, messages.read_float64_array, _check_base, "base",
               _set_base, True),
    InputTopic("base_excitation_stamped", Vector3Stamped, messages.read_vector3_stamped, _check_base_stamped,
               "base", _set_base, True),
    InputTopic("force", WrenchStamped, messages.read_wrench_stamped, _check_force, "force", _set_force, True),
    InputTopic("base_excitation_joints", JointState, messages.read_joint_state, _check_base_joints, "base_at",
               _set_base_at, True),
    InputTopic("joint_commands", JointState, messages.read_joint_state, _check_joints, "joints", _set_joints, True),
)
SETTERS = {row.sets: row.setter for row in INPUTS}   # the plant setter of each input key


# ----------------------------------------------------------------- outputs
class Builders:
    """The output messages of one model (CDR bytes, ``ros.messages``)."""

    MARKER_SCALE_M = 0.1      # the drawn deflection peaks at this (m), magnified at most 100x

    def __init__(self, desc):
        self.desc = desc
        self._joints = messages.JointStates(desc.joint_names, desc.frame)
        self._markers = messages.ShaftMarkers(*desc.markers, desc.frame) if desc.markers else None

    def end_displacement(self, t, w):
        return messages.point_stamped(_ns(t), self.desc.frame, self.desc.end_x, float(w))

    def bearing_forces(self, t, forces):
        return messages.table([("bearing:" + ",".join(self.desc.bearing_names), len(forces))], forces)

    def shaft_state(self, t, u, v):
        return self._joints.build(_ns(t), u, v)

    def modal(self, t, modes, q, qd, e):
        n = q.size
        rows = np.column_stack((modes.omega[:n], modes.loss_factor[:n], q, qd, e))
        return messages.table([("mode", n), ("quantity:" + ",".join(MODAL_FIELDS), len(MODAL_FIELDS))], rows)

    def markers(self, t, u):
        """The deflection w scaled to MARKER_SCALE_M at most (at most 100x), along the shaft."""
        w = u[0::2]
        peak = float(np.max(np.abs(w)))
        scale = min(self.MARKER_SCALE_M / max(peak, 1e-6), 100.0) if peak > 0 else 1.0
        return self._markers.build(_ns(t), w * scale)

    def eigenmodes(self, t, modes):
        rows = np.array([[m.omega, m.loss_factor, m.lam.real, m.lam.imag, m.iterations, m.residual,
                          float(m.rigid_body), *_pole_columns(m)] for m in modes.modes], float)
        return messages.table([("mode", len(rows)), ("quantity:" + ",".join(EIGEN_FIELDS), len(EIGEN_FIELDS))],
                              rows)

    def poles(self, t, doc):
        (r1, i1), (r2, i2) = doc["poles"][0], doc["poles"][1]
        vals = [r1, i1, r2, i2, doc["omega_d"], doc["decay_rate"], doc["residual"]]
        return messages.table([(POLE_FIELDS, len(vals))], vals)

    def clock(self, t):
        return messages.clock(_ns(t))

    def applied_inputs(self, t, records):
        return messages.string(to_json(records))

    def diagnostics(self, t, status):
        da = DiagnosticArray(status=[status])
        da.header.stamp = messages.stamp_msg(_ns(t))
        return da


def _pole_columns(mode):
    """(pole_re, pole_im, pole_oscillatory) of an eigenmodes row."""
    if mode.pole is not None:
        return mode.pole.real, mode.pole.imag, 1.0
    return (mode.real_poles[0] if mode.real_poles else 0.0), 0.0, 0.0


class OutputTopic(NamedTuple):
    role: str
    type: type
    qos: str                  # a key of QOS
    when: str                 # "sample" (end_displacement rate), "tick" (publish_rate), "change", "1 Hz"
    needs: str | None         # the model must have this output ("modal"), or "own_clock" / "modes"
    build: Callable           # a method of Builders: (builders, t, ...) -> message


OUTPUTS = (
    OutputTopic("end_displacement", PointStamped, "sample", "sample", "end_displacement",
                Builders.end_displacement),
    OutputTopic("shaft_state", JointState, "sample", "tick", "state", Builders.shaft_state),
    OutputTopic("bearing_forces", Float64MultiArray, "sample", "tick", "bearing_forces", Builders.bearing_forces),
    OutputTopic("modal", Float64MultiArray, "sample", "tick", "modal", Builders.modal),
    OutputTopic("eigenmodes", Float64MultiArray, "latched", "change", "modal", Builders.eigenmodes),
    OutputTopic("poles", Float64MultiArray, "latched", "change", None, Builders.poles),
    OutputTopic("markers", MarkerArray, "sample", "tick", "markers", Builders.markers),
    OutputTopic("/diagnostics", DiagnosticArray, "sample", "1 Hz", None, Builders.diagnostics),
    OutputTopic("applied_inputs", String, "deep", "tick", None, Builders.applied_inputs),
    OutputTopic("/clock", Clock, "sample", "tick", "own_clock", Builders.clock),
)


def available(row: OutputTopic, desc, own_clock: bool) -> bool:
    """Whether a plant of description ``desc`` publishes ``row``."""
    if row.needs is None:
        return True
    if row.needs == "own_clock":
        return own_clock
    return desc.has_output(row.needs)
