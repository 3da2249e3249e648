"""The plant's parameters: names, defaults, descriptions, ranges,
read-only flags, and the validation of a change, as pure Python so that it
can be fuzzed without ROS.  The node declares exactly these.
"""
from __future__ import annotations

import math

from .core.choices import FORMS, HISTORIES, SYNC_MODES, SYNC_TOPICS
from .core.newmark import DEFAULT_SUBSTEPS, MAX_SUBSTEPS
from .models import DEFAULT_MODEL, MODELS, Param, check_names  # noqa: F401  (check_names: the models' list parameters)
from .models.planar import DEFAULT_BEARINGS, RIGHT_END, PlantConfig, bearing_node, bearing_params, check_bearing_names  # noqa: F401

# The parameters of every model (the model adds its own: ``ModelSpec.parameters``).
COMMON = {
    "model": (DEFAULT_MODEL, "plant: shaft (FE shaft), oscillator (1-DOF), rotor (spinning), or a model an "
              "installed package registers (fracdamp_ros.models entry points)", None, True),
    "time_step": (1e-3, "integration step dt (s)", (1e-6, 0.1), True),
    "real_time_factor": (1.0, "1 = wall clock; 0 = as fast as possible, publishing /clock", (0.0, 100.0), True),
    "publish_rate": (100.0, "rate of state topics (Hz)", (0.1, 1000.0), True),
    "end_displacement_rate": (0.0, "rate of end_displacement (Hz); 0 = publish_rate, "
                              "1/time_step = every step", (0.0, 100000.0), True),
    "substeps": (DEFAULT_SUBSTEPS, "internal steps per time_step, composed into one map (accuracy "
                 "at no run-time cost; 1 = the paper's step)", (1, MAX_SUBSTEPS), True),
    "history": ("soe", f"fractional history: one of {HISTORIES} (bounded SOE, or exact GL that grows)", None, True),
    "form": ("caputo", f"GL form: one of {FORMS}", None, True),
    "modal.modes": (10, "modes on the modal and eigenmodes topics", (1, 50), True),
    "force.node": (-1, "node of a force with empty frame_id; -1 = right end", (-1, 100000), False),
    "seismic.end_displacement": (3e-3, "imposed right-end displacement of set_initial_deflection (m)",
                                 (-0.05, 0.05), False),
    "limits.max_force": (1e5, "larger |force.y| is rejected (N)", (0.0, 1e9), False),
    "limits.max_moment": (1e4, "larger |torque.z| is rejected (N m)", (0.0, 1e9), False),
    "limits.max_base": (0.05, "larger |base displacement| is rejected (m)", (0.0, 1.0), False),
    "limits.max_energy": (1e6, "energy (J) above which the plant is declared divergent", (1e-6, 1e15), False),
    "seismic.start_on_launch": (False, "start from the static deflection (the paper's seismic test)", None, True),
    "run.duration": (0.0, "stop cleanly after this much simulated time (s); 0 = run until stopped",
                     (0.0, 1e9), True),
    "mcap.enabled": (True, "record the run to MCAP", None, True),
    "mcap.directory": ("runs", "directory of the MCAP files", None, True),
    "mcap.max_duration": (0.0, "start a new numbered file after this much plant time (s); 0 = no limit",
                          (0.0, 1e9), True),
    "mcap.max_size_mb": (0.0, "start a new numbered file when a file reaches this size (MB); "
                         "0 = no limit", (0.0, 1e7), True),
    "sync.mode": ("free", f"one of {SYNC_MODES}: run against the clock; lockstep: release each "
                  "end_displacement sample only when every sync.inputs topic has answered it (a message "
                  "stamped within its period); follow: run up to the newest stamp every sync.inputs topic "
                  "has sent, never past it (open-loop sources such as excite)", None, True),
    "sync.inputs": (["force"], f"lockstep/follow: the topics that must answer each sample or cover the "
                    f"time the plant runs to (of {SYNC_TOPICS})", None, True),
    "sync.timeout": (1.0, "lockstep: wall seconds to wait for an answer before going on with the held "
                     "inputs (0 = for ever; counted only after the first answer)", (0.0, 3600.0), True),
    "clock.publish": (True, "with real_time_factor 0: publish /clock (one clock source per domain); "
                      "false with use_sim_time: follow an external /clock", None, True),
}
COMMON = {name: Param(*spec) for name, spec in COMMON.items()}
CHOICES = {"history": HISTORIES, "form": FORMS, "sync.mode": SYNC_MODES}   # the model: MODELS


