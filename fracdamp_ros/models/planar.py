"""What the built-in models share: a shaft's geometry and its bearings by
name and position (``shaft.*``, ``bearings``, ``bearing_<name>.*``), and
the 1-DOF oscillator's ``oscillator.*`` (whose poles the shaft also
publishes), turned into one :class:`PlantConfig`.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.oscillator import OscillatorParams
from ..core.shaft import Bearing, ShaftGeometry
from . import check_names

PLANAR_PARAMS = {
    "shaft.length": (1.0, "shaft length L (m)", (1e-3, 100.0), True),
    "shaft.diameter": (0.04, "shaft diameter d (m); the paper's frequencies need 0.04", (1e-4, 10.0), True),
    "shaft.youngs_modulus": (210e9, "Young's modulus E (Pa)", (1e6, 1e13), True),
    "shaft.density": (7900.0, "density rho (kg/m^3)", (1.0, 1e5), True),
    "shaft.elements": (60, "number of Euler-Bernoulli elements", (1, 400), True),
    "oscillator.m": (1.0, "oscillator mass m (kg)", (1e-9, 1e9), True),
    "oscillator.c": (1.0, "oscillator damper c (N s^alpha/m)", (0.0, 1e9), False),
    "oscillator.k": (1.0, "oscillator stiffness k (N/m)", (0.0, 1e12), False),
    "oscillator.alpha": (0.5, "oscillator fractional order alpha", (0.0, 1.0), False),
}
# The bearings, by name: ``bearings`` lists them left to right, and each has
# bearing_<name>.{position,k,c,alpha}.  The default is the paper's two end
# bearings, left and right.
DEFAULT_BEARINGS = ("left", "right")
RIGHT_END = -1.0                          # a position meaning "the right end", whatever the length
PLANAR_PARAMS["bearings"] = (list(DEFAULT_BEARINGS), "the bearings' names, left to right; each has "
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


def check_bearing_names(names) -> tuple:
    """``bearings``: distinct lower-case names (letters, digits, _), at least one."""
    return check_names("bearings", names)


def planar_parameters(bearings=DEFAULT_BEARINGS) -> dict:
    """``shaft.*``, ``oscillator.*``, ``bearings`` and each bearing's four."""
    out = dict(PLANAR_PARAMS)
    for name in check_bearing_names(bearings):
        out.update(bearing_params(name))
    return out


@dataclass(frozen=True)
class PlantConfig:
    """What a built-in plant is built from, turned from the parameters
    once: the validation of a change and the node build the same objects."""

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
    rotor: object = None        # model rotor: a models.rotor RotorConfig

    def snap_notes(self) -> list:
        """Where a position was moved to its nearest node (the shaft's), as log lines."""
        return [f"{name}: position {pos:g} m snapped to node {node} ({x:g} m)"
                for name, pos, node, x in self.bearing_snaps if pos != RIGHT_END and abs(pos - x) > 1e-12]

    @property
    def stepped_substeps(self) -> int:
        """The substeps the integrator really takes (``form: paper_literal``
        is the paper's scheme at its own step: 1), what a model of the run
        as it stepped must use."""
        return 1 if self.form == "paper_literal" else self.substeps


def bearing_node(position: float, geom: ShaftGeometry, what: str = "bearing") -> int:
    """The node nearest to ``position`` (m from the left end; RIGHT_END: the last node)."""
    if position == RIGHT_END:
        return geom.elements
    if not 0.0 <= position <= geom.length:
        raise ValueError(f"{what} position {position:g} m is not on the shaft (0 .. {geom.length:g} m)")
    return int(round(position / geom.length * geom.elements))


def planar_config(values: dict, more=None) -> PlantConfig:
    """Parameters (every key of the table) → PlantConfig; ValueError if they
    do not make a plant.  ``more(values, geom, ((name, node), ...),
    node_of)`` → the config's ``rotor`` (``node_of(position, what)``: the
    nearest node, its snap noted).  Files recorded before ``bearings`` have
    the two end bearings and no positions: the defaults."""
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
    extra = None
    if more is not None:
        def node_of(pos, what):
            node = bearing_node(pos, geom, what)
            snaps.append((what, float(pos), node, float(geom.nodes_x[node])))
            return node
        extra = more(values, geom, list(zip(names, nodes)), node_of)
    return PlantConfig(values["model"], geom, tuple(bearings), osc, float(values["time_step"]),
                       int(values["substeps"]), values["history"], values["form"],
                       int(values["modal.modes"]), float(values["limits.max_energy"]), names, tuple(snaps), extra)


def oscillator_poles(cfg: PlantConfig) -> dict:
    """The ``poles`` output: the oscillator.* parameters' poles (closed form)."""
    from ..core.oscillator import poles
    return poles(cfg.oscillator).as_dict()


def planar_io(n_nodes, bearing_names, n_state, n_modal=0):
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
