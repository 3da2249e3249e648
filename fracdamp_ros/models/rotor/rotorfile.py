"""The rotor file: one YAML description of a rotor, read by the command
line (``fracdamp campbell|unbalance --rotor FILE``).  Units are SI
throughout (m, kg, kg m², Pa, kg/m³, N/m, N s^α/m, N s/m, rad)::

    materials:                  # optional: the library's steel,
      my_steel: {E: 2.05e11, rho: 7850.0, poisson: 0.29}   # stainless_steel, aluminium, titanium
    shear: true                 # Timoshenko (Cowper's κ); false: Rayleigh
    rotary_inertia: true
    gyroscopic: true
    sections:                   # left to right
      - {length: 0.1, od: 0.05, elements: 2}                # id 0 (solid), material steel
      - {length: 0.8, od: 0.08, id: 0.03, material: my_steel, elements: 8}
    disks:                      # by mass and inertias, or by geometry
      - {position: 0.5, m: 10.0, id: 0.05, ip: 0.1}
      - {position: 0.7, width: 0.04, od: 0.3, id: 0.08, material: steel}
    masses:                     # point masses (no inertia)
      - {position: 0.9, m: 1.5}
    bearings:                   # k, c, alpha in both directions, or per direction (seal: true: not a support)
      - {name: left, position: 0.0, k: 1.0e6, c: 500.0, alpha: 0.7}
      - {name: right, position: 1.0, kxx: 1.0e6, kyy: 1.5e6, cxx: 500.0, alpha_x: 0.7, kxy: 1.0e4}
    unbalances:
      - {position: 0.5, magnitude: 1.0e-4, phase: 0.0}       # m e (kg m), rad
    probes:
      - {name: px, position: 0.5, angle: 0.0}               # rad from x towards y

A position is snapped to the nearest node (``notes`` says where); ``node:``
instead of ``position:`` names a node directly.  Any mistake is a
ValueError naming the file and the entry.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np

from .physics import Disk, Rotor, RotorBearing, TabulatedBearing
from .sections import MATERIALS, Material, Section, SectionedShaft

_BEARING_KEYS = {"name", "position", "node", "k", "c", "alpha", "kxx", "kyy", "cxx", "cyy", "alpha_x", "alpha_y",
                 "kxy", "kyx", "cxy", "cyx", "speeds", "seal"}
_TOP = {"materials", "shear", "rotary_inertia", "gyroscopic", "sections", "disks", "masses", "bearings",
        "unbalances", "probes"}


@dataclass
class RotorFile:
    """A rotor file, read: the rotor, its unbalances (node, m e, phase),
    its probes (name, node, angle) and where positions were snapped."""

    rotor: Rotor
    bearing_names: list = field(default_factory=list)    # (node, name) per bearing
    seals: list = field(default_factory=list)            # the nodes of the bearings marked seal: true
    unbalances: list = field(default_factory=list)
    probes: list = field(default_factory=list)
    notes: list = field(default_factory=list)


def _only(entry: dict, keys, where: str) -> None:
    if not isinstance(entry, dict):
        raise ValueError(f"{where}: expected a mapping, got {entry!r}")
    extra = set(entry) - set(keys)
    if extra:
        raise ValueError(f"{where}: unknown key(s) {sorted(extra)} (known: {sorted(keys)})")


def _num(entry: dict, key: str, where: str, default=None) -> float:
    v = entry.get(key, default)
    if v is None:
        raise ValueError(f"{where}: {key} is missing")
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ValueError(f"{where}: {key} must be a number, got {v!r}")
    try:
        x = float(v)                     # YAML 1.1 leaves 1e6 a string
    except ValueError:
        raise ValueError(f"{where}: {key} must be a number, got {v!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{where}: {key} must be finite, got {v!r}")
    return x


def _node(entry: dict, nodes_x: np.ndarray, where: str, notes: list) -> int:
    if ("node" in entry) == ("position" in entry):
        raise ValueError(f"{where}: give one of position (m) or node")
    if "node" in entry:
        n = entry["node"]
        if isinstance(n, bool) or not isinstance(n, int) or not -len(nodes_x) <= n < len(nodes_x):
            raise ValueError(f"{where}: node must be an integer 0 .. {len(nodes_x) - 1}, got {n!r}")
        return n % len(nodes_x)
    x = _num(entry, "position", where)
    if not -1e-9 <= x <= nodes_x[-1] + 1e-9:
        raise ValueError(f"{where}: position {x:g} m is off the shaft (0 .. {nodes_x[-1]:g} m)")
    n = int(np.argmin(np.abs(nodes_x - x)))
    if abs(nodes_x[n] - x) > 1e-9:
        notes.append(f"{where}: position {x:g} m at node {n} ({nodes_x[n]:g} m)")
    return n


def _materials(doc: dict, where: str) -> dict:
    mats = dict(MATERIALS)
    for name, m in (doc.get("materials") or {}).items():
        w = f"{where}: materials.{name}"
        _only(m, {"E", "rho", "poisson", "G"}, w)
        if "G" in m and "poisson" in m:
            raise ValueError(f"{w}: give poisson or G, not both")
        try:
            if "G" in m:
                mats[name] = Material.from_shear_modulus(name, _num(m, "E", w), _num(m, "rho", w), _num(m, "G", w))
            else:
                mats[name] = Material(name, _num(m, "E", w), _num(m, "rho", w), _num(m, "poisson", w, 0.3))
        except ValueError as e:
            raise ValueError(f"{w}: {e}") from None
    return mats


def _material(mats: dict, entry: dict, where: str) -> Material:
    name = entry.get("material", "steel")
    if name not in mats:
        raise ValueError(f"{where}: material {name!r} is not known (known: {sorted(mats)})")
    return mats[name]


def _table(b: dict, where: str) -> TabulatedBearing:
    """A bearing whose coefficients are tables over ``speeds`` (rad/s)."""
    def values(key, default=None):
        v = b.get(key, default)
        if v is None:
            return None
        items = v if isinstance(v, list) else [v]
        return tuple(_num({key: x}, key, where) for x in items)
    iso = {"k", "c", "alpha"} & set(b)
    if iso:
        raise ValueError(f"{where}: with speeds, give the coefficients per direction (kxx, cxx, ...)")
    try:
        return TabulatedBearing(values("speeds"), values("kxx"), values("kyy"), values("kxy", 0.0),
                                values("kyx", 0.0), values("cxx", 0.0), values("cyy"), values("cxy", 0.0),
                                values("cyx", 0.0), _num(b, "alpha_x", where, 1.0),
                                _num(b, "alpha_y", where, b.get("alpha_x", 1.0)))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def _bearing(b: dict, where: str):
    _only(b, _BEARING_KEYS, where)
    b = {k: v for k, v in b.items() if k != "seal"}
    if "speeds" in b:
        return _table(b, where)
    iso = {"k", "c", "alpha"} & set(b)
    per = {"kxx", "kyy", "cxx", "cyy", "alpha_x", "alpha_y"} & set(b)
    if iso and per:
        raise ValueError(f"{where}: give k, c, alpha (both directions) or kxx, cxx, alpha_x, ... , not both")
    g = lambda k, d=None: _num(b, k, where, d)  # noqa: E731
    try:
        if not per:
            return RotorBearing(kxx=g("k"), cxx=g("c", 0.0), alpha_x=g("alpha", 1.0), kxy=g("kxy", 0.0),
                                kyx=g("kyx", 0.0), cxy=g("cxy", 0.0), cyx=g("cyx", 0.0))
        return RotorBearing(kxx=g("kxx"), cxx=g("cxx", 0.0), alpha_x=g("alpha_x", 1.0), kyy=g("kyy", g("kxx")),
                            cyy=g("cyy", g("cxx", 0.0)), alpha_y=g("alpha_y", g("alpha_x", 1.0)),
                            kxy=g("kxy", 0.0), kyx=g("kyx", 0.0), cxy=g("cxy", 0.0), cyx=g("cyx", 0.0))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def _disk(d: dict, mats: dict, where: str) -> Disk:
    if "width" in d:                         # from geometry, as ROSS's DiskElement.from_geometry
        _only(d, {"position", "node", "width", "od", "id", "material"}, where)
        w, od, i_d = _num(d, "width", where), _num(d, "od", where), _num(d, "id", where, 0.0)
        if not (w > 0 and 0 <= i_d < od):
            raise ValueError(f"{where}: width > 0 and 0 <= id < od are needed")
        m = _material(mats, d, where).rho * math.pi * w * (od ** 2 - i_d ** 2) / 4
        ip = m * (od ** 2 + i_d ** 2) / 8
        return Disk(m, ip / 2 + m * w ** 2 / 12, ip)
    _only(d, {"position", "node", "m", "id", "ip"}, where)
    try:
        return Disk(_num(d, "m", where), _num(d, "id", where, 0.0), _num(d, "ip", where, 0.0))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def _list(doc, key, where):
    v = doc.get(key) or []
    if not isinstance(v, list):
        raise ValueError(f"{where}: {key} must be a list, got {v!r}")
    return v


def _section(s, i, mats, where):
    """One entry of ``sections``: a Section, or a tuple of coaxial layers."""
    w = f"{where}: sections[{i}]"
    _only(s, {"length", "od", "id", "material", "elements", "layers"}, w)
    layers = s.get("layers")
    if layers is not None and ({"od", "id", "material"} & set(s) or not isinstance(layers, list) or not layers):
        raise ValueError(f"{w}: layers is a list of {{od, id, material}}, and then od, id, material go in it")
    try:
        parts = []
        for j, layer in enumerate(layers or [s]):
            lw = f"{w}.layers[{j}]" if layers else w
            if layers:
                _only(layer, {"od", "id", "material"}, lw)
            parts.append(Section(_num(s, "length", w), _num(layer, "od", lw), _num(layer, "id", lw, 0.0),
                                 _material(mats, layer, lw), s.get("elements", 1)))
    except ValueError as e:
        raise ValueError(str(e) if str(e).startswith(w) else f"{w}: {e}") from None
    return tuple(parts) if layers else parts[0]


def _flags(doc, where) -> dict:
    flags = {}
    for k in ("shear", "rotary_inertia", "gyroscopic"):
        flags[k] = doc.get(k, True)
        if not isinstance(flags[k], bool):
            raise ValueError(f"{where}: {k} must be true or false, got {flags[k]!r}")
    return flags


def _masses_on_nodes(doc, x, mats, where, notes) -> list:
    """The disks and point masses, by node, those at one node one rigid body."""
    disks = [(_node(d, x, f"{where}: disks[{i}]", notes), _disk(d, mats, f"{where}: disks[{i}]"))
             for i, d in enumerate(_list(doc, "disks", where))]
    for i, m in enumerate(_list(doc, "masses", where)):
        w = f"{where}: masses[{i}]"
        _only(m, {"position", "node", "m"}, w)
        disks.append((_node(m, x, w, notes), Disk(_num(m, "m", w), 0.0, 0.0)))
    merged = {}
    for n, d in disks:
        o = merged.get(n, Disk(0.0, 0.0, 0.0))
        merged[n] = Disk(o.m + d.m, o.id + d.id, o.ip + d.ip)
    return sorted(merged.items())


def _bearings(doc, x, where, notes):
    """((node, bearing), ...), ((node, name), ...), the seals' nodes."""
    entries = _list(doc, "bearings", where)
    bearings = [(_node(b, x, f"{where}: bearings[{i}]", notes), _bearing(b, f"{where}: bearings[{i}]"))
                for i, b in enumerate(entries)]
    names, seals = [], []
    for i, ((n, _b), b) in enumerate(zip(bearings, entries)):
        if not isinstance(b.get("seal", False), bool):
            raise ValueError(f"{where}: bearings[{i}]: seal must be true or false")
        if b.get("seal", False):
            seals.append(n)
        name = str(b.get("name", f"b{i}"))
        if not name.replace("_", "").isalnum() or not name[:1].isalpha() or name != name.lower():
            raise ValueError(f"{where}: bearings[{i}]: name {name!r}: lower case letters, digits and _")
        names.append((n, name))
    if len({nm for _n, nm in names}) != len(names):
        raise ValueError(f"{where}: bearings: two with one name")
    if len({n for n, _ in bearings}) != len(bearings):
        raise ValueError(f"{where}: bearings: two at one node")
    return bearings, names, seals


