"""Bearing identification from a recorded run (`fracdamp identify RUN.mcap`).

Fits each bearing's k, c and α from what the run records as acting on the
plant (the ``applied_inputs`` channel: every force and base displacement
with the step it acted from) and the recorded ``end_displacement``, and
nothing the plant computed internally.  The model is the plant as it
stepped (:mod:`fracdamp_ros.core.stepped`: its Δt, substeps and held
inputs), so a run recorded at a coarse step is not biased by the
discretisation, and it is started from rest at step 0.

Stages:

1. a start: one set (k, c, α) on a grid against the run's empirical FRF
   (Y/U of the whole record; cheap and global), then the run's own residual
   through a coarse model (4 internal steps) from the best grid points and,
   per bearing, from each of those pulled apart (stiffer, more damped left
   or right);
2. the fit: the model's end displacement, driven by the recorded inputs
   from rest, against the recorded one, least squares on the DFT bins of
   the residual inside the excited band (out-of-band noise does not
   enter), with the model's analytic derivatives; the confidence intervals
   (95 %) come from the Jacobian there, with the residual variance as the
   noise variance (white in frequency).

One set or per bearing: without ``symmetric`` the tool looks at the
conditioning of the per-bearing problem at the one-set estimate; when a
left/right pair is confounded (|correlation| > CONFOUNDED, or the scaled
Jacobian's condition number > MAX_CONDITION: a rig that cannot tell its
bearings apart) it fits one set and says why, unless ``per_bearing``
forces the per-bearing fit.  A run whose bearings changed while it ran is
refused (its /parameter_events say so).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import json
import math
import sys
import time

import numpy as np
from scipy import fft as sfft
from scipy.optimize import least_squares

from ..core.shaft import Shaft
from ..core.stepped import SteppedResponse

QUANTITIES = ("k", "c", "alpha")
# bounds of the fitted quantities (k, c on a log scale)
BOUNDS = {"k": (1.0, 1e12), "c": (1e-3, 1e9), "alpha": (1e-3, 1.0)}
CONFOUNDED = 0.99          # |correlation| of a left/right pair above which one set is fitted
COARSE_SUBSTEPS = 4       # the model of the start's search (Problem.coarse)
MAX_CONDITION = 1e8        # or a condition number of the (column-scaled) per-bearing Jacobian above this
Z95 = 1.959963984540054


@dataclass
class RunData:
    """What identification uses of a run: the shaft (no bearings needed),
    the plant's step, the inputs per step and the recorded output."""

    shaft: Shaft
    sides: list                 # bearing names in bearing (node) order
    dt: float
    substeps: int
    channels: list              # ("dof", i) or ("base", j), one per row of u
    labels: list                # readable names of the channels
    u: np.ndarray               # (channels, n_steps): the value acting over [t_m, t_m+1)
    steps: np.ndarray           # steps of the recorded outputs
    y: np.ndarray               # recorded end displacement at those steps (m)
    run_parameters: dict = field(default_factory=dict)   # the run's own bearings, for comparison only
    out_dof: int | None = None  # the recorded DOF (None: the end displacement)

    @property
    def n_steps(self) -> int:
        return int(self.steps.max()) + 1


