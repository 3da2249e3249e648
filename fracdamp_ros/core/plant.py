"""Streaming plants for the node and the command line: the FE shaft on
fractional bearings, and the 1-DOF oscillator, behind one small interface.

A plant holds its inputs (zero-order hold), advances n steps at a time and
exposes its state without copying any history.
"""
from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np

from .newmark import DEFAULT_SUBSTEPS, NewmarkGL
from .shaft import Bearing, Shaft, ShaftGeometry

# The paper's seismic test (docs/model.md, 'Seismic test'): 3 mm at the right end,
# static deflection, release; T = 1 s in 1000 steps, 60 elements.
SEISMIC_CASES = {
    1: dict(alpha=1.0, k=1e4, c=50.0, expect="classical decaying vibration"),
    2: dict(alpha=1.0, k=1e4, c=500.0, expect="supercritical: returns without oscillating"),
    3: dict(alpha=0.6, k=1e4, c=5000.0, expect="returns oscillating about a drifting equilibrium, no sign change"),
    4: dict(alpha=0.6, k=1e5, c=50.0, expect="rigid-body motion plus the first modes"),
}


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


def _io(n_nodes, bearing_names, n_state, n_modal=0):
    inputs = (("base", "base displacement under each bearing (m)", len(bearing_names)),
              ("base_at", "base displacement under some bearings, by name (m)", len(bearing_names)),
              ("force", "force (N) and moment (N m) at a node", n_nodes),
              ("joints", "efforts on the state's coordinates (N, N m), by joint name", n_state))
    outputs = [("end_displacement", "m", ()), ("bearing_forces", "N", (len(bearing_names),)),
               ("state", "m, rad; m/s, rad/s", (2, n_state)),
               ("poles", "1/s", (7,))]          # of the oscillator.* parameters (topic and service)
    if n_modal:         # a shaft: modal quantities, and a deflected line to draw
        outputs += [("modal", "q: kg^0.5 m; energy: J", (n_modal, 5)), ("markers", "m", (n_nodes,))]
    return inputs, tuple(outputs)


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


