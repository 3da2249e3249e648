"""``model: rotor``: the spinning rotor (Rayleigh beam elements with
gyroscopics, rigid disks, per-direction fractional bearings, unbalances,
probes and a speed drive) as a plant."""
from __future__ import annotations

from .. import ModelSpec, Param, RunAnalysis, check_names
from ..planar import DEFAULT_BEARINGS, planar_config, planar_parameters

# The rotor's own defaults: a 1 ms step of a rotor at its running speed
# needs finer substeps (models.rotor.stepping), and 12 elements describe its
# first modes (the planar shaft's 60 are the paper's).
ROTOR_DEFAULTS = {"substeps": 128, "shaft.elements": 12}


def parameters(bearings=DEFAULT_BEARINGS, disks=(), unbalances=(), probes=()) -> dict:
    from .params import LISTS, ROTOR_PARAMS, item_params, rotor_bearing_params
    out = planar_parameters(bearings)
    for name in bearings:       # a spinning rotor's bearings are fixed while it runs
        out.update({k: Param(*v)._replace(read_only=True) for k, v in out.items()
                    if k.startswith(f"bearing_{name}.")})
        out.update(rotor_bearing_params(name))
    out.update(ROTOR_PARAMS)
    for kind, names in zip(LISTS, (disks, unbalances, probes)):
        for name in check_names(kind, names, allow_empty=True):
            out.update(item_params(kind, name))
    return out


def config(values: dict):
    from .params import rotor_config, with_rotor_file
    cfg = planar_config(values, rotor_config)
    path = values.get("rotor.file", "")
    return with_rotor_file(cfg, path) if path else cfg


def notes(cfg) -> list:
    return cfg.snap_notes() + list(cfg.rotor.notes)


def build(cfg):
    from .params import build_rotor_plant
    return build_rotor_plant(cfg)


def check(values: dict) -> None:
    if values["sync.mode"] != "free" and values["sync.inputs"] != ["joint_commands"]:
        raise ValueError("a rotor takes its inputs on joint_commands: sync.inputs must be [joint_commands]")


class _Lazy:
    """What ``load()`` returns, made when first used (matplotlib and all stay
    unimported until then)."""

    def __init__(self, load):
        self._load, self._obj = load, None

    def __getattr__(self, name):
        if self._obj is None:
            self._obj = self._load()
        return getattr(self._obj, name)


def _analysis() -> RunAnalysis:
    from .run import analyze_rotor_run, plot_rotor_run, summary_text
    return RunAnalysis(analyze_rotor_run, plot_rotor_run, summary_text)


def _sweep():
    from . import sweep
    return sweep


def _commands(sub) -> None:
    from .cli import register
    register(sub)


def _simulate_args(p) -> None:
    from .cli import simulate_rotor_args
    simulate_rotor_args(p)


def _simulate(a):
    from .cli import cmd_simulate_rotor
    return cmd_simulate_rotor(a)


SPEC = ModelSpec(name="rotor", summary="the spinning rotor: gyroscopics, disks, unbalance, probes",
                 parameters=parameters, config=config, build=build,
                 lists=("bearings", "disks", "unbalances", "probes"), defaults=ROTOR_DEFAULTS, check=check,
                 notes=notes, analyze=_Lazy(_analysis),
                 commands=_commands, simulate_args=_simulate_args, simulate=_simulate, sweep=_Lazy(_sweep))