def load_run(path: str) -> RunData:
    """The inputs that acted and the recorded end displacement of a run."""
    from ..params import DEFAULT_MODEL, MODELS, defaults, layout, plant_config
    from .reader import open_run
    run = open_run(path)
    if run.gap_text():
        raise ValueError(f"{path}: {run.gap_text()}: the fit needs every input and output from the start")
    model = run.params.get("model", DEFAULT_MODEL)
    if not MODELS[model].identify:
        fits = [name for name in MODELS if MODELS[name].identify]
        raise ValueError(f"{path}: identification needs a run of {' or '.join(fits)} (model = {model})")
    params = {**defaults(**layout(run.params)), **run.params}
    cfg = plant_config(params)
    if params.get("seismic.start_on_launch"):
        raise ValueError(f"{path}: the run starts from a static deflection, not from rest")
    dt = cfg.dt
    substeps = cfg.stepped_substeps
    shaft = Shaft(cfg.geometry, bearings=list(cfg.bearings))
    sides = list(cfg.bearing_names)          # left to right: the plant's bearing order
    records, ts, ys, t0 = [], [], [], None
    changed = []
    for name, t_log, msg in run.messages(["applied_inputs", "end_displacement", "/parameter_events"]):
        if name == "/parameter_events":
            changed += [(t_log, p.name) for p in msg.changed_parameters
                        if p.name.startswith(("bearing_", "time_step", "substeps", "shaft."))]
        elif name == "applied_inputs":
            for rec in json.loads(msg.data):
                if t0 is None:
                    t0 = rec["t"] - rec["step"] * dt
                if not rec["superseded"]:
                    records.append(rec)
        else:
            ts.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
            ys.append(msg.point.y)
    if changed:
        raise ValueError(f"{path}: {changed[0][1]} was changed during the run (log time {changed[0][0]:.3f} s): "
                         f"identify fits bearings that stay as they are over the whole run")
    if not records:
        raise ValueError(f"{path}: no applied_inputs records: nothing to identify from "
                         f"(a run of a plant from before applied_inputs, or one that was never driven)")
    if len(ys) < 64:
        raise ValueError(f"{path}: only {len(ys)} end_displacement samples")
    steps = np.rint((np.asarray(ts) - t0) / dt).astype(int)
    keep = steps >= 0
    steps, y = steps[keep], np.asarray(ys)[keep]
    order = np.argsort(steps, kind="stable")
    steps, y = steps[order], y[order]
    n = int(steps.max()) + 1
    # the inputs as they acted: each key held from its step until the next record of that key
    series = {}
    for rec in sorted(records, key=lambda r: r["step"]):       # stable: arrival order within a step
        key = tuple(rec["key"])
        if key[0] == "force":
            node = int(key[1])
            parts = [(("dof", shaft.node_dof(node)), f"force at node {node}", rec["value"][0]),
                     (("dof", shaft.node_dof(node, True)), f"moment at node {node}", rec["value"][1])]
        elif key[0] == "joints":                  # joint_commands: efforts on the state's coordinates
            parts = [(("dof", int(j)), f"effort on dof {int(j)}", v) for j, v in zip(key[1], rec["value"])]
        elif key[0] == "base_at":                 # base_excitation_joints: some bearings
            parts = [(("base", int(j)), f"base under the {sides[int(j)]} bearing", v)
                     for j, v in zip(key[1], rec["value"])]
        else:
            parts = [(("base", j), f"base under the {side} bearing", rec["value"][j])
                     for j, side in enumerate(sides)]
        for ch, label, v in parts:
            series.setdefault(ch, (label, []))[1].append((rec["step"], float(v)))
    channels, labels, rows = [], [], []
    for ch, (label, changes) in series.items():
        if not any(v != 0.0 for _s, v in changes):
            continue
        row = np.zeros(n)
        for s, v in changes:
            if s < n:
                row[s:] = v
        channels.append(ch)
        labels.append(label)
        rows.append(row)
    if not rows:
        raise ValueError(f"{path}: every recorded input is zero")
    recorded = {side: {"k": b.k, "c": b.c, "alpha": b.alpha} for side, (_n, b) in zip(sides, cfg.bearings)}
    return RunData(shaft, sides, dt, substeps, channels, labels, np.array(rows), steps, y, recorded)


def _excited_band(u: np.ndarray, dt: float, fmax: float) -> tuple[float, float]:
    """Where the input carries its power: the 0.5 % and 99.5 % points of the
    cumulative spectrum of the strongest channel (DC excluded), capped at fmax."""
    row = u[np.argmax(np.sum(u**2, axis=1))]
    P = np.abs(np.fft.rfft(row - row.mean())) ** 2
    f = np.fft.rfftfreq(row.size, dt)
    cum = np.cumsum(P[1:]) / max(P[1:].sum(), 1e-300)
    lo = f[1:][np.searchsorted(cum, 0.005)]
    hi = f[1:][min(np.searchsorted(cum, 0.995), cum.size - 1)]
    return float(lo), float(min(hi, fmax))


