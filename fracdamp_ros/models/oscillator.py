"""``model: oscillator``: the paper's 1-DOF fractional oscillator
m x'' + c D^α x + k x = F as a plant (its closed forms: ``core.oscillator``),
and its registry entry."""
from __future__ import annotations

import numpy as np

from ..core.newmark import NewmarkGL
from ..core.plant import Description, PlantBase
from . import ModelSpec
from .planar import DEFAULT_BEARINGS, oscillator_poles, planar_config, planar_io, planar_parameters


class OscillatorPlant(PlantBase):
    """The 1-DOF oscillator m x'' + c D^α x + k x = F as a plant; its
    'end displacement' is x, its 'bearing force' k x + c D^α x."""

    end_dof = 0

    def __init__(self, m=1.0, c=1.0, k=1.0, alpha=0.5, dt=1e-3, history="soe", form="caputo",
                 max_energy=1e12, substeps=1):
        from ..core.oscillator import OscillatorParams
        super().__init__(dt, history, form, max_energy, substeps)
        self.params = OscillatorParams(m, c, k, alpha)
        self.base = np.zeros(1)
        self.reset()

    def describe(self, bearing_names=None) -> Description:
        """The oscillator as the node sees it: one node, one 'bearing' (its
        spring and damper), no modes to draw."""
        names = tuple(bearing_names or self.bearing_names or ("oscillator",))[:1]
        inputs, outputs = planar_io(1, names, 1)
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
        from ..core.oscillator import OscillatorParams
        new = OscillatorParams(**{**self.params.__dict__, **changes})
        if new.m != self.params.m:
            raise ValueError("oscillator.m cannot change while running")
        self.params = new
        self.integrator.set_support(0, k=new.k, c=new.c, alpha=new.alpha)
        self.integrator.prepare()


def build(cfg) -> OscillatorPlant:
    o = cfg.oscillator          # no literal form: Caputo for paper_literal
    plant = OscillatorPlant(o.m, o.c, o.k, o.alpha, dt=cfg.dt, history=cfg.history,
                            form="caputo" if cfg.form == "paper_literal" else cfg.form,
                            max_energy=cfg.max_energy, substeps=cfg.substeps)
    plant.bearing_names = cfg.bearing_names
    return plant


def parameters(bearings=DEFAULT_BEARINGS) -> dict:
    return planar_parameters(bearings)


SPEC = ModelSpec(name="oscillator", summary="the 1-DOF fractional oscillator", parameters=parameters,
                 config=planar_config, build=build, lists=("bearings",), poles=oscillator_poles)
