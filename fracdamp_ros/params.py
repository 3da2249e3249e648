"""The plant's parameters: names, defaults, descriptions, ranges,
read-only flags, and the validation of a change, as pure Python so that it
can be fuzzed without ROS.  The node declares exactly these.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import re
from typing import NamedTuple

from .core.choices import FORMS, HISTORIES, MODELS, SYNC_MODES, SYNC_TOPICS
from .core.newmark import DEFAULT_SUBSTEPS, MAX_SUBSTEPS
from .core.oscillator import OscillatorParams
from .core.shaft import Bearing, ShaftGeometry


class Param(NamedTuple):
    default: object          # its type is the parameter's type (an int is accepted for a float)
    description: str
    range: tuple | None      # (low, high), inclusive
    read_only: bool          # fixed once the node runs


PARAMS = {
    "model": ("shaft", f"plant: one of {MODELS} (FE shaft, the 1-DOF oscillator, or the spinning rotor)",
              None, True),
    "shaft.length": (1.0, "shaft length L (m)", (1e-3, 100.0), True),
    "shaft.diameter": (0.04, "shaft diameter d (m); the paper's frequencies need 0.04", (1e-4, 10.0), True),
    "shaft.youngs_modulus": (210e9, "Young's modulus E (Pa)", (1e6, 1e13), True),
    "shaft.density": (7900.0, "density rho (kg/m^3)", (1.0, 1e5), True),
    "shaft.elements": (60, "number of Euler-Bernoulli elements", (1, 400), True),
    "oscillator.m": (1.0, "oscillator mass m (kg)", (1e-9, 1e9), True),
    "oscillator.c": (1.0, "oscillator damper c (N s^alpha/m)", (0.0, 1e9), False),
    "oscillator.k": (1.0, "oscillator stiffness k (N/m)", (0.0, 1e12), False),
    "oscillator.alpha": (0.5, "oscillator fractional order alpha", (0.0, 1.0), False),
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
# The node's bearings, by name: ``bearings`` lists them left to right, and
# each has bearing_<name>.{position,k,c,alpha}.  The default is the paper's
# two end bearings, left and right.
DEFAULT_BEARINGS = ("left", "right")
RIGHT_END = -1.0                          # a position meaning "the right end", whatever the length
_NAME = re.compile(r"[a-z][a-z0-9_]{0,30}")
PARAMS["bearings"] = (list(DEFAULT_BEARINGS), "the bearings' names, left to right; each has "
                      "bearing_<name>.{position,k,c,alpha}", None, True)


def bearing_params(name: str) -> dict:
    """The four parameters of bearing ``name`` (position default: 0 for
    ``left``, the right end for any other)."""
    pos = 0.0 if name == "left" else RIGHT_END
    return {f"bearing_{name}.position": (pos, f"{name} bearing position from the left end (m), snapped to the "
                                         f"nearest node; {RIGHT_END:g} = the right end", (RIGHT_END, 100.0), True),
            f"bearing_{name}.k": (1e4, f"{name} bearing stiffness k (N/m)", (0.0, 1e12), False),
            f"bearing_{name}.c": (50.0, f"{name} bearing damper c (N s^alpha/m)", (0.0, 1e9), False),
            f"bearing_{name}.alpha": (1.0, f"{name} bearing fractional order alpha", (0.0, 1.0), False)}


for _side in DEFAULT_BEARINGS:
    PARAMS.update(bearing_params(_side))
PARAMS = {name: Param(*spec) for name, spec in PARAMS.items()}
CHOICES = {"model": MODELS, "history": HISTORIES, "form": FORMS, "sync.mode": SYNC_MODES}


def check_names(param: str, names, allow_empty: bool = False) -> tuple:
    """A list of names (``bearings``, ``disks``, ...): distinct, lower case
    (letters, digits, _); at least one unless ``allow_empty``."""
    if (not isinstance(names, (list, tuple)) or not (names or allow_empty)
            or not all(isinstance(n, str) for n in names)):
        raise ValueError(f"parameter {param} must list {'' if allow_empty else 'at least one '}name(s), got {names!r}")
    bad = [n for n in names if not _NAME.fullmatch(n)]
    if bad or len(set(names)) != len(names):
        raise ValueError(f"parameter {param}: names must be distinct, lower case, letters, digits and _ "
                         f"(got {list(names)})")
    return tuple(names)


def check_bearing_names(names) -> tuple:
    """``bearings``: distinct lower-case names (letters, digits, _), at least one."""
    return check_names("bearings", names)


# The rotor's own defaults (model: rotor): a 1 ms step of a rotor at its
# running speed needs finer substeps (core.rotor_time), and 12 elements
# describe its first modes (the planar shaft's 60 are the paper's).
ROTOR_DEFAULTS = {"substeps": 128, "shaft.elements": 12}


def layout(values: dict) -> dict:
    """The parameters that decide which others exist (the model and the
    named lists), from ``values`` (missing: the defaults)."""
    out = {"model": values.get("model", "shaft"), "bearings": values.get("bearings", DEFAULT_BEARINGS)}
    if out["model"] == "rotor":
        from .rotor_params import LISTS
        out.update({k: values.get(k, []) for k in LISTS})
    return out


def table(bearings=DEFAULT_BEARINGS, model="shaft", disks=(), unbalances=(), probes=()) -> dict:
    """Every parameter of a plant of ``model`` with these bearings (and, for
    the rotor, disks, unbalances and probes): name -> Param."""
    out = {k: v for k, v in PARAMS.items() if not k.startswith("bearing_")}
    for name in check_bearing_names(bearings):
        out.update({k: Param(*v) for k, v in bearing_params(name).items()})
    if model != "rotor":
        return out
    from .rotor_params import LISTS, ROTOR_PARAMS, item_params, rotor_bearing_params
    for k, v in ROTOR_DEFAULTS.items():
        out[k] = out[k]._replace(default=v)
    for name in bearings:       # a spinning rotor's bearings are fixed while it runs
        out.update({k: v._replace(read_only=True) for k, v in out.items() if k.startswith(f"bearing_{name}.")})
        out.update({k: Param(*v) for k, v in rotor_bearing_params(name).items()})
    out.update({k: Param(*v) for k, v in ROTOR_PARAMS.items()})
    for kind, names in zip(LISTS, (disks, unbalances, probes)):
        for name in check_names(kind, names, allow_empty=True):
            out.update({k: Param(*v) for k, v in item_params(kind, name).items()})
    return out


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
    if values["model"] == "rotor" and values["sync.mode"] != "free" and values["sync.inputs"] != ["joint_commands"]:
        raise ValueError("a rotor takes its inputs on joint_commands: sync.inputs must be [joint_commands]")
    if values["model"] == "shaft" and values["force.node"] > values["shaft.elements"]:
        raise ValueError(f"force.node {values['force.node']} exceeds the last node {values['shaft.elements']}")
    n_per_pub = 1.0 / (values["publish_rate"] * values["time_step"])
    if n_per_pub < 0.999:
        raise ValueError(f"publish_rate {values['publish_rate']:g} Hz is faster than one step per "
                         f"time_step {values['time_step']:g} s")


@dataclass(frozen=True)
class PlantConfig:
    """What a plant is built from, turned from the parameters once: the
    validation of a change and the node build the same objects."""

    model: str
    geometry: ShaftGeometry
    bearings: tuple            # ((node, Bearing), ...) in node order
    oscillator: OscillatorParams
    dt: float
    substeps: int
    history: str
    form: str
    n_modal: int
    max_energy: float
    bearing_names: tuple = DEFAULT_BEARINGS
    bearing_snaps: tuple = ()   # (name, position asked (m), node, node's x (m)) per bearing
    rotor: object = None        # model rotor: a rotor_params.RotorConfig

    def snap_notes(self) -> list:
        """Where a bearing's position was moved to its nearest node (the shaft's), as log lines."""
        if self.model == "oscillator":
            return []
        return [f"{name}: position {pos:g} m snapped to node {node} ({x:g} m)"
                for name, pos, node, x in self.bearing_snaps if pos != RIGHT_END and abs(pos - x) > 1e-12]

    @property
    def stepped_substeps(self) -> int:
        """The substeps the integrator really takes (``form: paper_literal``
        is the paper's scheme at its own step: 1), what a model of the run
        as it stepped must use."""
        return 1 if self.form == "paper_literal" else self.substeps


def plant_config(values: dict) -> PlantConfig:
    """Parameters (every key of the table) → PlantConfig; ValueError if they
    do not make a plant.  Files recorded before ``bearings`` have the two
    end bearings and no positions: the defaults."""
    geom = ShaftGeometry(values["shaft.length"], values["shaft.diameter"], values["shaft.youngs_modulus"],
                         values["shaft.density"], values["shaft.elements"])
    names = check_bearing_names(values.get("bearings", DEFAULT_BEARINGS))
    bearings, snaps = [], []
    for name in names:
        pos = values.get(f"bearing_{name}.position", 0.0 if name == "left" else RIGHT_END)
        node = bearing_node(pos, geom)
        bearings.append((node, Bearing(values[f"bearing_{name}.k"], values[f"bearing_{name}.c"],
                                       values[f"bearing_{name}.alpha"])))
        snaps.append((f"bearing {name}", float(pos), node, float(geom.nodes_x[node])))
    nodes = [n for n, _ in bearings]
    if any(b <= a for a, b in zip(nodes, nodes[1:])):
        at = ", ".join(f"{n} at node {k}" for n, k in zip(names, nodes))
        raise ValueError(f"bearings must be listed left to right, each at a node of its own ({at})")
    osc = OscillatorParams(*(values[f"oscillator.{q}"] for q in ("m", "c", "k", "alpha")))
    rotor = None
    if values["model"] == "rotor":
        from .rotor_params import rotor_config

        def node_of(pos, what):
            node = bearing_node(pos, geom, what)
            snaps.append((what, float(pos), node, float(geom.nodes_x[node])))
            return node
        rotor = rotor_config(values, geom, list(zip(names, nodes)), node_of)
    return PlantConfig(values["model"], geom, tuple(bearings), osc, float(values["time_step"]),
                       int(values["substeps"]), values["history"], values["form"],
                       int(values["modal.modes"]), float(values["limits.max_energy"]), names, tuple(snaps), rotor)


def bearing_node(position: float, geom: ShaftGeometry, what: str = "bearing") -> int:
    """The node nearest to ``position`` (m from the left end; RIGHT_END: the last node)."""
    if position == RIGHT_END:
        return geom.elements
    if not 0.0 <= position <= geom.length:
        raise ValueError(f"{what} position {position:g} m is not on the shaft (0 .. {geom.length:g} m)")
    return int(round(position / geom.length * geom.elements))


def build_plant(cfg: PlantConfig):
    """The plant of a configuration (the oscillator has no literal form:
    it runs Caputo for ``paper_literal``)."""
    from .core.plant import OscillatorPlant, ShaftPlant
    if cfg.model == "rotor":
        from .rotor_params import build_rotor_plant
        return build_rotor_plant(cfg)
    if cfg.model == "oscillator":
        o = cfg.oscillator
        return OscillatorPlant(o.m, o.c, o.k, o.alpha, dt=cfg.dt, history=cfg.history,
                               form="caputo" if cfg.form == "paper_literal" else cfg.form,
                               max_energy=cfg.max_energy, substeps=cfg.substeps)
    return ShaftPlant(cfg.geometry, dt=cfg.dt, history=cfg.history, form=cfg.form, n_modal=cfg.n_modal,
                      max_energy=cfg.max_energy, substeps=cfg.substeps, bearings=list(cfg.bearings))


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


def defaults(bearings=DEFAULT_BEARINGS, **layout_) -> dict:
    return {k: v[0] for k, v in table(bearings, **layout_).items()}