class Problem:
    """The least-squares problem of one run: the parameter vector θ
    (ln k, ln c, α per fitted bearing, shared by all bearings for one set),
    the model and the residual."""

    def __init__(self, data: RunData, band=None, substeps: int | None = None):
        self.data = d = data
        self.substeps = d.substeps if substeps is None else int(substeps)
        if d.steps.size > 1:
            gaps = np.diff(d.steps)
            self.stride = int(np.median(gaps))
            self.uniform = bool(np.all(gaps == self.stride))
        else:
            self.stride, self.uniform = 1, False
        fs_out = 1.0 / (self.stride * d.dt)
        self.band = tuple(band) if band is not None else _excited_band(d.u, d.dt, 0.45 * fs_out)
        n = d.n_steps
        n_fft = sfft.next_fast_len(int(1.25 * n) + 16, real=True)
        self.out_dof = d.shaft.end_dof if d.out_dof is None else d.out_dof
        self.model = SteppedResponse(d.shaft.M, d.shaft.K_shaft, d.shaft.bearing_dofs, d.dt, self.substeps,
                                     self.out_dof, d.channels, n_fft)
        self.U = self.model.spectra(d.u)
        self.n = n
        if self.uniform:
            f = np.fft.rfftfreq(d.y.size, self.stride * d.dt)
            self.bins = np.flatnonzero((f >= self.band[0]) & (f <= self.band[1]))
        self.scale = float(np.sqrt(np.mean(self._project(d.y) ** 2)))

    def _project(self, e):
        """The part of a series of output samples (the last axis) that enters
        the fit: its DFT bins inside the band (real and imaginary parts), or
        all of it when the samples are not evenly spaced."""
        if not self.uniform:
            return e
        E = np.fft.rfft(e, axis=-1)[..., self.bins] * math.sqrt(2.0 / e.shape[-1])
        return np.concatenate((E.real, E.imag), axis=-1)

    def coarse(self) -> "Problem":
        """The same problem through a model of COARSE_SUBSTEPS internal steps:
        ~8× cheaper, the same landscape to a few 0.1 %, for the search of a start."""
        return Problem(self.data, self.band, substeps=min(COARSE_SUBSTEPS, self.data.substeps))

    def frf_model(self, f_hz, row: int) -> SteppedResponse:
        """The stepped model of input ``row`` at real frequencies (the FRF, no FFT)."""
        d = self.data
        return SteppedResponse(d.shaft.M, d.shaft.K_shaft, d.shaft.bearing_dofs, d.dt, d.substeps,
                               self.out_dof, [d.channels[row]], n_fft=None, omega=2 * np.pi * np.asarray(f_hz))

    def output(self, bearings) -> np.ndarray:
        """The model's end displacement at the recorded steps for bearings ((k, c, α) per bearing)."""
        k, c, a = (np.array(q) for q in zip(*bearings))
        return self.model.response(k, c, a, self.U, self.n)[self.data.steps]

    def residual(self, bearings) -> np.ndarray:
        return self._project(self.data.y - self.output(bearings)) / self.scale

    def jacobian(self, par: "Parametrisation", theta) -> np.ndarray:
        """∂residual/∂θ from the model's analytic derivatives."""
        bearings, vals = par.bearings(theta)
        k, c, a = (np.array(q) for q in zip(*bearings))
        _y, dy = self.model.response(k, c, a, self.U, self.n, derivatives=True)
        dr = -self._project(dy[:, self.data.steps]) / self.scale          # (3B, m)
        J = np.zeros((dr.shape[1], len(par.free)))
        for col, (g, q) in enumerate(par.free):
            qi = QUANTITIES.index(q)
            for j, side in enumerate(par.sides):
                if g == ("all",) or g == (side,):
                    J[:, col] += dr[3 * j + qi] * (vals[side][q] if q != "alpha" else 1.0)
        return J