class ShaftPlant(PlantBase):
    """The FE shaft on fractional bearings, stepped by Newmark–GL: the
    paper's two end bearings (``left``, ``right``), or ``bearings``, a list
    of (node, Bearing).  ``substeps`` defaults to the node's and the CLI's
    (32) with the bounded history, where they cost nothing at run time, and
    to 1 with the full GL history, which takes them one by one; the paper's
    own scheme is ``substeps=1`` (a 1 ms, 100 N pulse at mid-span: 19.9 % of
    the peak off the exact solution at 1, 0.45 % at 32)."""

    def __init__(self, geom: ShaftGeometry = ShaftGeometry(), left: Bearing = Bearing(),
                 right: Bearing | None = None, dt: float = 1e-3, history: str = "soe",
                 form: str = "caputo", n_modal: int = 10, max_energy: float = 1e12,
                 substeps: int | None = None, bearings=None):
        if substeps is None:
            substeps = DEFAULT_SUBSTEPS if history == "soe" else 1
        super().__init__(dt, history, form, max_energy, substeps)
        self.shaft = Shaft(geom, left, right, bearings=bearings)
        self.end_dof = self.shaft.end_dof
        self.n_modal = min(int(n_modal), self.shaft.N)
        self._modal_basis = (None, None)
        self.reset()

    def _integrator(self, shaft: Shaft, **state) -> NewmarkGL:
        """Newmark–GL for ``shaft`` with this plant's step and choices."""
        return NewmarkGL(shaft.M, shaft.K_shaft, shaft.bearing_dofs, shaft.k, shaft.c, shaft.alpha, self.dt,
                         history=self.history, form=self.form, max_energy=self.max_energy,
                         substeps=self.substeps, **state)

    def _make_integrator(self, u0):
        self._set_integrator(self._integrator(self.shaft, u0=u0, F0=self.force, y0=self.base))

    # -- inputs (already validated by the caller) --------------------------
    def set_force(self, node: int, force: float, moment: float = 0.0) -> None:
        """Point force (N) and moment (N m) at ``node``, held until changed."""
        dw, dth = self.shaft.node_dof(node), self.shaft.node_dof(node, True)
        f = self.force.copy()
        f[dw], f[dth] = force, moment
        self.force = f

    # -- parameters --------------------------------------------------------
    def set_bearing(self, j: int, **changes) -> None:
        """Change k, c and/or α of bearing j (in node order: 0 left); history kept.
        Invalid values raise before anything changes (``dataclasses.replace``)."""
        bearings = list(self.shaft.bearings)
        bearings[j] = replace(bearings[j], **changes)
        self.set_bearings(bearings)

    @staticmethod
    def _changes(shaft: Shaft, bearings):
        """(j, {quantity: new value}) for each bearing of ``shaft`` that
        ``bearings`` (one Bearing per bearing, in order) changes."""
        for j, (old, b) in enumerate(zip(shaft.bearings, bearings)):
            changes = {q: getattr(b, q) for q in ("k", "c", "alpha") if getattr(b, q) != getattr(old, q)}
            if changes:
                yield j, changes

    def shaft_with(self, bearings, modal: bool = True) -> Shaft:
        """This shaft with other ``bearings``, built without touching the
        plant; with ``modal`` its undamped modal basis (the modal topic's)
        computed too (a new k alone invalidates it)."""
        shaft = self.shaft
        for j, changes in self._changes(shaft, bearings):
            shaft = shaft.with_bearing(j, **changes)
        if modal:
            shaft.undamped_modes()
        return shaft

    def integrator_with(self, bearings, shaft: Shaft | None = None) -> NewmarkGL:
        """A prepared integrator of this shaft with other ``bearings`` (of
        ``shaft``, when given, from :meth:`shaft_with`), built without
        touching the plant: what :meth:`set_bearings` adopts, so that the
        expensive build (the composed propagator) can run on another thread."""
        ig = self._integrator(self.shaft_with(bearings, modal=False) if shaft is None else shaft)
        ig.prepare(record_dofs=[self.end_dof])        # the rows advance() asks for, built here too
        return ig

    def set_bearings(self, bearings, prepared: NewmarkGL | None = None, shaft: Shaft | None = None) -> None:
        """Change every bearing at once (state and history kept, as
        :meth:`set_bearing`); with ``prepared`` (from :meth:`integrator_with`
        for the same bearings) its system (matrices, history weights,
        propagator) is taken instead of built, and with ``shaft`` (from
        :meth:`shaft_with`) its modal basis: a swap of ~0.2 ms."""
        values = [(b.k, b.c, b.alpha) for b in bearings]
        if shaft is not None and values != [(b.k, b.c, b.alpha) for b in shaft.bearings]:
            raise ValueError("set_bearings: the prepared shaft is of other bearings")
        if prepared is not None and values != list(zip(prepared.k, prepared.c, prepared.alpha)):
            raise ValueError("set_bearings: the prepared integrator is of other bearings")
        if prepared is None:
            for j, changes in self._changes(self.shaft, bearings):
                self.integrator.set_support(j, **changes)
        else:                                # everything built already: taken, nothing built here
            self.integrator.take_system(prepared)
        self.shaft = self.shaft_with(bearings, modal=False) if shaft is None else shaft
        self.integrator.prepare()            # a no-op when the prepared propagator was taken

    # -- a change of parameters, as the node makes it ------------------------
    def prepare_change(self, cfg):
        """What :meth:`apply_change` needs to take ``cfg``'s bearings (a
        ``params.PlantConfig``): built without touching the plant, so that
        the expensive part (the propagator, the modal basis) runs on another
        thread and the swap builds nothing."""
        bearings = [b for _n, b in cfg.bearings]
        shaft = self.shaft_with(bearings)
        return bearings, self.integrator_with(bearings, shaft), shaft

    def apply_change(self, prepared) -> None:
        self.set_bearings(*prepared)

    def modes_system(self, cfg=None) -> Shaft:
        """The system whose complex modes describe the plant (of ``cfg``'s bearings)."""
        return self.shaft if cfg is None else Shaft(cfg.geometry, bearings=list(cfg.bearings))

    @staticmethod
    def solve_modes(system: Shaft, n: int, start=None):
        """The complex modes of ``system`` (``start``: a previous solution to continue from)."""
        from .eigen import complex_modes
        return complex_modes(system, n, start=start)

    # -- stepping ------------------------------------------------------------
    def reset(self, u0=None) -> None:
        """Back to rest (or to ``u0``) with the history cleared; inputs zeroed."""
        self.force = np.zeros(self.shaft.N)
        self.base = np.zeros(len(self.shaft.bearings))
        self._make_integrator(np.zeros(self.shaft.N) if u0 is None else np.asarray(u0, dtype=float))

    def seismic_start(self, end_displacement: float = 3e-3) -> np.ndarray:
        """Static deflection under ``end_displacement`` at the right end, then
        release (consistent initial acceleration, history cleared)."""
        u0 = self.shaft.static_deflection(end_displacement)
        self.reset(u0)
        return u0

    def describe(self, bearing_names=None) -> Description:
        """The shaft as the node sees it (``bearing_names`` in bearing order;
        default the plant's, else b0, b1, ...)."""
        g, sh = self.shaft.geom, self.shaft
        names = tuple(bearing_names or self.bearing_names or (f"b{j}" for j in range(len(sh.bearings))))
        inputs, outputs = _io(g.elements + 1, names, sh.N, self.n_modal)
        joints = tuple(f"{q}_{i}" for i in range(g.elements + 1) for q in ("w", "theta"))
        return Description(name="shaft", frame="shaft", end_x=float(g.length), joint_names=joints,
                           n_nodes=g.elements + 1, bearing_names=names, inputs=inputs, outputs=outputs,
                           markers=Drawing(g.nodes_x, float(g.diameter), g.nodes_x[sh.bearing_nodes]),
                           has_modes=True, has_initial_deflection=True, live_params=("bearing_",),
                           joint_loads=("force", "moment") * (g.elements + 1))

    # -- state ---------------------------------------------------------------
    def modal(self, u=None, v=None):
        """Modal displacement q, velocity q̇ and energy of the first n_modal
        mass-normalised undamped modes: q = Φᵀ M u, E = ½(q̇² + ω² q²), of
        the current state or of a given one (u, v)."""
        lam0, Phi = self.shaft.undamped_modes()
        key, P = self._modal_basis
        if key is not Phi:                      # the basis changes only with k
            P = Phi[:, :self.n_modal].T @ self.shaft.M
            self._modal_basis = (Phi, P)
        q = P @ (self.integrator.u if u is None else u)
        qd = P @ (self.integrator.v if v is None else v)
        return q, qd, 0.5 * (qd**2 + lam0[:self.n_modal] * q**2)


