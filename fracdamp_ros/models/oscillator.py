"""``model: oscillator``: the paper's 1-DOF fractional oscillator
m x'' + c D^α x + k x = F (``core.plant.OscillatorPlant``)."""
from __future__ import annotations

from . import ModelSpec
from .planar import DEFAULT_BEARINGS, oscillator_poles, planar_config, planar_parameters


def build(cfg):
    from ..core.plant import OscillatorPlant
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