class Parametrisation:
    """θ ↔ bearings: which (bearing, quantity) pairs are free, shared
    (one set) or fixed."""

    def __init__(self, sides, one_set: bool, fixed: dict):
        self.sides, self.one_set, self.fixed = list(sides), one_set, dict(fixed)
        self.start = None       # values of what θ leaves out (set by the fit that uses it)
        groups = [("all",)] if one_set else [(s,) for s in sides]
        self.free = [(g, q) for g in groups for q in QUANTITIES if not self._fixed_value(g, q)]
        if not self.free:
            raise ValueError("every parameter is fixed: nothing to fit")

    def _fixed_value(self, group, q):
        sides = self.sides if group == ("all",) else group
        vals = [self.fixed.get(f"{s}.{q}", self.fixed.get(q)) for s in sides]
        return vals[0] if vals[0] is not None and all(v == vals[0] for v in vals) else None

    @staticmethod
    def to_theta(q, v):
        return math.log(v) if q != "alpha" else v

    @staticmethod
    def from_theta(q, x):
        return math.exp(x) if q != "alpha" else x

    def bounds(self):
        lo = [self.to_theta(q, BOUNDS[q][0]) for _g, q in self.free]
        hi = [self.to_theta(q, BOUNDS[q][1]) for _g, q in self.free]
        return lo, hi

    def bearings(self, theta, start=None):
        """(k, c, α) per side from θ (fixed values and ``start`` for the rest)."""
        start = start or self.start
        vals = {s: dict(start[s]) if start else {} for s in self.sides}
        for s in self.sides:
            for q in QUANTITIES:
                fixed = self.fixed.get(f"{s}.{q}", self.fixed.get(q))
                if fixed is not None:
                    vals[s][q] = fixed
        for (g, q), x in zip(self.free, theta):
            for s in (self.sides if g == ("all",) else g):
                vals[s][q] = self.from_theta(q, x)
        return [tuple(vals[s][q] for q in QUANTITIES) for s in self.sides], vals

    def theta(self, vals):
        return np.array([self.to_theta(q, vals[self.sides[0] if g == ("all",) else g[0]][q])
                         for g, q in self.free])

    def names(self):
        return [f"{q}" if g == ("all",) else f"{q}_{g[0]}" for g, q in self.free]


def _empirical_frf(problem: Problem, points: int):
    """(input row, f, H) of the strongest input: the empirical transfer Y/U
    of the whole record (a run from rest: Y = H U but for the response still
    ringing at its end), averaged over ±2 bins, at ``points`` frequencies
    spaced logarithmically over the band."""
    d = problem.data
    row = int(np.argmax(np.sum(d.u**2, axis=1)))
    if problem.uniform:      # on the output's grid: every stride-th step (the input sampled there)
        y, u = d.y, d.u[row][np.minimum(d.steps, d.u.shape[1] - 1)]
    else:                    # gaps: zero-filled, only a start
        y, u = np.zeros(d.n_steps), d.u[row][:d.n_steps]
        y[d.steps] = d.y
    U, Y = np.fft.rfft(u), np.fft.rfft(y)
    f_all = np.fft.rfftfreq(y.size, (problem.stride if problem.uniform else 1) * d.dt)
    inband = np.flatnonzero((f_all >= problem.band[0]) & (f_all <= problem.band[1]))
    pick = inband[np.unique(np.geomspace(1, inband.size, points).astype(int) - 1)]
    YU, UU = np.cumsum(Y * U.conj()), np.cumsum(np.abs(U) ** 2)
    lo_i, hi_i = np.clip(pick - 2, 1, None), np.clip(pick + 2, None, f_all.size - 1)
    return row, f_all[pick], (YU[hi_i] - YU[lo_i - 1]) / (UU[hi_i] - UU[lo_i - 1])