class OscillatorPlant(PlantBase):
    """The 1-DOF oscillator m x'' + c D^α x + k x = F as a plant; its
    'end displacement' is x, its 'bearing force' k x + c D^α x."""

    end_dof = 0

    def __init__(self, m=1.0, c=1.0, k=1.0, alpha=0.5, dt=1e-3, history="soe", form="caputo",
                 max_energy=1e12, substeps=1):
        from .oscillator import OscillatorParams
        super().__init__(dt, history, form, max_energy, substeps)
        self.params = OscillatorParams(m, c, k, alpha)
        self.base = np.zeros(1)
        self.reset()

    def describe(self, bearing_names=None) -> Description:
        """The oscillator as the node sees it: one node, one 'bearing' (its
        spring and damper), no modes to draw."""
        names = tuple(bearing_names or self.bearing_names or ("oscillator",))[:1]
        inputs, outputs = _io(1, names, 1)
        return Description(name="oscillator", frame="shaft", end_x=0.0, joint_names=("x",), n_nodes=1,
                           bearing_names=names, inputs=inputs, outputs=outputs, live_params=("oscillator.",),
                           joint_loads=("force",))

    def reset(self, x0: float = 0.0) -> None:
        p = self.params
        self.force = np.zeros(1)
        self._set_integrator(NewmarkGL([[p.m]], [[0.0]], [0], [p.k], [p.c], [p.alpha], self.dt,
                                       u0=[x0], history=self.history, form=self.form,
                                       max_energy=self.max_energy, substeps=self.substeps))

    def set_force(self, node: int, force: float, moment: float = 0.0) -> None:
        if node != 0:
            raise ValueError("the oscillator has one node, node_0")
        self.force = np.array([force], dtype=float)

    def set_base(self, y_left: float, y_right: float = 0.0) -> None:
        self.base = np.array([y_left], dtype=float)

    def prepare_change(self, cfg):
        return cfg.oscillator

    def apply_change(self, p) -> None:
        self.set_params(c=p.c, k=p.k, alpha=p.alpha)

    def set_params(self, **changes) -> None:
        from .oscillator import OscillatorParams
        new = OscillatorParams(**{**self.params.__dict__, **changes})
        if new.m != self.params.m:
            raise ValueError("oscillator.m cannot change while running")
        self.params = new
        self.integrator.set_support(0, k=new.k, c=new.c, alpha=new.alpha)
        self.integrator.prepare()


def run_seismic_case(case: int, *, elements: int = 60, diameter: float = 0.04, t_end: float = 1.0,
                     steps: int = 1000, history: str = "full", form: str = "caputo",
                     imposed: float = 3e-3, substeps: int = 1):
    """The paper's seismic case 1..4: right-end displacement against time."""
    if case not in SEISMIC_CASES:
        raise ValueError(f"case must be one of {sorted(SEISMIC_CASES)}, got {case!r}")
    cfg = SEISMIC_CASES[case]
    b = Bearing(cfg["k"], cfg["c"], cfg["alpha"])
    plant = ShaftPlant(ShaftGeometry(diameter=diameter, elements=elements), b, b,
                       dt=t_end / steps, history=history, form=form, substeps=substeps)
    plant.seismic_start(imposed)
    w0 = plant.end_displacement
    out = plant.advance(steps)
    t = np.concatenate(([0.0], out.t))
    w = np.concatenate(([w0], out.end_displacement))
    return t, w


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
