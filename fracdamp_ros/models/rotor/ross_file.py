"""ROSS's rotors brought in: a rotor saved by ROSS 2.3.0 (``Rotor.save``,
TOML) as a rotor file of ours (``docs/rotor_file.md``).

What is read: shaft elements (cylindrical; elements sharing a node number
are coaxial layers), their materials (E, G_s, ρ), their shear, rotary
inertia and gyroscopic flags (one value for the whole rotor), disks,
point masses, and bearings and seals (constant or tables over
``frequency``, the running speed in rad/s; viscous: α = 1).  What is
refused, by name: conical elements, added-mass coefficients, flags that
differ between elements, other element types.  ``fractional``: bearings
by ROSS tag whose direct dampers become fractional (``{tag: alpha}``).
"""
from __future__ import annotations

_COEFFS = ("kxx", "kyy", "kxy", "kyx", "cxx", "cyy", "cxy", "cyx")
_MASS = ("mxx", "mxy", "myx", "myy")


def _name(tag: str) -> str:
    """A ROSS tag ("Seal 12") as a name of ours (``seal_12``)."""
    import re
    name = re.sub(r"[^a-z0-9_]+", "_", tag.lower()).strip("_") or "bearing"
    return name if name[0].isalpha() else "b_" + name


def _elements(doc: dict, kind: str) -> list:
    return [(k.split("_", 1)[1], v) for k, v in doc.items() if k.startswith(kind + "_") and isinstance(v, dict)]


def ross_to_rotor_file(doc: dict, where: str = "ROSS file", fractional=None) -> dict:
    """A ROSS save (the TOML's content) → a rotor file's content."""
    fractional = dict(fractional or {})
    known = ("ShaftElement", "DiskElement", "BearingElement", "SealElement", "PointMass")
    other = sorted({k.split("_", 1)[0] for k, v in doc.items() if isinstance(v, dict) and k != "parameters"}
                   - set(known))
    if other:
        raise ValueError(f"{where}: element types not handled: {other}")
    shafts = _elements(doc, "ShaftElement")
    if not shafts:
        raise ValueError(f"{where}: no shaft elements")
    flags = {}
    for q in ("shear_effects", "rotary_inertia", "gyroscopic"):
        vals = {bool(v.get(q, True)) for _t, v in shafts}
        if len(vals) != 1:
            raise ValueError(f"{where}: {q} differs between shaft elements (one value per rotor here)")
        flags[q] = vals.pop()
    if {v.get("shear_method_calc", "cowper") for _t, v in shafts} - {"cowper"}:
        raise ValueError(f"{where}: shear_method_calc other than cowper")
    materials, by_node = {}, {}
    for tag, v in shafts:
        if v["idl"] != v["idr"] or v["odl"] != v["odr"]:
            raise ValueError(f"{where}: shaft element {tag!r} is conical (not handled yet)")
        m = v["material"]
        materials[m["name"]] = {"E": float(m["E"]), "rho": float(m["rho"]), "G": float(m["G_s"])}
        by_node.setdefault(int(v["n"]), []).append(v)
    nodes = sorted(by_node)
    if nodes != list(range(len(nodes))):
        raise ValueError(f"{where}: shaft elements do not make a chain of nodes 0 .. n")
    sections = []
    for n in nodes:
        layers = by_node[n]
        if len({float(v["L"]) for v in layers}) != 1:
            raise ValueError(f"{where}: the shaft elements on node {n} have different lengths")
        parts = [{"od": float(v["odl"]), "id": float(v["idl"]), "material": v["material"]["name"]} for v in layers]
        sections.append({"length": float(layers[0]["L"]), **parts[0]} if len(parts) == 1 else
                        {"length": float(layers[0]["L"]), "layers": parts})
    disks = [{"node": int(v["n"]), "m": float(v["m"]), "id": float(v["Id"]), "ip": float(v["Ip"])}
             for _t, v in _elements(doc, "DiskElement")]
    masses = []
    for tag, v in _elements(doc, "PointMass"):
        mx, my = float(v.get("mx", v.get("m", 0.0))), float(v.get("my", v.get("m", 0.0)))
        if mx != my:
            raise ValueError(f"{where}: point mass {tag!r} has mx != my (not handled)")
        masses.append({"node": int(v["n"]), "m": mx})
    bearings = []
    for kind in ("BearingElement", "SealElement"):
        for tag, v in _elements(doc, kind):
            if any(any(float(x) != 0.0 for x in (v.get(q) or [0])) for q in _MASS):
                raise ValueError(f"{where}: {tag!r} has added-mass coefficients (not handled)")
            b = {"name": _name(tag), "node": int(v["n"])}
            speeds = [float(w) for w in v.get("frequency") or []]
            table = {q: [float(x) for x in (v.get(q) if isinstance(v.get(q), list) else [v.get(q, 0.0)])]
                     for q in _COEFFS}
            if len(speeds) > 1 and any(len(set(x)) > 1 for x in table.values()):
                b["speeds"] = speeds
                b.update(table)
            else:
                b.update({q: x[0] for q, x in table.items()})
            alpha = fractional.pop(tag, None)
            if alpha is not None:
                b["alpha_x"] = float(alpha)
            bearings.append(b)
    if fractional:
        raise ValueError(f"{where}: no bearing named {sorted(fractional)} to make fractional")
    out = {"materials": materials, "shear": flags["shear_effects"], "rotary_inertia": flags["rotary_inertia"],
           "gyroscopic": flags["gyroscopic"], "sections": sections, "disks": disks, "bearings": bearings}
    if masses:
        out["masses"] = masses
    return out


def import_ross(path: str, fractional=None) -> dict:
    """Read a ROSS 2.3.0 ``Rotor.save`` TOML file (ValueError naming it)."""
    import tomllib
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except OSError as e:
        raise ValueError(f"ROSS file {path}: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"ROSS file {path}: not TOML: {e}") from None
    try:
        return ross_to_rotor_file(doc, f"ROSS file {path}", fractional)
    except (KeyError, TypeError) as e:
        raise ValueError(f"ROSS file {path}: not a ROSS rotor ({type(e).__name__}: {e})") from None


HEADER = """\
# A fracdamp_ros rotor file (docs/rotor_file.md), imported from a ROSS rotor
# ({source}).  SI units: lengths and diameters in m, masses in kg, inertias in
# kg m^2, E and G in Pa, rho in kg/m^3, k in N/m, c in N s/m (alpha_x: the
# order of a fractional direct damper, N s^alpha/m), speeds in rad/s.
"""


def write_rotor_file(doc: dict, out: str, source: str) -> None:
    import yaml
    text = HEADER.format(source=source) + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=110)
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    import os
    os.replace(tmp, out)
