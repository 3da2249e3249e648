"""What a plant gives the node and the command line (the contract's types:
``Advance``, ``Description``, ``Drawing``), and ``PlantBase``, the plant
stepped by one Newmark–GL integrator that the built-in planar models (and a
plug-in's, ``examples/twodof_model``) derive from.  The models themselves
live in ``fracdamp_ros.models``.

A plant holds its inputs (zero-order hold), advances n steps at a time and
exposes its state without copying any history.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .newmark import NewmarkGL


class Advance(NamedTuple):
    """Outputs of every step of one :meth:`Plant.advance` call (a
    NamedTuple: built at every step of a node, ~10x cheaper than a frozen
    dataclass)."""

    t: np.ndarray               # (n,) simulation time (s)
    end_displacement: np.ndarray  # (n,)
    bearing_forces: np.ndarray  # (n, B)
    u_at: np.ndarray | None = None   # (len(at), N) displacements after the steps asked for
    v_at: np.ndarray | None = None   # (len(at), N) velocities
    probes: np.ndarray | None = None  # (n, P + 1) probe readings (m) and keyphasor (rad): a rotor
    orbits: np.ndarray | None = None  # (n, 2P) x, y (m) of each probe's node


class Drawing(NamedTuple):
    """The geometry a plant's markers draw (m): the nodes' x along the
    frame, the shaft's diameter and the bearings' x; a spinning model adds
    its disks ((x, Disk), ...) and probes ((name, x), ...) and is drawn in
    3-D (``spinning``)."""

    x: np.ndarray
    diameter: float
    bearing_x: np.ndarray
    disks: tuple = ()
    probes: tuple = ()
    spinning: bool = False


class Description(NamedTuple):
    """What a plant is, as a program driving it needs to know (the ROS node
    builds its topics, recording, services and markers from this and knows
    nothing else of the model: ``models.contract``).  Built with named fields.

    ``name``: the model; ``frame``: the frame_id of its messages;
    ``end_x``: the x (m) of its end displacement's point.
    ``inputs``: what the plant can be given, each (name, what it sets,
    size): ``base`` (a displacement under each bearing, m, in
    ``bearing_names`` order), ``base_at`` (under some of them, by name),
    ``force`` (a force, N, and moment, N m, at one of ``n_nodes`` nodes),
    ``joints`` (commands on the state's coordinates, by joint name).
    ``outputs``: the quantities it gives, each (name, unit, shape):
    ``end_displacement``, ``bearing_forces``, ``state``, and optionally
    ``poles`` (the model's ``ModelSpec.poles``), ``modal``, ``markers``,
    ``probes``.  ``joint_names``: the state's coordinates in order.
    ``markers``: the :class:`Drawing` or None.  ``has_modes``: complex
    eigenmodes; ``has_initial_deflection``: the static-deflection start;
    ``live_params``: the parameters (by prefix) a running plant takes
    through ``prepare_change`` / ``apply_change``; ``joint_loads``: per
    joint, "force" (N), "moment" (N m) or "torque", what an effort on it is;
    ``velocity_joints``: (joint, its largest velocity command) for the
    joints a velocity command drives (a rotor's spin, 0 .. its drive's top
    speed); ``force_labels``: the columns of bearing_forces (default the
    bearing names); ``probe_names``: the probes' readings; ``modes_follow``:
    the modes change as it runs (the plant says when: ``modes_outdated``)."""

    name: str
    frame: str
    end_x: float
    joint_names: tuple
    n_nodes: int
    bearing_names: tuple
    inputs: tuple
    outputs: tuple
    markers: Drawing | None = None
    has_modes: bool = False
    has_initial_deflection: bool = False
    live_params: tuple = ()
    joint_loads: tuple = ()
    velocity_joints: tuple = ()
    force_labels: tuple = ()
    probe_names: tuple = ()
    modes_follow: bool = False

    def has_input(self, name: str) -> bool:
        return any(i[0] == name for i in self.inputs)

    def has_output(self, name: str) -> bool:
        return any(o[0] == name for o in self.outputs)


class PlantBase:
    """A plant stepped by one ``NewmarkGL``, keeping rules 2–5 of the plant
    contract (``fracdamp_ros.models.contract``).

    Subclasses set ``end_dof``, hold ``force`` (one entry per coordinate)
    and ``base`` (one per bearing), install their integrator in ``reset``
    through :meth:`_set_integrator`, and write ``describe``; the setters of
    ``force`` and ``base`` default to the coordinates themselves.
    """

    integrator: NewmarkGL
    end_dof: int
    bearing_names: tuple = ()     # the names ``describe`` gives its bearings (the node's)

    def __init__(self, dt, history, form, max_energy, substeps=1):
        self.dt, self.history, self.form = float(dt), history, form
        self.substeps = int(substeps)
        self._max_energy = float(max_energy)

    def _set_integrator(self, new: NewmarkGL) -> None:
        """Install a new integrator, reusing the old one's propagator when the
        system is unchanged, and build what its first advance needs."""
        new.adopt_propagator(getattr(self, "integrator", None))
        new.prepare(record_dofs=[self.end_dof])   # and the output rows advance() records: a first tick builds nothing
        self.integrator = new

    @property
    def max_energy(self) -> float:
        """Energy (J) above which the run is declared divergent."""
        return self._max_energy

    @max_energy.setter
    def max_energy(self, value: float) -> None:
        self._max_energy = self.integrator.max_energy = float(value)

    # -- inputs (rule 3; validated by the caller) -----------------------------
    def set_force(self, node: int, force: float, moment: float = 0.0) -> None:
        """A force (N) on coordinate ``node``, held until changed; a model
        whose nodes also turn overrides this to put ``moment`` on the rotation."""
        f = self.force.copy()
        f[node] = force
        self.force = f

    def set_base(self, *y: float) -> None:
        """Base displacement under each bearing (m), in bearing order."""
        if len(y) != len(self.base):
            raise ValueError(f"set_base needs {len(self.base)} values, got {len(y)}")
        self.base = np.array(y, dtype=float)

    def seismic_start(self, end_displacement: float = 3e-3) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__} has no static-deflection start")

    # -- live parameters and modes (rules 6 and 7): none unless a model has them
    def prepare_change(self, cfg):
        raise NotImplementedError(f"{type(self).__name__} takes no live parameters")

    def apply_change(self, prepared) -> None:
        raise NotImplementedError(f"{type(self).__name__} takes no live parameters")

    def modes_system(self, cfg=None):
        return None

    def modes_point(self):
        return None

    def modes_outdated(self, point) -> bool:
        return False

    def set_base_at(self, bearings, values) -> None:
        """The base under some bearings (indices in bearing order, m), the others kept."""
        b = self.base.copy()
        b[list(bearings)] = values
        self.base = b

    def set_joint_efforts(self, joints, efforts) -> None:
        """Loads on the state's coordinates (indices into the description's
        joint names: a force on a displacement, a moment on a rotation),
        the others kept."""
        f = self.force.copy()
        f[list(joints)] = efforts
        self.force = f

    def command_joints(self, joints, kinds, values) -> None:
        """Commands on the state's coordinates: efforts only (``kinds`` all "effort")."""
        self.set_joint_efforts(joints, values)


    def advance(self, n: int, at=()) -> Advance:
        """n steps with the held inputs: every step's end displacement and
        bearing forces, and the full state after each step number in ``at``
        (1..n, increasing)."""
        rec = self.integrator.advance(n, self.force, self.base, record_dofs=[self.end_dof], at=at)
        N = self.integrator.N
        return Advance(rec.t, rec.u[:, 0], rec.support_force, rec.states[:, :N], rec.states[:, N:])

    @property
    def n_steps(self) -> int:
        """Steps since the last reset."""
        return self.integrator.n

    @property
    def t(self) -> float:
        return self.integrator.t

    @property
    def u(self) -> np.ndarray:
        return self.integrator.u

    @property
    def v(self) -> np.ndarray:
        return self.integrator.v

    @property
    def end_displacement(self) -> float:
        return float(self.integrator.u[self.end_dof])

    def bearing_forces(self) -> np.ndarray:
        return self.integrator.support_forces()

    def history_info(self) -> dict:
        return self.integrator.history_info()


def closed_loop(plant: PlantBase, law, samples: int, steps_per_sample: int = 1, delay: int = 0):
    """The plant under a discrete-time control law, as the node's lockstep
    mode runs it with a controller.

    Sample n is the end displacement at t_n = t_0 + n · steps_per_sample · dt.
    ``law(t_n, y_n)`` returns the input that acts over [t_n, t_{n+1})
    (zero-order hold) — ``{"force": {node: (F, M)}, "base": (y_left, ...)}``,
    either key optional — or None to hold the previous one.  With ``delay``
    d > 0 the input computed from sample n acts from sample n + d (nothing
    is applied before).  Returns (t, y): the samples 0 … ``samples``.
    """
    if samples < 0 or steps_per_sample < 1 or delay < 0:
        raise ValueError("samples >= 0, steps_per_sample >= 1 and delay >= 0 are needed")
    t, y = [plant.t], [plant.end_displacement]
    waiting = [None] * delay
    for _ in range(samples):
        waiting.append(law(t[-1], y[-1]))
        u = waiting.pop(0)
        if u:
            for node, (force, moment) in u.get("force", {}).items():
                plant.set_force(node, force, moment)
            if "base" in u:
                plant.set_base(*u["base"])
        out = plant.advance(steps_per_sample)
        t.append(float(out.t[-1]))
        y.append(float(out.end_displacement[-1]))
    return np.array(t), np.array(y)