def _start(problem: Problem, fixed: dict, per_bearing: bool) -> tuple[dict, dict | None]:
    """First estimates: one set on a grid against the run's empirical FRF
    (cheap and global: ~120 frequencies), then the run's own residual
    through a coarse model (:meth:`Problem.coarse`) from the best grid
    points, and, if asked, each bearing from each of those pulled apart
    (a stiffer, more damped left or right: the one set of unequal bearings
    is an average that may lie between basins).  The empirical FRF is only a
    guide: where the input is weak or the run ends ringing it is off."""
    row, f, H1 = _empirical_frf(problem, 120)
    model = problem.frf_model(f, row)
    one = Parametrisation(problem.data.sides, True, fixed)
    one.start = _nominal(one.sides)

    def frf_residual(theta):
        k, c, a = (np.array(q) for q in zip(*one.bearings(theta)[0]))
        r = np.log(model.transfer(k, c, a)[0] / H1)
        return np.concatenate((r.real, r.imag))

    grids = {"k": np.log(np.logspace(2, 9, 15)), "c": np.log(np.logspace(-1, 6, 15)),
             "alpha": np.array([0.1, 0.3, 0.5, 0.7, 0.9])}
    mesh = np.array(np.meshgrid(*[grids[q] for _g, q in one.free], indexing="ij")).reshape(len(one.free), -1).T
    names = [q for _g, q in one.free]
    costs = np.empty(len(mesh))
    # α by α: the model keeps the operators of the last few α (SteppedResponse._operators)
    order = np.argsort(mesh[:, names.index("alpha")], kind="stable") if "alpha" in names else range(len(mesh))
    for i in order:
        costs[i] = np.sum(frf_residual(mesh[i]) ** 2)
    # the best grid point of each α (a small α makes the damper a spring that fits a
    # magnitude well: the overall best points all lie there), else the best three
    if "alpha" in names:
        col = mesh[:, names.index("alpha")]
        picks = [np.flatnonzero(col == a)[np.argmin(costs[col == a])] for a in np.unique(col)]
    else:
        picks = list(np.argsort(costs)[:3])
    coarse = problem.coarse()
    ones = sorted((_fit(coarse, one, one.bearings(mesh[i])[1], rough=True) for i in picks),
                  key=lambda r: r[0].cost)
    one_vals = ones[0][1]
    if not per_bearing:
        return one_vals, None
    per = Parametrisation(problem.data.sides, False, fixed)
    starts = []
    for _res, vals in ones:
        per.start = vals
        base = per.theta(vals)
        starts.append(base)
        for sign in (1, -1):
            for q, step in (("k", 0.7), ("c", 1.0), ("alpha", 0.15)):
                th = base.copy()
                for i, (g, qq) in enumerate(per.free):
                    if qq == q:
                        th[i] += step * (sign if g == (per.sides[0],) else -sign)
                starts.append(th)
    lo, hi = per.bounds()
    cost = [np.sum(coarse.residual(per.bearings(np.clip(th, lo, hi), start=one_vals)[0]) ** 2) for th in starts]
    best = [per.bearings(np.clip(starts[i], lo, hi), start=one_vals)[1] for i in np.argsort(cost)[:3]]
    return one_vals, min((_fit(coarse, per, v, rough=True) for v in best), key=lambda r: r[0].cost)[1]


def _nominal(sides):
    return {s: {"k": 1e4, "c": 10.0, "alpha": 0.5} for s in sides}


def _fit(problem: Problem, par: Parametrisation, start: dict, rough: bool = False):
    """The fit (time domain, analytic Jacobian) from ``start``; ``rough``:
    loose tolerances (a start for another fit)."""
    lo, hi = par.bounds()
    theta0 = np.clip(par.theta(start), np.array(lo) + 1e-9, np.array(hi) - 1e-9)
    par.start = start

    seen = {"n": 0, "at": time.monotonic()}

    def fun(theta):
        r = problem.residual(par.bearings(theta)[0])
        seen["n"] += 1
        if time.monotonic() - seen["at"] >= 2.0:          # a line of progress every 2 s, on stderr
            seen["at"] = time.monotonic()
            print(f"identify: {'start search' if rough else 'fit'}, {seen['n']} model evaluations, "
                  f"cost {0.5 * float(r @ r):.4g}", file=sys.stderr, flush=True)
        return r

    res = least_squares(fun, theta0, jac=lambda th: problem.jacobian(par, th), bounds=(lo, hi),
                        x_scale="jac", **(dict(xtol=1e-4, ftol=1e-5, gtol=1e-8, max_nfev=30) if rough else
                                          dict(xtol=1e-9, ftol=1e-11, gtol=1e-11, max_nfev=100)))
    return res, par.bearings(res.x, start=start)[1]


def _correlation(cov):
    sd = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    return sd, cov / np.outer(sd, sd)


