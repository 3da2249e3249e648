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


def _flags(shafts, where) -> dict:
    """The shaft elements' switches, one value each for the rotor."""
    flags = {}
    for q in ("shear_effects", "rotary_inertia", "gyroscopic"):
        vals = {bool(v.get(q, True)) for _t, v in shafts}
        if len(vals) != 1:
            raise ValueError(f"{where}: {q} differs between shaft elements (one value per rotor here)")
        flags[q] = vals.pop()
    if {v.get("shear_method_calc", "cowper") for _t, v in shafts} - {"cowper"}:
        raise ValueError(f"{where}: shear_method_calc other than cowper")
    return flags


def _sections(shafts, where):
    """(materials, sections): the elements on each node as one section (layers if several)."""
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
    return materials, sections


def _masses(doc, where) -> list:
    out = []
    for tag, v in _elements(doc, "PointMass"):
        mx, my = float(v.get("mx", v.get("m", 0.0))), float(v.get("my", v.get("m", 0.0)))
        if mx != my:
            raise ValueError(f"{where}: point mass {tag!r} has mx != my (not handled)")
        out.append({"node": int(v["n"]), "m": mx})
    return out


def _bearing_entry(kind, tag, v, where, fractional) -> dict:
    """One ROSS bearing or seal as a rotor file's bearing (constant, or tables over speed)."""
    if any(any(float(x) != 0.0 for x in (v.get(q) or [0])) for q in _MASS):
        raise ValueError(f"{where}: {tag!r} has added-mass coefficients (not handled)")
    b = {"name": _name(tag), "node": int(v["n"])}
    if kind == "SealElement":
        b["seal"] = True             # not a support of the static deflection (as ROSS's run_static)
    speeds = [float(w) for w in v.get("frequency") or []]
    table = {q: [float(x) for x in (v.get(q) if isinstance(v.get(q), list) else [v.get(q, 0.0)])] for q in _COEFFS}
    if len(speeds) > 1 and any(len(set(x)) > 1 for x in table.values()):
        b["speeds"] = speeds
        b.update(table)
    else:
        b.update({q: x[0] for q, x in table.items()})
    alpha = fractional.pop(tag, None)
    if alpha is not None:
        b["alpha_x"] = float(alpha)
    return b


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
    flags = _flags(shafts, where)
    materials, sections = _sections(shafts, where)
    disks = [{"node": int(v["n"]), "m": float(v["m"]), "id": float(v["Id"]), "ip": float(v["Ip"])}
             for _t, v in _elements(doc, "DiskElement")]
    bearings = [_bearing_entry(kind, tag, v, where, fractional)
                for kind in ("BearingElement", "SealElement") for tag, v in _elements(doc, kind)]
    if fractional:
        raise ValueError(f"{where}: no bearing named {sorted(fractional)} to make fractional")
    out = {"materials": materials, "shear": flags["shear_effects"], "rotary_inertia": flags["rotary_inertia"],
           "gyroscopic": flags["gyroscopic"], "sections": sections, "disks": disks, "bearings": bearings}
    masses = _masses(doc, where)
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


def write_atomic(path: str, text: str) -> None:
    """``text`` into ``path`` whole or not at all (a full disk leaves no half file)."""
    import os
    tmp = path + ".tmp"
    try:
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_rotor_file(doc: dict, out: str, source: str) -> None:
    import yaml
    write_atomic(out, HEADER.format(source=source) + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None,
                                                                    width=110))


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if v == v and abs(v) != float("inf") else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {v!r}")


def rotor_to_ross(rf, source: str = "") -> str:
    """A rotor file's rotor (``rotorfile.RotorFile``) as ROSS 2.3.0's
    ``Rotor.load`` reads it (TOML): each element of each section (each
    layer) a ShaftElement on its node, each disk a DiskElement, each bearing
    a BearingElement (a speed-dependent one with its tables).  A fractional
    damper has no ROSS element: refused by name."""
    from .physics import TabulatedBearing
    r = rf.rotor
    g = r.geom
    if not hasattr(g, "per_element"):
        raise ValueError("a rotor of sections is needed (a rotor file)")
    names = dict(rf.bearing_names)
    tables = []

    def table(key, fields, sub=None):
        lines = [f'["{key}"]'] + [f"{k} = {_toml_value(v)}" for k, v in fields.items()]
        if sub:
            lines += ["", f'["{key}".material]'] + [f"{k} = {_toml_value(v)}" for k, v in sub.items()]
        tables.append("\n".join(lines))

    for e, layers in enumerate(g.per_element):
        for j, s in enumerate(layers):
            m = s.material
            table(f"ShaftElement_shaft {e} {j}",
                  {"L": s.length / s.elements, "idl": s.id, "odl": s.od, "idr": s.id, "odr": s.od, "n": e,
                   "axial_force": 0, "torque": 0, "shear_effects": g.shear, "rotary_inertia": r.rotary_inertia,
                   "gyroscopic": r.gyroscopic, "shear_method_calc": "cowper", "tag": f"shaft {e} {j}"},
                  {"name": m.name, "rho": m.rho, "E": m.E, "G_s": m.G})
    for k, (n, d) in enumerate(r.disks):
        table(f"DiskElement_disk {k}", {"n": n, "m": d.m, "Id": d.id, "Ip": d.ip, "tag": f"disk {k}"})
    for n, b in r.bearings:
        name = names.get(n, f"bearing_{n}")
        if b.alpha_x != 1.0 or b.alpha_y != 1.0:
            raise ValueError(f"bearing {name}: a fractional damper (alpha {b.alpha_x:g}, {b.alpha_y:g}) has no "
                             "ROSS element")
        if isinstance(b, TabulatedBearing):
            sp = list(b.speeds)
            coefs = {q: list(getattr(b, q)) * (len(sp) if len(getattr(b, q)) == 1 else 1) for q in _COEFFS}
            fields = {**coefs, "frequency": sp}
        else:
            fields = {q: float(getattr(b, q)) for q in _COEFFS}
        kind = "SealElement" if n in set(rf.seals) else "BearingElement"
        table(f"{kind}_{name}", {"n": n, **fields, "tag": name})
    head = ("# A rotor exported by fracdamp_ros" + (f" from {source}" if source else "")
            + " for ROSS 2.3.0 (Rotor.load).\n\nross_version = \"2.3.0\"\n\n[parameters]\n")
    return head + "\n" + "\n\n".join(tables) + "\n"