def _unbalances(doc, x, where, notes) -> list:
    out = []
    for i, u in enumerate(_list(doc, "unbalances", where)):
        w = f"{where}: unbalances[{i}]"
        _only(u, {"position", "node", "magnitude", "phase"}, w)
        me = _num(u, "magnitude", w)
        if me < 0:
            raise ValueError(f"{w}: magnitude (m e, kg m) must be non-negative, got {me!r}")
        out.append((_node(u, x, w, notes), me, _num(u, "phase", w, 0.0)))
    return out


def _probes(doc, x, where, notes) -> list:
    out = []
    for i, p in enumerate(_list(doc, "probes", where)):
        w = f"{where}: probes[{i}]"
        _only(p, {"name", "position", "node", "angle"}, w)
        out.append((str(p.get("name", f"probe{i}")), _node(p, x, w, notes), _num(p, "angle", w, 0.0)))
    return out


def read_rotor(doc: dict, where: str = "rotor file") -> RotorFile:
    """A rotor file's content (the parsed YAML) → :class:`RotorFile`."""
    _only(doc, _TOP, where)
    mats = _materials(doc, where)
    sections = [_section(s, i, mats, where) for i, s in enumerate(_list(doc, "sections", where))]
    if not sections:
        raise ValueError(f"{where}: sections: at least one is needed")
    flags = _flags(doc, where)
    shaft = SectionedShaft(sections, shear=flags["shear"])
    x, notes = shaft.nodes_x, []
    disks = _masses_on_nodes(doc, x, mats, where, notes)
    bearings, names, seals = _bearings(doc, x, where, notes)
    try:
        rotor = Rotor(shaft, bearings, disks, rotary_inertia=flags["rotary_inertia"], gyroscopic=flags["gyroscopic"])
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    return RotorFile(rotor, names, seals, _unbalances(doc, x, where, notes), _probes(doc, x, where, notes), notes)


def load_rotor(path: str) -> RotorFile:
    """Read a rotor file (ValueError naming the file and the entry)."""
    import yaml
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise ValueError(f"rotor file {path}: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise ValueError(f"rotor file {path}: not YAML: {e}") from None
    if not isinstance(doc, dict):
        raise ValueError(f"rotor file {path}: expected a mapping of sections, bearings, ..., got {type(doc).__name__}")
    return read_rotor(doc, f"rotor file {path}")