def _covariance(res):
    """Of the fitted θ: the residual variance times (JᵀJ)⁻¹, its standard
    deviations and correlations."""
    J = res.jac
    m, p = J.shape
    cov = 2 * res.cost / max(m - p, 1) * np.linalg.pinv(J.T @ J)
    return (cov, *_correlation(cov))


def _conditioning(problem: Problem, per: "Parametrisation", vals: dict) -> dict:
    """How well a per-bearing fit is posed at ``vals``: the correlation of
    each pair of bearings and the condition number of the column-scaled
    Jacobian."""
    per.start = vals
    J = problem.jacobian(per, per.theta(vals))
    _sd, corr = _correlation(np.linalg.pinv(J.T @ J))
    names, sides = per.names(), per.sides
    pairs = {}
    for q in QUANTITIES:                      # every pair of bearings, per quantity
        free = [s for s in sides if f"{q}_{s}" in names]
        for i, a in enumerate(free):
            for b in free[i + 1:]:
                pairs[f"{q}_{a},{q}_{b}"] = float(corr[names.index(f"{q}_{a}"), names.index(f"{q}_{b}")])
    return {"pair_correlation": pairs, "condition_number": float(np.linalg.cond(J / np.linalg.norm(J, axis=0)))}


def identify(data: RunData, *, symmetric: bool | None = None, per_bearing: bool = False,
             fixed: dict | None = None, band=None) -> dict:
    """Fit the bearings of a run.  ``symmetric`` True: one set; False/None:
    per bearing when the problem is conditioned for it (see the module
    doc), or always with ``per_bearing``.  ``fixed``: {"k": v} for every
    bearing or {"left.k": v} for one."""
    t_start = time.perf_counter()
    fixed = dict(fixed or {})
    for name, v in fixed.items():
        q = name.split(".")[-1]
        side = name.split(".")[0] if "." in name else None
        if q not in QUANTITIES or (side is not None and side not in data.sides):
            raise ValueError(f"--fix {name}: expected one of {QUANTITIES}, optionally as <side>.<q> "
                             f"with a side in {data.sides}")
        if not BOUNDS[q][0] <= v <= BOUNDS[q][1]:
            raise ValueError(f"--fix {name}={v:g} is outside [{BOUNDS[q][0]:g}, {BOUNDS[q][1]:g}]")
    problem = Problem(data, band)
    one = Parametrisation(data.sides, True, fixed)
    split = not symmetric and len(data.sides) > 1
    one_vals, per_vals = _start(problem, fixed, split)
    chosen, note = one, None
    conditioning = {}
    if not split:
        res, vals = _fit(problem, one, one_vals)
    else:
        per = Parametrisation(data.sides, False, fixed)
        # posed at the one set: where the bearings are alike (the question asked), and where
        # a symmetric rig shows its degeneracy
        conditioning = _conditioning(problem, per, one_vals)
        pairs = conditioning["pair_correlation"]
        worst = max(pairs.items(), key=lambda kv: abs(kv[1])) if pairs else None
        confounded = (worst is not None and abs(worst[1]) > CONFOUNDED) or \
            conditioning["condition_number"] > MAX_CONDITION
        why = (f"corr({worst[0]}) = {worst[1]:+.4f}, " if worst else "") + \
            f"condition number {conditioning['condition_number']:.3g}"
        if confounded and not per_bearing:
            res, vals = _fit(problem, one, one_vals)
            note = (f"the bearings cannot be told apart in this run ({why}); fitted one set for every "
                    f"bearing (--per-bearing fits each side anyway)")
        else:
            res, vals = _fit(problem, per, per_vals)
            chosen = per
            if confounded:
                note = f"per-bearing fit forced although the bearings are confounded ({why})"
    cov, sd, corr = _covariance(res)
    names = chosen.names()
    ci = {s: {} for s in data.sides}
    for (g, q), x, s_ in zip(chosen.free, res.x, sd):
        lo_, hi_ = x - Z95 * s_, x + Z95 * s_
        for s in (data.sides if g == ("all",) else g):
            ci[s][q] = [chosen.from_theta(q, lo_), chosen.from_theta(q, hi_)]
    y_fit = problem.output(chosen.bearings(res.x, start=vals)[0])
    r = problem._project(data.y - y_fit)
    out = {
        "bearings": {s: {"k": vals[s]["k"], "c": vals[s]["c"], "alpha": vals[s]["alpha"], "ci": ci[s]}
                     for s in data.sides},
        "fit": "one set" if chosen.one_set else "per bearing",
        "symmetric": chosen.one_set,
        "fixed": fixed,
        "note": note,
        "conditioning": conditioning,
        "correlation": {"names": names, "matrix": np.round(corr, 6).tolist()},
        "residual": float(np.sqrt(np.sum(r**2) / max(np.sum(problem._project(data.y) ** 2), 1e-300))),
        "band_hz": list(problem.band),
        "samples": int(data.y.size),
        "inputs": data.labels,
        "dt": data.dt,
        "substeps": data.substeps,
        "evaluations": int(res.nfev),
        "seconds": time.perf_counter() - t_start,
        "run_parameters": data.run_parameters,
    }
    out["_fit_output"] = y_fit
    out["_problem"] = problem
    return out


