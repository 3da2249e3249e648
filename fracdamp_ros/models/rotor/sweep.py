"""Design maps of a rotor file (``fracdamp rotor sweep``), on the sweep
machinery of ``fracdamp_ros.sweep`` (Dask, resumable, the same validation
before anything is written).

A variable is a path to a number in the rotor file: ``bearings.<name>.k``
(or ``kxx``, ``c``, ``alpha``, ...), ``disks.<i>.m`` (or a geometry key),
``masses.<i>.m``, ``sections.<i>.od`` (``length``, ``id``),
``unbalances.<i>.magnitude``; ``bearings.<name>.k`` sets both directions of
an isotropic bearing.  Each point: the Campbell diagram over the speed
range (its critical speeds, any whirl, with their forward content and log
decrement, the instability onset, whether the search was complete there),
and with the file's unbalances, at the file's first probe (else the first
unbalance's node): API 684's amplification factor and required separation
margin at each critical speed, and the peak of the steady response.
"""
from __future__ import annotations

import copy
import math

import numpy as np

MODEL = "rotor"


def _speeds(text: str) -> np.ndarray:
    from ...sweep import parse_axis
    v = parse_axis(text)
    if v.size < 2 or v[0] < 0:
        raise ValueError(f"--speed {text}: a range a:b:n of at least two non-negative speeds (rad/s)")
    return v


def _slot(doc: dict, path: str):
    """(container, key) of ``path`` in the file's content, or ValueError naming it."""
    parts = path.split(".")
    if len(parts) != 3:
        raise ValueError(f"sweep variable {path!r}: expected LIST.ITEM.KEY (bearings.<name>.k, disks.0.m, ...)")
    kind, item, key = parts
    items = doc.get(kind)
    if not isinstance(items, list):
        raise ValueError(f"sweep variable {path!r}: the rotor file has no list {kind!r}")
    if kind == "bearings" and not item.isdigit():
        found = [b for b in items if isinstance(b, dict) and b.get("name") == item]
        if not found:
            raise ValueError(f"sweep variable {path!r}: no bearing named {item!r} "
                             f"(the file's: {[b.get('name') for b in items]})")
        entry = found[0]
    else:
        if not item.isdigit() or int(item) >= len(items):
            raise ValueError(f"sweep variable {path!r}: {kind} has items 0 .. {len(items) - 1}")
        entry = items[int(item)]
    if not isinstance(entry, dict) or key not in entry:
        raise ValueError(f"sweep variable {path!r}: that entry has no {key!r} (it has {sorted(entry)})")
    v = entry[key]
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        raise ValueError(f"sweep variable {path!r}: {key} is not one number there ({v!r})")
    return entry, key


def apply(doc: dict, pt: dict) -> dict:
    """The file's content with the point's values put in."""
    out = copy.deepcopy(doc)
    for path, value in pt.items():
        if path == "point":
            continue
        entry, key = _slot(out, path)
        entry[key] = float(value)
    return out


def make_spec(rotor_path: str, axes: dict, *, speeds: str = "0:1000:21", modes: int = 8, criticals: int = 4,
              samples: int = 0, seed: int = 0) -> dict:
    """A rotor sweep as plain data (spec.json): the rotor file's content
    itself (a sweep resumed elsewhere needs no file), the axes, the speeds."""
    import yaml
    try:
        with open(rotor_path) as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise ValueError(f"rotor file {rotor_path}: {e.strerror}") from None
    spec = {"model": MODEL, "rotor": doc, "axes": {k: str(v) for k, v in axes.items()}, "speeds": str(speeds),
            "modes": int(modes), "criticals": int(criticals), "samples": int(samples), "seed": int(seed)}
    validate(spec)
    return spec


def validate(spec: dict) -> None:
    """ValueError for anything a point would refuse, before anything is
    written: the rotor, every path, and the rotor at each axis's ends (the
    grid's values) read as a rotor file."""
    from ...sweep import parse_axis
    from .rotorfile import read_rotor
    if spec["samples"] < 0:
        raise ValueError(f"samples must be >= 0 (0: the grid), got {spec['samples']}")
    if not 1 <= spec["modes"] <= 50 or not 1 <= spec["criticals"] <= 50:
        raise ValueError("modes and criticals must be in [1, 50]")
    if not isinstance(spec["rotor"], dict):
        raise ValueError("the rotor file is not a mapping")
    read_rotor(spec["rotor"])
    _speeds(spec["speeds"])
    if not spec["axes"]:
        raise ValueError("a sweep needs at least one variable (--vary PATH=A:B:N)")
    for path, text in spec["axes"].items():
        _slot(spec["rotor"], path)
        values = parse_axis(text)
        for v in (values[0], values[-1]) if spec["samples"] else values:
            if not math.isfinite(v):
                raise ValueError(f"--vary {path}={text}: {v} is not finite")
            try:
                read_rotor(apply(spec["rotor"], {path: v}))
            except ValueError as e:
                raise ValueError(f"--vary {path}={text}: at {v:g}: {e}") from None


def columns(spec: dict) -> list:
    cols = ["point", *spec["axes"], "complete", "instability_speed", "n_critical"]
    for i in range(1, spec["criticals"] + 1):
        cols += [f"critical_{i}", f"forward_{i}", f"log_dec_{i}", f"af_{i}", f"sm_required_{i}"]
    return cols + ["peak_response", "peak_speed"]


def evaluate(pt: dict, spec: dict) -> dict:
    """One point: a CSV row of :func:`columns` (numbers, None where none)."""
    from .physics import amplification_from_model, campbell, unbalance_response
    from .rotorfile import read_rotor
    rf = read_rotor(apply(spec["rotor"], pt))
    r, speeds = rf.rotor, _speeds(spec["speeds"])
    res = campbell(r, speeds, spec["modes"])
    row = dict(pt)
    row["complete"] = 1.0 if res.complete else 0.0
    row["instability_speed"] = res.instability_speed
    row["n_critical"] = len(res.criticals)
    node = rf.probes[0][1] if rf.probes else (rf.unbalances[0][0] if rf.unbalances else None)
    for i, c in enumerate(res.criticals[:spec["criticals"]], 1):
        row[f"critical_{i}"], row[f"forward_{i}"], row[f"log_dec_{i}"] = c.speed, c.forward, c.log_dec
        if rf.unbalances and c.speed > 0:
            amp = amplification_from_model(r, rf.unbalances, node, c.speed)
            row[f"af_{i}"] = amp["amplification_factor"]
            row[f"sm_required_{i}"] = amp["separation_margin_required_percent"]
    if rf.unbalances:
        resp = unbalance_response(r, rf.unbalances, speeds[speeds > 0])
        major = resp.probe(node)["major_axis"]
        k = int(np.argmax(major))
        row["peak_response"], row["peak_speed"] = float(major[k]), float(resp.speeds[k])
    return row
