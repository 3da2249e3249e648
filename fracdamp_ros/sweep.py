"""`fracdamp sweep`: design maps over bearing and shaft parameters, on Dask.

A sweep is a grid (or Monte Carlo samples) over some of

    alpha, c, k                     both bearings
    left_alpha, left_c, left_k,     one bearing
    right_alpha, right_c, right_k
    diameter, length                the shaft

Each point gives the first N complex modes (ω_r, η_r and the true pole s_r)
and, unless switched off, the metrics of the seismic release (3 mm at the
right end): peak |w|, overshoot, settling time to 2 %, zero crossings; with
``critical`` also the critical damping of each bearing's 1-DOF equivalent
(half the shaft's mass on k, c D^α).

Points are evaluated in batches (one Dask task per batch, so that the
scheduler's overhead per point stays small) on a local cluster of
single-threaded worker processes, or on an existing cluster
(``scheduler="tcp://HOST:PORT"``).  One BLAS thread per worker: the results
do not depend on who computed them.  Finished points are appended to
``DIR/results.csv`` as they arrive; a sweep started again on the same DIR
and the same spec (``DIR/spec.json``) computes only the points that are
missing.
"""
from __future__ import annotations

import ast
import csv
import json
import math
import os

import numpy as np

from .core.shaft import Bearing, ShaftGeometry

BEARING_VARS = ("alpha", "c", "k")
VARIABLES = BEARING_VARS + tuple(f"{side}_{q}" for side in ("left", "right") for q in BEARING_VARS) + (
    "diameter", "length")
DEFAULTS = {"alpha": 1.0, "c": 50.0, "k": 1e4, "diameter": 0.04, "length": 1.0}
RESPONSE_COLUMNS = ("peak", "overshoot", "settling_time", "zero_crossings")
RELEASE = 3e-3          # m at the right end: the paper's seismic start


def parse_axis(text: str) -> np.ndarray:
    """``a:b:n`` (n points from a to b inclusive), ``a:b:n:log`` (geometric),
    or a single value."""
    parts = str(text).split(":")
    try:
        if len(parts) == 1:
            return np.array([float(parts[0])])
        if len(parts) in (3, 4):
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1:
                raise ValueError("n must be at least 1")
            if len(parts) == 4:
                if parts[3] != "log":
                    raise ValueError(f"the 4th field must be 'log', got {parts[3]!r}")
                if a <= 0 or b <= 0:
                    raise ValueError("a log axis needs positive ends")
                return np.geomspace(a, b, n)
            return np.linspace(a, b, n)
    except ValueError as e:
        raise ValueError(f"axis {text!r}: {e}") from None
    raise ValueError(f"axis {text!r}: expected a:b:n[:log] or one value")


SPEC_OPTIONS = ("samples", "seed", "modes", "response", "critical", "t_end", "steps", "substeps", "elements")


def make_spec(axes: dict, *, samples: int = 0, seed: int = 0, modes: int = 3, response: bool = True,
              critical: bool = False, t_end: float = 1.0, steps: int = 1000, substeps: int = 32,
              elements: int = 60) -> dict:
    """A sweep as plain data (what spec.json holds).  ``axes``: variable ->
    axis text.  ``samples`` > 0: Monte Carlo, uniform (log-uniform for a
    ``:log`` axis) between each axis's ends, instead of the grid."""
    unknown = sorted(set(axes) - set(VARIABLES))
    if unknown:
        raise ValueError(f"unknown sweep variable(s) {unknown}; known: {VARIABLES}")
    for name in axes:
        if name in BEARING_VARS and any(f"{s}_{name}" in axes for s in ("left", "right")):
            raise ValueError(f"--{name} sets both bearings: give it or --left-/--right-{name}, not both")
    if not 1 <= int(modes) <= 50:
        raise ValueError(f"modes must be in [1, 50], got {modes}")
    spec = {"axes": {k: str(v) for k, v in axes.items()}, "samples": int(samples), "seed": int(seed),
            "modes": int(modes), "response": bool(response), "critical": bool(critical),
            "t_end": float(t_end), "steps": int(steps), "substeps": int(substeps), "elements": int(elements)}
    validate(spec)
    return spec