def layout(values: dict) -> dict:
    """The parameters that decide which others exist (the model and its
    list parameters: ``bearings``, a rotor's ``disks``, ...), from
    ``values`` (missing: the defaults)."""
    spec = MODELS[values.get("model", DEFAULT_MODEL)]
    own = spec.parameters() if spec.lists else {}
    return {"model": spec.name, **{k: values.get(k, own[k][0]) for k in spec.lists}}


def table(model: str = DEFAULT_MODEL, **lists) -> dict:
    """Every parameter of a plant of ``model`` with these named items (the
    bearings, and for the rotor its disks, unbalances and probes): name -> Param."""
    spec = MODELS[model]
    out = {**COMMON, **{k: Param(*v) for k, v in spec.parameters(**lists).items()}}
    for k, v in spec.defaults.items():
        out[k] = out[k]._replace(default=v)
    return out


PARAMS = table()          # the default model's (the shaft's), as the node declares them without a file


def _kind(v):
    if isinstance(v, bool):
        return bool
    if isinstance(v, int):
        return int
    if isinstance(v, float):
        return float
    return type(v)


def validate_changes(current: dict, changes: dict, *, running: bool = True) -> None:
    """Raise ValueError (naming the parameter) unless every change can be
    applied together.  ``current`` holds every parameter's value."""
    try:             # the lists a change names decide which parameters exist (at start: read-only after)
        params = table(**layout({**current, **changes}))
    except ValueError as e:
        raise ValueError(f"invalid combination: {e}") from None
    for name, value in changes.items():
        if name not in params:
            raise ValueError(f"unknown parameter {name!r}")
        default, _desc, rng, read_only = params[name]
        if running and read_only:
            raise ValueError(f"parameter {name} is read-only while running")
        want = _kind(default)
        if want is float and _kind(value) is int:
            value = float(value)
        if _kind(value) is not want:
            raise ValueError(f"parameter {name} must be of type {want.__name__}, got {value!r}")
        if want is float and not math.isfinite(value):
            raise ValueError(f"parameter {name} must be finite, got {value!r}")
        if rng is not None and not rng[0] <= value <= rng[1]:
            raise ValueError(f"parameter {name} = {value!r} outside [{rng[0]:g}, {rng[1]:g}]")
        if name in CHOICES and value not in CHOICES[name]:
            raise ValueError(f"parameter {name} must be one of {CHOICES[name]}, got {value!r}")
        if _kind(value) is list and not all(isinstance(v, str) for v in value):
            raise ValueError(f"parameter {name} must be a list of strings, got {value!r}")
        if name == "sync.inputs" and not (all(isinstance(v, str) for v in value) and set(value) <= set(SYNC_TOPICS)
                                 and len(set(value)) == len(value)):
            raise ValueError(f"parameter {name} must list distinct topics of {SYNC_TOPICS}, got {value!r}")
    values = {**{k: p.default for k, p in params.items()}, **current, **changes}
    try:
        plant_config(values)     # the same objects the plant is built from
    except ValueError as e:
        raise ValueError(f"invalid combination: {e}") from None
    check = MODELS[values["model"]].check
    if check is not None:
        check(values)
    n_per_pub = 1.0 / (values["publish_rate"] * values["time_step"])
    if n_per_pub < 0.999:
        raise ValueError(f"publish_rate {values['publish_rate']:g} Hz is faster than one step per "
                         f"time_step {values['time_step']:g} s")


def plant_config(values: dict):
    """Parameters (every key of the table) → the model's configuration
    (``ModelSpec.config``: a ``PlantConfig`` for the built-in models);
    ValueError if they do not make a plant."""
    return MODELS[values["model"]].config(values)


def build_plant(cfg, model: str | None = None):
    """The plant of a configuration (of ``model``; default ``cfg.model``)."""
    return MODELS[model or cfg.model].build(cfg)


def file_values(path: str) -> dict:
    """Every parameter's value for a parameter file's ``/**/shaft`` section
    (nested keys joined with dots; an integer, or a number PyYAML leaves a
    string, where a double is meant taken as that double; the rest the
    defaults), as the node would declare them."""
    import yaml
    with open(path) as f:
        section = yaml.safe_load(f)["/**/shaft"]["ros__parameters"]
    flat = {}
    for k, v in section.items():
        if isinstance(v, dict):
            flat.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            flat[k] = v
    base = defaults(**layout(flat))
    # a double: ROS reads an integer as one, and 210.0e9 (PyYAML, YAML 1.1, leaves it a string)
    return {**base, **{k: float(v) if isinstance(base.get(k), float) and type(v) in (int, str) else v
                       for k, v in flat.items()}}


def defaults(model: str = DEFAULT_MODEL, **lists) -> dict:
    """Every parameter's default for ``model`` with these named items."""
    return {k: v[0] for k, v in table(model, **lists).items()}
