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

from ..inputs import InputRejected, check_command, check_effort, parse_base_excitation, parse_base_vector, parse_force
from . import messages

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# Inputs: reliable, 3000 deep (3 s at 1 kHz): a 1 kHz command stream is not
# cut when the simulation thread falls behind, and a flood stays bounded
# (KEEP_ALL queued ~50 000 of a 10 kHz flood, which then acted seconds late).
INPUT_QOS = QoSProfile(depth=3000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
QOS = {"sample": 10, "deep": 1000, "latched": LATCHED}

MODAL_FIELDS = ("omega", "loss_factor", "q", "q_dot", "energy")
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


def _per_joint(values, names, has, what):
    """``values`` as one entry per name (NaN: nothing asked).  Full length:
    as they are (ros-controls' joint_state_topic_hardware_interface: NaN
    where a joint has no such command interface; PickNik's
    topic_based_ros2_control of 2022-23: 0.0 there).  Shorter (PickNik's
    current write(): only the interfaces a joint defines, in joint order):
    the k-th value belongs to the k-th named joint that has this
    interface here."""
    nan = float("nan")
    if len(values) == len(names):
        return [float(v) for v in values]
    owners = [i for i, n in enumerate(names) if has(n)]
    if len(values) > len(owners):
        raise InputRejected(f"joint_commands: {len(values)} {what} values for {len(names)} names, "
                            f"of which {len(owners)} take a {what}")
    out = [nan] * len(names)
    for i, v in zip(owners, values):
        out[i] = float(v)
    return out


def _asks(v: float) -> bool:
    """A value that asks for something: not NaN and not 0.0 (the filler of
    the interfaces a joint does not have)."""
    return v == v and v != 0.0


def _check_joints(ctx, fields):
    """The command side of a topic-based ros2_control hardware interface,
    in either package's convention (see ``_per_joint``): effort[i] on
    name[i] a force (N) on a displacement joint (``w_<n>``, ``x_<n>``), a
    moment (N m) on a rotation (``theta_<n>``, ``rx_<n>``), a motor torque
    on a rotor's ``spin``; velocity[i] a speed command (rad/s) on a joint
    that takes one (``spin``).  A value on an interface a joint does not
    have is refused only when it asks for something (not 0.0, not NaN);
    position is such an interface for every joint.  ``spin`` with both: the
    one that is not 0/NaN acts (both 0: a speed command of 0; both
    non-zero: refused).  The joints not named keep their loads.  A message
    with an unknown or repeated name, nothing asked, or a non-finite or too
    large value is rejected."""
    stamp, _frame, names, position, velocity, effort = fields
    desc, p = ctx.desc, ctx.params
    if not names or len(set(names)) != len(names):
        raise InputRejected("joint_commands names no joint, or one twice")
    index, velocity_max = ctx.joint_index, dict(desc.velocity_joints)
    for name in names:
        if name not in index:
            raise InputRejected(f"unknown joint {name!r} (joints: {desc.joint_names[0]} .. {desc.joint_names[-1]})")
    eff = _per_joint(effort, names, lambda n: True, "effort")
    vel = _per_joint(velocity, names, lambda n: n in velocity_max, "velocity")
    pos = _per_joint(position, names, lambda n: False, "position")
    idx, kinds, vals = [], [], []
    for i, name in enumerate(names):
        j = index[name]
        if _asks(pos[i]):
            raise InputRejected(f"joint {name} takes no position command")
        speed, torque = vel[i], eff[i]
        if name in velocity_max:
            use_speed = speed == speed and not _asks(torque)
            if _asks(speed) and _asks(torque):
                raise InputRejected(f"{name}: a speed ({speed:g}) and a torque ({torque:g}) at once")
            if use_speed:
                limit = velocity_max[name]
                v = check_command(f"{name} speed", speed, limit)
                if v < 0:
                    raise InputRejected(f"{name} speed {speed:g} is negative (the drive turns one way: 0 .. {limit:g})")
                idx.append(j)
                kinds.append("velocity")
                vals.append(v)
                continue
        elif _asks(speed):
            raise InputRejected(f"joint {name} takes no velocity command (only {list(velocity_max)})")
        if torque != torque:
            if not effort and not velocity:
                raise InputRejected(f"joint_commands needs one effort or velocity per name ({len(names)} names)")
            continue                                # nothing asked of this joint
        limit = p["limits.max_force"] if desc.joint_loads[j] == "force" else p["limits.max_moment"]
        idx.append(j)
        kinds.append("effort")
        vals.append(check_effort(name, torque, limit))
    if not idx:
        raise InputRejected(f"joint_commands asks nothing of {list(names)} (every value NaN)")
    return ("joints", tuple(idx), tuple(kinds)), tuple(vals), ctx.stamp_run(stamp)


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
    plant.command_joints(key[1], key[2], value)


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
        self._probes = messages.JointStates(desc.probe_names, desc.frame) if desc.probe_names else None
        self._markers = messages.markers_for(desc.markers, desc.frame) if desc.markers is not None else None
        self._force_label = "bearing:" + ",".join(desc.force_labels or desc.bearing_names)

    def end_displacement(self, t, w):
        """The end's deflection: y = w (planar), or y, z = x, y (a rotor, drawn along the frame's x)."""
        if np.ndim(w):
            return messages.point_stamped(_ns(t), self.desc.frame, self.desc.end_x, float(w[0]), float(w[1]))
        return messages.point_stamped(_ns(t), self.desc.frame, self.desc.end_x, float(w))

    def bearing_forces(self, t, forces):
        return messages.table([(self._force_label, len(forces))], forces)

    def probes(self, t, readings, orbits):
        """The probes' readings (m) and the keyphasor φ (rad) by name;
        ``orbits`` (x, y of each probe's node) feed the markers' orbit trails."""
        if self._markers is not None:
            self._markers.trail(orbits)
        return self._probes.build(_ns(t), readings, ())

    def shaft_state(self, t, u, v):
        return self._joints.build(_ns(t), u, v)

    def modal(self, t, modes, q, qd, e):
        n = q.size
        rows = np.column_stack((modes.omega[:n], modes.loss_factor[:n], q, qd, e))
        return messages.table([("mode", n), ("quantity:" + ",".join(MODAL_FIELDS), len(MODAL_FIELDS))], rows)

    def markers(self, t, u):
        """The deflected line (w, or a rotor's x and y) scaled to MARKER_SCALE_M at most (at most 100x)."""
        return self._markers.drawing(_ns(t), u, self.MARKER_SCALE_M)

    def eigenmodes(self, t, modes):
        """One row per mode; the columns are the model's (its modes' ``FIELDS``)."""
        rows = modes.columns()
        return messages.table([("mode", len(rows)), ("quantity:" + ",".join(modes.FIELDS), len(modes.FIELDS))],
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
    # the same state under robot_state_publisher's and ros2_control's name (remap it:
    # -r joint_states:=/robot_joint_states for topic_based_ros2_control's default)
    OutputTopic("joint_states", JointState, "sample", "tick", "state", Builders.shaft_state),
    OutputTopic("bearing_forces", Float64MultiArray, "sample", "tick", "bearing_forces", Builders.bearing_forces),
    OutputTopic("modal", Float64MultiArray, "sample", "tick", "modal", Builders.modal),
    OutputTopic("eigenmodes", Float64MultiArray, "latched", "change", "modes", Builders.eigenmodes),
    OutputTopic("poles", Float64MultiArray, "latched", "change", "poles", Builders.poles),
    OutputTopic("markers", MarkerArray, "sample", "tick", "markers", Builders.markers),
    OutputTopic("probes", JointState, "sample", "sample", "probes", Builders.probes),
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
    if row.needs == "modes":
        return desc.has_modes
    return desc.has_output(row.needs)