def validate(spec: dict) -> None:
    """ValueError for anything of ``spec`` that a point would refuse, before
    anything is written or started: every axis parsed, every value of it
    within the plant's limits (the node's parameter ranges), the counts
    positive."""
    from .core.fractional import check_alpha
    from .core.newmark import MAX_SUBSTEPS
    from .params import PARAMS
    if spec["samples"] < 0:
        raise ValueError(f"samples must be >= 0 (0: the grid), got {spec['samples']}")
    if spec["steps"] < 1:
        raise ValueError(f"steps must be at least 1, got {spec['steps']}")
    if not (math.isfinite(spec["t_end"]) and spec["t_end"] > 0):
        raise ValueError(f"t_end must be a positive number of seconds, got {spec['t_end']}")
    if not 1 <= spec["substeps"] <= MAX_SUBSTEPS:
        raise ValueError(f"substeps must be in [1, {MAX_SUBSTEPS}], got {spec['substeps']}")
    lo, hi = PARAMS["shaft.elements"].range
    if not lo <= spec["elements"] <= hi:
        raise ValueError(f"elements must be in [{lo}, {hi}] (the node's shaft.elements), got {spec['elements']}")
    ranges = {"length": PARAMS["shaft.length"].range, "diameter": PARAMS["shaft.diameter"].range,
              "k": PARAMS["bearing_left.k"].range, "c": PARAMS["bearing_left.c"].range}
    for name, text in spec["axes"].items():
        values = parse_axis(text)
        q = name.split("_")[-1] if name.startswith(("left_", "right_")) else name
        for v in (values[0], values[-1]) if spec["samples"] else values:
            if not math.isfinite(v):
                raise ValueError(f"--{name.replace('_', '-')} {text}: {v} is not finite")
            if q == "alpha":
                check_alpha(float(v), f"--{name.replace('_', '-')}")
            elif not ranges[q][0] <= v <= ranges[q][1]:
                raise ValueError(f"--{name.replace('_', '-')} {text}: {v:g} is outside [{ranges[q][0]:g}, "
                                 f"{ranges[q][1]:g}]")


def points(spec: dict) -> list[dict]:
    """Every point of the sweep, in a fixed order (index = position)."""
    names = list(spec["axes"])
    axes = [parse_axis(spec["axes"][n]) for n in names]
    if spec["samples"] > 0:
        rng = np.random.default_rng(spec["seed"])
        cols = []
        for n, ax in zip(names, axes):
            lo, hi = float(ax[0]), float(ax[-1])
            u = rng.random(spec["samples"])
            log = spec["axes"][n].endswith(":log")
            cols.append(np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo))) if log else lo + u * (hi - lo))
        rows = zip(*cols) if cols else [()] * spec["samples"]
    else:
        mesh = np.meshgrid(*axes, indexing="ij") if axes else []
        rows = zip(*(m.ravel() for m in mesh)) if axes else [()]
    return [{"point": i, **{n: float(v) for n, v in zip(names, row)}} for i, row in enumerate(rows)]


def _bearings(pt: dict):
    def value(side, q):
        return pt.get(f"{side}_{q}", pt.get(q, DEFAULTS[q]))
    return [Bearing(value(s, "k"), value(s, "c"), value(s, "alpha")) for s in ("left", "right")]


