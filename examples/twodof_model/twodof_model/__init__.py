"""``model: twodof``, a fracdamp_ros model from another package.

Two masses on a line: m1 on the ground through a fractional bearing
(k1 + c D^alpha), m2 on m1 through a spring k2,

    m1 x1'' + c D^alpha x1 + k1 x1 + k2 (x1 - x2) = F1
    m2 x2''                        + k2 (x2 - x1) = F2.

Its end displacement is x2, its bearing force k1 x1 + c D^alpha x1, and
a force on ``node_0`` or ``node_1`` (``force`` topic, frame_id) acts on
x1 or x2.  Everything else (the topics, the clock, the recording, sync,
limits, diagnostics, ``fracdamp analyze``) is fracdamp_ros's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fracdamp_ros.core.newmark import NewmarkGL
from fracdamp_ros.models import ModelSpec
from fracdamp_ros.models.contract import Description, PlantBase


@dataclass(frozen=True)
class TwoDofConfig:
    m1: float
    m2: float
    k1: float
    k2: float
    c: float
    alpha: float
    dt: float
    substeps: int
    history: str
    form: str
    max_energy: float


PARAMETERS = {   # name: (default, description, (low, high), read-only)
    "twodof.m1": (1.0, "mass on the bearing (kg)", (1e-6, 1e6), True),
    "twodof.m2": (1.0, "mass on the spring (kg)", (1e-6, 1e6), True),
    "twodof.k1": (1000.0, "bearing stiffness k1 (N/m)", (0.0, 1e12), True),
    "twodof.k2": (1000.0, "spring between the masses k2 (N/m)", (1e-6, 1e12), True),
    "twodof.c": (40.0, "bearing damper c (N s^alpha/m)", (0.0, 1e9), True),
    "twodof.alpha": (1.0, "bearing fractional order alpha", (0.0, 1.0), True),
}


def parameters() -> dict:
    return dict(PARAMETERS)


def config(values: dict) -> TwoDofConfig:
    q = {k.split(".", 1)[1]: float(values[k]) for k in PARAMETERS}
    return TwoDofConfig(**q, dt=float(values["time_step"]), substeps=int(values["substeps"]),
                        history=values["history"],
                        form="caputo" if values["form"] == "paper_literal" else values["form"],
                        max_energy=float(values["limits.max_energy"]))


class TwoDofPlant(PlantBase):
    """The two masses, stepped by fracdamp_ros's Newmark–GL integrator."""

    end_dof = 1

    def __init__(self, cfg: TwoDofConfig):
        super().__init__(cfg.dt, cfg.history, cfg.form, cfg.max_energy, cfg.substeps)
        self.cfg = cfg
        self.base = np.zeros(1)
        self.reset()

    def reset(self) -> None:
        p = self.cfg
        self.force = np.zeros(2)
        self._set_integrator(NewmarkGL(np.diag([p.m1, p.m2]), [[p.k2, -p.k2], [-p.k2, p.k2]], [0], [p.k1],
                                       [p.c], [p.alpha], self.dt, history=self.history, form=self.form,
                                       max_energy=self.max_energy, substeps=self.substeps))

    def describe(self) -> Description:
        inputs = (("force", "force (N) on x1 (node_0) or x2 (node_1)", 2),
                  ("base", "ground displacement under the bearing (m)", 1))
        outputs = (("end_displacement", "m", ()), ("bearing_forces", "N", (1,)),
                   ("state", "m; m/s", (2, 2)))
        return Description(name="twodof", frame="twodof", end_x=1.0, joint_names=("x1", "x2"), n_nodes=2,
                           bearing_names=("bearing",), inputs=inputs, outputs=outputs,
                           joint_loads=("force", "force"))


SPEC = ModelSpec(name="twodof", summary="two masses, one on a fractional bearing (an example plug-in)",
                 parameters=parameters, config=config, build=TwoDofPlant)