def _digits(v, lo, hi):
    """Significant digits that show the interval's width beside the value."""
    width = abs(hi - lo) / max(abs(v), 1e-300)
    return int(min(12, max(3, 2 - math.floor(math.log10(width)) if width > 0 else 12)))


def summary_text(res: dict) -> str:
    lines = [f"identified ({res['fit']}) in {res['seconds']:.1f} s from {res['samples']} samples, "
             f"band {res['band_hz'][0]:.2f}-{res['band_hz'][1]:.1f} Hz, relative residual {res['residual']:.2e}"]
    for side, b in res["bearings"].items():
        parts = []
        for q, unit in (("k", " N/m"), ("c", " N s^a/m"), ("alpha", "")):
            ci = b["ci"].get(q)
            if ci is None:
                parts.append(f"{q} = {b[q]:.6g}{unit} (fixed)")
            else:
                n = _digits(b[q], *ci)
                parts.append(f"{q} = {b[q]:.{n}g}{unit} [{ci[0]:.{n}g}, {ci[1]:.{n}g}]")
        lines.append(f"  {side:>5}: " + "; ".join(parts))
    lines.append("  (95 % intervals)")
    if res["note"]:
        lines.append("  note: " + res["note"])
    return "\n".join(lines)


def plot_fit(res: dict, data: RunData, path: str) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = data.steps * data.dt
    y_fit = res["_fit_output"]
    fig, ax = plt.subplots(2, 1, figsize=(9, 7))
    ax[0].plot(t, 1e6 * data.y, lw=0.6, label="recorded")
    ax[0].plot(t, 1e6 * y_fit, lw=0.6, ls="--", label="fitted model")
    ax[0].plot(t, 1e6 * (data.y - y_fit), lw=0.6, label="difference")
    ax[0].set_xlabel("time (s)")
    ax[0].set_ylabel("end displacement (µm)")
    ax[0].legend(loc="upper left")
    prob = res["_problem"]
    if prob.uniform:       # what the fit compares: the DFT of the recorded and fitted outputs in the band
        f = np.fft.rfftfreq(data.y.size, prob.stride * data.dt)
        sel = (f >= prob.band[0]) & (f <= prob.band[1])
        for series, label, style in ((data.y, "recorded", "-"), (y_fit, "fitted model", "--"),
                                     (data.y - y_fit, "difference", "-")):
            ax[1].loglog(f[sel], np.abs(np.fft.rfft(series))[sel] * data.dt, lw=0.6, ls=style, label=label)
        ax[1].set_xlabel("frequency (Hz)")
        ax[1].set_ylabel("|DFT| of end displacement (m s)")
        ax[1].legend(loc="lower left")
    title = "; ".join(f"{s}: k={b['k']:.4g}, c={b['c']:.4g}, α={b['alpha']:.3f}"
                      for s, b in res["bearings"].items())
    fig.suptitle(f"fracdamp identify ({res['fit']}): {title}", fontsize=9)
    for a in ax:
        a.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def public(res: dict) -> dict:
    """The JSON form (no arrays or objects)."""
    return {k: v for k, v in res.items() if not k.startswith("_")}
