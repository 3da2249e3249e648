"""The parameters of ``model: rotor`` (the spinning rotor as a plant), as
pure Python beside ``params``: the rotor's drive, its disks, unbalances and
probes by name, and its bearings per direction.

Each list names its items and each item has its own parameters, as the
bearings do: ``disks: [a]`` with ``disk_a.{position,m,id,ip}``,
``unbalances: [u]`` with ``unbalance_u.{position,magnitude,phase}``,
``probes: [p]`` with ``probe_p.{position,angle}``.  Positions are metres
from the left end, snapped to the nearest node (−1: the right end).  A
rotor bearing has ``k, c, alpha`` for both directions and ``kxx, kyy, cxx,
cyy, alpha_x, alpha_y`` to make it anisotropic (−1: the value of ``k``,
``c`` or ``alpha``).
"""
from __future__ import annotations

from dataclasses import dataclass

from .physics import Disk, RotorBearing
from .plant import Probe

UNSET = -1.0          # a per-direction bearing value that takes the isotropic one

ROTOR_PARAMS = {
    "rotor.speed": (0.0, "spin speed (rad/s) at launch; a change is a speed command, ramped at "
                    "rotor.max_acceleration", (0.0, 1e4), False),
    "rotor.max_acceleration": (100.0, "the drive's ramp limit for speed commands (rad/s^2)", (1e-3, 1e6), False),
    "rotor.max_speed": (1000.0, "the drive's top speed: speed commands above it are refused, a torque "
                        "stops accelerating there (rad/s)", (1.0, 1e4), True),
    "rotor.modes_speed_step": (0.01, "eigenmodes are solved again when the speed has moved by this fraction "
                               "(of at least 1 rad/s)", (1e-4, 1.0), False),
    "rotor.band": (20.0, "width of the speed bands whose step maps a changing speed uses (rad/s)",
                   (0.1, 1000.0), True),
    "rotor.file": ("", "a rotor file (docs/rotor_file.md: sections, materials, disks, bearings, unbalances, "
                   "probes) that describes the whole rotor; empty = these parameters (shaft.*, bearings, "
                   "disks, unbalances, probes), which it then replaces", None, True),
    "rotor.build_ahead": (True, "in a free run in real time: the step maps of the speeds ahead built in a worker "
                          "process, so that no step waits for one (each band's map is then used from when it "
                          "arrives); false, or any other pacing: built on the simulation thread when first "
                          "needed (deterministic)", None, True),
    "rotor.gyroscopic": (True, "gyroscopic coupling Omega G", None, True),
    "rotor.rotary_inertia": (True, "rotary inertia of the shaft's elements", None, True),
    "disks": ([], "the rigid disks' names; each has disk_<name>.{position,m,id,ip}", None, True),
    "unbalances": ([], "the unbalances' names; each has unbalance_<name>.{position,magnitude,phase}", None, True),
    "probes": ([], "the proximity probes' names; each has probe_<name>.{position,angle}; published on probes",
               None, True),
}
LISTS = ("disks", "unbalances", "probes")
_POS = "position from the left end (m), snapped to the nearest node; -1 = the right end"


def item_params(kind: str, name: str) -> dict:
    """The parameters of one disk, unbalance or probe."""
    if kind == "disks":
        return {f"disk_{name}.position": (0.5, f"disk {name} {_POS}", (-1.0, 100.0), True),
                f"disk_{name}.m": (10.0, f"disk {name} mass (kg)", (0.0, 1e6), True),
                f"disk_{name}.id": (0.05, f"disk {name} diametral inertia (kg m^2)", (0.0, 1e6), True),
                f"disk_{name}.ip": (0.1, f"disk {name} polar inertia (kg m^2)", (0.0, 1e6), True)}
    if kind == "unbalances":
        return {f"unbalance_{name}.position": (0.5, f"unbalance {name} {_POS}", (-1.0, 100.0), True),
                f"unbalance_{name}.magnitude": (1e-4, f"unbalance {name}: mass times eccentricity (kg m)",
                                                (0.0, 10.0), True),
                f"unbalance_{name}.phase": (0.0, f"unbalance {name} phase (rad, from x towards y at phi = 0)",
                                            (-10.0, 10.0), True)}
    return {f"probe_{name}.position": (0.5, f"probe {name} {_POS}", (-1.0, 100.0), True),
            f"probe_{name}.angle": (0.0, f"probe {name} direction (rad from x towards y)", (-10.0, 10.0), True)}


def rotor_bearing_params(name: str) -> dict:
    """A rotor bearing's per-direction parameters (beside position, k, c, alpha)."""
    out = {}
    for q, iso, rng in (("kxx", "k", 1e12), ("kyy", "k", 1e12), ("cxx", "c", 1e9), ("cyy", "c", 1e9),
                        ("alpha_x", "alpha", 1.0), ("alpha_y", "alpha", 1.0)):
        out[f"bearing_{name}.{q}"] = (UNSET, f"{name} bearing {q}; -1 = {iso}", (UNSET, rng), True)
    return out