def release_metrics(t: np.ndarray, w: np.ndarray) -> dict:
    """Peak |w|, overshoot (fraction of the travel, past the final value),
    settling time to 2 % of max(travel, peak), and zero crossings (ignoring
    values below 1e-6 of the peak) of a release response."""
    w0 = float(w[0])
    w_final = float(np.mean(w[-max(1, w.size // 10):]))
    peak = float(np.max(np.abs(w)))
    span = abs(w_final - w0)
    direction = math.copysign(1.0, w_final - w0) if span > 0 else 1.0
    over = float(np.max((w - w_final) * direction))
    band = 0.02 * max(span, peak, 1e-300)
    outside = np.nonzero(np.abs(w - w_final) > band)[0]
    settle = float(t[outside[-1]] - t[0]) if outside.size else 0.0
    s = np.where(np.abs(w) <= 1e-6 * peak, 0, np.sign(w))
    s = s[s != 0]
    return {"peak": peak, "overshoot": over / span if span > 1e-15 else 0.0, "settling_time": settle,
            "zero_crossings": int(np.count_nonzero(s[1:] != s[:-1]))}


def _own(spec: dict):
    """The sweep of the model a spec names (its ``ModelSpec.sweep``), or None: the planar shaft's, here."""
    if "model" not in spec:
        return None
    from .models import MODELS
    own = MODELS[spec["model"]].sweep
    if own is None:
        raise ValueError(f"model {spec['model']} has no sweep")
    return own


def evaluate(pt: dict, spec: dict) -> dict:
    """One point: modes, release metrics, critical damping (a CSV row)."""
    own = _own(spec)
    if own is not None:
        return own.evaluate(pt, spec)
    from .core.eigen import complex_modes
    from .core.oscillator import critical_damping
    from .core.shaft import Shaft
    from .models.shaft import ShaftPlant
    geom = ShaftGeometry(length=pt.get("length", DEFAULTS["length"]),
                         diameter=pt.get("diameter", DEFAULTS["diameter"]), elements=spec["elements"])
    left, right = _bearings(pt)
    row = dict(pt)
    res = complex_modes(Shaft(geom, left, right), spec["modes"])
    for i, m in enumerate(res.modes, 1):
        row[f"omega_{i}"], row[f"eta_{i}"] = m.omega, m.loss_factor
        row[f"pole_re_{i}"] = m.pole.real if m.pole is not None else None
        row[f"pole_im_{i}"] = m.pole.imag if m.pole is not None else None
    if spec["response"]:
        plant = ShaftPlant(geom, left, right, dt=spec["t_end"] / spec["steps"], history="soe",
                           substeps=spec["substeps"])
        plant.seismic_start(RELEASE)
        w0 = plant.end_displacement
        out = plant.advance(spec["steps"])
        row.update(release_metrics(np.concatenate(([0.0], out.t)), np.concatenate(([w0], out.end_displacement))))
    if spec["critical"]:
        m_eq = 0.5 * geom.density * geom.area * geom.length
        for side, b in (("left", left), ("right", right)):
            cd = critical_damping(m_eq, b.k, b.alpha) if b.k > 0 else None
            row[f"c_critical_{side}"] = cd.c_critical if cd is not None and cd.exists else None
    return row


def evaluate_batch(batch: list, spec: dict) -> list:
    """A Dask task: several points, so that scheduling costs little per point."""
    return [evaluate(pt, spec) for pt in batch]


def columns(spec: dict) -> list:
    own = _own(spec)
    if own is not None:
        return own.columns(spec)
    cols = ["point", *spec["axes"]]
    for i in range(1, spec["modes"] + 1):
        cols += [f"omega_{i}", f"eta_{i}", f"pole_re_{i}", f"pole_im_{i}"]
    if spec["response"]:
        cols += list(RESPONSE_COLUMNS)
    if spec["critical"]:
        cols += ["c_critical_left", "c_critical_right"]
    return cols


def read_results(out_dir: str) -> list[dict]:
    """The rows of DIR/results.csv as dicts of floats (None for empty cells)."""
    path = os.path.join(out_dir, "results.csv")
    if not os.path.exists(path):
        return []
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            try:
                rows.append({k: (float(v) if v != "" else None) for k, v in r.items()})
            except (TypeError, ValueError):
                continue          # a row cut short by an interruption: computed again
    for r in rows:
        r["point"] = int(r["point"])
    return rows


def run_sweep(spec: dict, out_dir: str, *, workers: int | None = None, scheduler: str | None = None,
              batch: int = 8, progress: bool | None = None) -> dict:
    """Compute the missing points of ``spec`` into ``out_dir``; returns
    {"rows": every row, sorted by point, "computed": how many were computed now}."""
    from .analysis.reader import Progress
    os.makedirs(out_dir, exist_ok=True)
    spec_path = os.path.join(out_dir, "spec.json")
    if os.path.exists(spec_path):
        with open(spec_path) as f:
            old = json.load(f)
        if old != spec:
            raise ValueError(f"{out_dir} holds another sweep (spec.json differs): use a new --out")
    else:
        with open(spec_path, "w") as f:
            json.dump(spec, f, indent=1)
    done = {r["point"]: r for r in read_results(out_dir)}
    todo = [p for p in points(spec) if p["point"] not in done]
    cols = columns(spec)
    path = os.path.join(out_dir, "results.csv")
    bar = Progress(len(todo), f"sweep {len(done)} done, {len(todo)} to do")
    if progress is not None:
        bar.enabled = progress
    batches = [todo[i:i + batch] for i in range(0, len(todo), max(1, int(batch)))]
    # rewritten from the rows read back, so that a row an interruption cut
    # short is dropped (and computed again) rather than glued to the next
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        for r in sorted(done.values(), key=lambda r: r["point"]):
            writer.writerow({k: ("" if r.get(k) is None else r[k]) for k in cols})
        n = 0
        for rows in _execute(batches, spec, workers, scheduler):
            for r in rows:
                writer.writerow({k: ("" if r.get(k) is None else r[k]) for k in cols})
                done[r["point"]] = r
            f.flush()                    # an interruption keeps every finished batch
            n += len(rows)
            bar.update(n)
    bar.close()
    return {"rows": [done[k] for k in sorted(done)], "computed": n}


def run_and_report(spec: dict, a) -> object:
    """A command line's sweep (``a``: its arguments: out, where, plot,
    workers, scheduler, batch, quiet, json): every request checked before
    anything is written, the points computed, summary.json, the maps."""
    check_request(spec, a.where, a.plot)       # before anything is written into --out
    if a.workers is not None and a.workers < 0:
        raise ValueError(f"--workers must be >= 0 (0: in this process), got {a.workers}")
    if a.batch < 1:
        raise ValueError(f"--batch must be at least 1, got {a.batch}")
    if a.scheduler:
        reach(a.scheduler)                     # a scheduler that does not answer: nothing written
    res = run_sweep(spec, a.out, workers=a.workers, scheduler=a.scheduler, batch=a.batch,
                    progress=None if not a.quiet else False)
    rows = res["rows"]
    doc = {"points": len(rows), "computed": res["computed"], "results": f"{a.out}/results.csv"}
    mask = None
    if a.where:
        mask = where(rows, a.where)
        doc["where"] = {"expression": a.where, "satisfied": int(mask.sum()),
                        "bounds": region(rows, mask, list(spec["axes"])),
                        "points": [r["point"] for r, m in zip(rows, mask) if m]}
    if a.plot:
        doc["maps"] = heat_maps(spec, rows, a.out, a.plot, mask)
    with open(f"{a.out}/summary.json", "w") as f:
        json.dump(doc, f, indent=1)
    if a.json:
        return doc
    lines = [f"{len(rows)} points in {a.out}/results.csv ({res['computed']} computed now)"]
    if a.where:
        w = doc["where"]
        lines.append(f"where {a.where}: {w['satisfied']} of {len(rows)} points")
        for v, b in w["bounds"].items():
            lines.append(f"  {v}: " + ("none" if b is None else f"{b[0]:g} .. {b[1]:g}"))
    lines += [f"map: {m}" for m in doc.get("maps", [])]
    return "\n".join(lines)


def reach(scheduler: str, timeout: float = 10.0) -> None:
    """ValueError unless a Dask scheduler answers at ``scheduler``."""
    from distributed import Client
    try:
        with _quiet_distributed():
            Client(scheduler, timeout=f"{timeout}s").close()
    except (OSError, TimeoutError) as e:
        raise ValueError(f"--scheduler {scheduler}: no Dask scheduler answers there ({type(e).__name__})") from None


def _execute(batches, spec, workers, scheduler):
    """Yield the rows of each batch as it finishes: in this process
    (``workers=0``), on a local cluster, or on ``scheduler``."""
    if not batches:
        return
    if workers == 0 and scheduler is None:
        for b in batches:
            yield evaluate_batch(b, spec)
        return
    import dask
    from distributed import Client, LocalCluster, as_completed
    # one BLAS thread per worker; their teardown (a heartbeat to a scheduler
    # already gone) logged as tracebacks is not ours to show
    one_thread = {"OMP_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                  "DASK_LOGGING__DISTRIBUTED": "critical"}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": one_thread}):
        if scheduler is not None:
            client, cluster = Client(scheduler, timeout="30s"), None
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, host="127.0.0.1")
            client = Client(cluster)
        try:
            futures = client.map(evaluate_batch, batches, spec=spec, pure=False)
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            with _quiet_distributed():       # its teardown logs closed comms as tracebacks: not ours to show
                client.close()
                if cluster is not None:
                    cluster.close()


class _quiet_distributed:
    """distributed's loggers at CRITICAL for the block, then as they were."""

    def __enter__(self):
        import logging
        self.loggers = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
        self.levels = [lg.level for lg in self.loggers]
        for lg in self.loggers:
            lg.setLevel(logging.CRITICAL)

    def __exit__(self, *exc):
        for lg, lv in zip(self.loggers, self.levels):
            lg.setLevel(lv)
        return False


# --------------------------------------------------------------- selection
_ALLOWED = (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub, ast.UAdd,
            ast.Compare, ast.Lt, ast.LtE, ast.Gt, ast.GtE, ast.Eq, ast.NotEq, ast.BinOp, ast.Add,
            ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.Name, ast.Load, ast.Constant)


def where(rows: list[dict], expr: str) -> np.ndarray:
    """Boolean mask of the rows satisfying ``expr`` ("eta_1 > 0.1 and
    settling_time < 0.3"): comparisons, and/or/not, arithmetic, column
    names and numbers only.  A missing value (an empty cell) satisfies no
    comparison."""
    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError as e:
        raise ValueError(f"--where {expr!r}: {e.msg}") from None
    names = set(rows[0]) if rows else set()
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED):
            raise ValueError(f"--where {expr!r}: {type(node).__name__} is not allowed")
        if isinstance(node, ast.Name) and node.id not in names:
            raise ValueError(f"--where {expr!r}: no column {node.id!r} (columns: {sorted(names)})")
    cols = {n: np.array([np.nan if r[n] is None else r[n] for r in rows], float) for n in names}

    def ev(node):
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            return float(node.value)
        if isinstance(node, ast.Name):
            return cols[node.id]
        if isinstance(node, ast.BoolOp):
            vals = [np.asarray(ev(v), bool) for v in node.values]
            out = vals[0]
            for v in vals[1:]:
                out = out & v if isinstance(node.op, ast.And) else out | v
            return out
        if isinstance(node, ast.UnaryOp):
            v = ev(node.operand)
            if isinstance(node.op, ast.Not):
                return ~np.asarray(v, bool)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp):
            a, b = ev(node.left), ev(node.right)
            op = type(node.op)
            with np.errstate(all="ignore"):
                return {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
                        ast.Div: np.divide, ast.Pow: np.power}[op](a, b)
        if isinstance(node, ast.Compare):
            out, left = np.ones(len(rows), bool), ev(node.left)
            for op, right in zip(node.ops, node.comparators):
                r = ev(right)
                f = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater, ast.GtE: np.greater_equal,
                     ast.Eq: np.equal, ast.NotEq: np.not_equal}[type(op)]
                with np.errstate(invalid="ignore"):
                    out &= f(left, r)
                left = r
            return out
        raise ValueError(f"--where {expr!r}: cannot evaluate {ast.dump(node)}")
    mask = np.asarray(ev(tree), bool)
    return np.broadcast_to(mask, (len(rows),)).copy()


