"""``model: shaft``: the paper's FE shaft (Euler–Bernoulli elements) on
fractional bearings, stepped by Newmark–GL (``core.plant.ShaftPlant``)."""
from __future__ import annotations

from . import ModelSpec
from .planar import DEFAULT_BEARINGS, oscillator_poles, planar_config, planar_parameters


def build(cfg):
    from ..core.plant import ShaftPlant
    plant = ShaftPlant(cfg.geometry, dt=cfg.dt, history=cfg.history, form=cfg.form, n_modal=cfg.n_modal,
                       max_energy=cfg.max_energy, substeps=cfg.substeps, bearings=list(cfg.bearings))
    plant.bearing_names = cfg.bearing_names
    return plant


def check(values: dict) -> None:
    if values["force.node"] > values["shaft.elements"]:
        raise ValueError(f"force.node {values['force.node']} exceeds the last node {values['shaft.elements']}")


def parameters(bearings=DEFAULT_BEARINGS) -> dict:
    return planar_parameters(bearings)


SPEC = ModelSpec(name="shaft", summary="the FE shaft on fractional bearings (the paper's)",
                 parameters=parameters, config=planar_config, build=build, lists=("bearings",),
                 check=check, poles=oscillator_poles, notes=lambda cfg: cfg.snap_notes(), identify=True)