@dataclass(frozen=True)
class RotorConfig:
    """What the rotor plant is built from (besides the geometry and the step)."""

    bearings: tuple        # ((node, RotorBearing), ...)
    disks: tuple           # ((node, Disk), ...)
    unbalances: tuple      # ((node, m e, phase), ...)
    probes: tuple          # (Probe, ...)
    speed: float
    max_accel: float
    max_speed: float
    modes_step: float
    band: float
    gyroscopic: bool
    rotary_inertia: bool
    notes: tuple = ()      # where a rotor file's positions were snapped
    build_ahead: bool = False   # step maps built in a worker process when paced in real time (``pace``)


def _direction(values, name, q, iso):
    v = values[f"bearing_{name}.{q}"]
    if v == UNSET:
        return values[f"bearing_{name}.{iso}"]
    if v < 0:
        raise ValueError(f"bearing_{name}.{q} = {v:g}: -1 (= {iso}) or a value >= 0")
    return v


def rotor_config(values: dict, geom, bearings, node_of) -> RotorConfig:
    """The rotor of the parameters ``values`` (every key of the table);
    ``bearings``: ((name, node), ...); ``node_of(position, what)``: the
    nearest node.  ValueError if they do not make a rotor."""
    rb = []
    for name, node in bearings:
        d = {q: _direction(values, name, q, iso) for q, iso in (
            ("kxx", "k"), ("kyy", "k"), ("cxx", "c"), ("cyy", "c"), ("alpha_x", "alpha"), ("alpha_y", "alpha"))}
        rb.append((node, RotorBearing(**d)))
    disks = tuple((node_of(values[f"disk_{n}.position"], f"disk {n}"),
                   Disk(*(values[f"disk_{n}.{q}"] for q in ("m", "id", "ip")))) for n in values["disks"])
    unb = tuple((node_of(values[f"unbalance_{n}.position"], f"unbalance {n}"), values[f"unbalance_{n}.magnitude"],
                 values[f"unbalance_{n}.phase"]) for n in values["unbalances"])
    probes = tuple(Probe(n, node_of(values[f"probe_{n}.position"], f"probe {n}"), values[f"probe_{n}.angle"])
                   for n in values["probes"])
    if values["rotor.speed"] > values["rotor.max_speed"]:
        raise ValueError(f"rotor.speed {values['rotor.speed']:g} exceeds rotor.max_speed {values['rotor.max_speed']:g}")
    ahead = bool(values.get("rotor.build_ahead", False))
    return RotorConfig(tuple(rb), disks, unb, probes, float(values["rotor.speed"]),
                       float(values["rotor.max_acceleration"]), float(values["rotor.max_speed"]),
                       float(values["rotor.modes_speed_step"]), float(values["rotor.band"]),
                       bool(values["rotor.gyroscopic"]), bool(values["rotor.rotary_inertia"]), build_ahead=ahead)


def with_rotor_file(cfg, path: str):
    """``cfg`` (a ``PlantConfig`` of model rotor) with the rotor of the
    rotor file ``path``: its shaft, bearings (by their names), disks,
    unbalances, probes and switches; the drive and the step as the
    parameters say.  ValueError naming the file's entry."""
    from dataclasses import replace

    from .rotorfile import load_rotor
    rf = load_rotor(path)
    r = rf.rotor
    probes = tuple(Probe(name, node, angle) for name, node, angle in rf.probes)
    if len({p.name for p in probes}) != len(probes):
        raise ValueError(f"rotor.file {path}: two probes with one name")
    rot = replace(cfg.rotor, bearings=tuple(r.bearings), disks=tuple(r.disks), unbalances=tuple(rf.unbalances),
                  probes=probes, gyroscopic=r.gyroscopic, rotary_inertia=r.rotary_inertia,
                  notes=tuple(rf.notes))
    names = tuple(name for _node, name in sorted(rf.bearing_names))
    return replace(cfg, geometry=r.geom, bearings=tuple(r.bearings), bearing_names=names, bearing_snaps=(),
                   rotor=rot)


def rotor_of(cfg):
    """The Rotor (matrices, bearings, disks) of a ``params.PlantConfig`` (model rotor)."""
    from .physics import Rotor
    r = cfg.rotor
    return Rotor(cfg.geometry, r.bearings, r.disks, rotary_inertia=r.rotary_inertia, gyroscopic=r.gyroscopic)


def build_rotor_plant(cfg):
    """The node's rotor plant of a ``params.PlantConfig`` (model rotor)."""
    from .plant import RotorNodePlant
    r = cfg.rotor
    return RotorNodePlant(rotor_of(cfg), r.unbalances, r.probes, speed=r.speed, max_accel=r.max_accel,
                          max_speed=r.max_speed, dt=cfg.dt, substeps=cfg.substeps, history=cfg.history,
                          form="caputo" if cfg.form == "paper_literal" else cfg.form, band=r.band,
                          max_energy=cfg.max_energy, n_modes=cfg.n_modal, modes_step=r.modes_step,
                          bearing_names=cfg.bearing_names, build_ahead=r.build_ahead)