def region(rows: list[dict], mask: np.ndarray, variables) -> dict:
    """Bounds per variable of the rows in ``mask`` (None when empty)."""
    sel = [r for r, m in zip(rows, mask) if m]
    return {v: ([min(r[v] for r in sel), max(r[v] for r in sel)] if sel else None) for v in variables}


def check_request(spec: dict, where_expr: str | None, plot_cols) -> None:
    """ValueError for a --where or --plot that the sweep's columns cannot
    answer, before anything is computed or written."""
    blank = [{c: 0.0 for c in columns(spec)}]
    if where_expr:
        where(blank, where_expr)
    unknown = [c for c in plot_cols or () if c not in blank[0]]
    if unknown:
        raise ValueError(f"--plot: no column {unknown[0]!r} (columns: {sorted(blank[0])})")
    if plot_cols:
        _map_axes(spec)


def _map_axes(spec: dict) -> list:
    names = [n for n in spec["axes"] if parse_axis(spec["axes"][n]).size > 1]
    if spec["samples"] > 0 or len(names) != 2:
        raise ValueError("heat maps need a grid over exactly two variables (give the others one value)")
    return names


def heat_maps(spec: dict, rows: list[dict], out_dir: str, cols, mask=None) -> list:
    """One map per column over the first two swept variables (grids only);
    with ``mask``, the points that satisfy --where are outlined."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = _map_axes(spec)
    xs, ys = parse_axis(spec["axes"][names[0]]), parse_axis(spec["axes"][names[1]])
    by_point = {r["point"]: (r, m) for r, m in zip(rows, mask if mask is not None else [False] * len(rows))}
    files = []
    for col in cols:
        Z = np.full((len(ys), len(xs)), np.nan)
        M = np.zeros_like(Z, bool)
        for pt in points(spec):
            r, m = by_point.get(pt["point"], (None, False))
            if r is None or r.get(col) is None:
                continue
            i, j = int(np.argmin(abs(xs - pt[names[0]]))), int(np.argmin(abs(ys - pt[names[1]])))
            Z[j, i], M[j, i] = r[col], m
        fig, ax = plt.subplots(figsize=(6, 4.5))
        im = ax.pcolormesh(xs, ys, Z, shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax, label=col)
        if mask is not None and M.any():
            jj, ii = np.nonzero(M)
            ax.plot(xs[ii], ys[jj], "o", ms=9, mfc="none", mec="white", mew=2, label="--where")
            ax.legend(loc="upper left", fontsize=8)
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        if spec["axes"][names[0]].endswith(":log"):
            ax.set_xscale("log")
        if spec["axes"][names[1]].endswith(":log"):
            ax.set_yscale("log")
        ax.set_title(col + ("  (circled: the --where region)" if mask is not None else ""))
        fig.tight_layout()
        path = os.path.join(out_dir, f"map_{col}.png")
        fig.savefig(path, dpi=100)
        plt.close(fig)
        files.append(path)
    return files
