"""``model: shaft``: the paper's FE shaft (Euler–Bernoulli elements,
``core.shaft``) on fractional bearings, stepped by Newmark–GL: its plant,
the paper's seismic test, and its registry entry."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..core.newmark import DEFAULT_SUBSTEPS, NewmarkGL
from ..core.plant import Description, Drawing, PlantBase
from ..core.shaft import Bearing, Shaft, ShaftGeometry
from . import ModelSpec
from .planar import DEFAULT_BEARINGS, oscillator_poles, planar_config, planar_io, planar_parameters

# The paper's seismic test (docs/model.md, 'Seismic test'): 3 mm at the right end,
# static deflection, release; T = 1 s in 1000 steps, 60 elements.
SEISMIC_CASES = {
    1: dict(alpha=1.0, k=1e4, c=50.0, expect="classical decaying vibration"),
    2: dict(alpha=1.0, k=1e4, c=500.0, expect="supercritical: returns without oscillating"),
    3: dict(alpha=0.6, k=1e4, c=5000.0, expect="returns oscillating about a drifting equilibrium, no sign change"),
    4: dict(alpha=0.6, k=1e5, c=50.0, expect="rigid-body motion plus the first modes"),
}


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
        from ..core.eigen import complex_modes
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
        inputs, outputs = planar_io(g.elements + 1, names, sh.N, self.n_modal)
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


def build(cfg) -> ShaftPlant:
    plant = ShaftPlant(cfg.geometry, dt=cfg.dt, history=cfg.history, form=cfg.form, n_modal=cfg.n_modal,
                       max_energy=cfg.max_energy, substeps=cfg.substeps, bearings=list(cfg.bearings))
    plant.bearing_names = cfg.bearing_names
    return plant


def check(values: dict) -> None:
    if values["force.node"] > values["shaft.elements"]:
        raise ValueError(f"force.node {values['force.node']} exceeds the last node {values['shaft.elements']}")


def parameters(bearings=DEFAULT_BEARINGS) -> dict:
    return planar_parameters(bearings)


def _simulate(a):
    from ..cli import simulate_shaft
    return simulate_shaft(a)


SPEC = ModelSpec(name="shaft", summary="the FE shaft on fractional bearings (the paper's)",
                 parameters=parameters, config=planar_config, build=build, lists=("bearings",),
                 check=check, poles=oscillator_poles, notes=lambda cfg: cfg.snap_notes(), identify=True,
                 simulate=_simulate)
