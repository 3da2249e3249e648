"""The spinning rotor in time: unbalance at constant speed and through
run-ups, with the bearings' fractional dampers (docs/model.md, "The rotor
in time").

The equation of motion (ROSS's, with fractional bearings):

    M q̈ + (C_x + Ω G) q̇ + (K + K_x + Ω̇ K_sdt) q + Σ_b c D^α (x_b, y_b) = F_unb + F,

C_x, K_x the bearings' viscous cross-coupling and cross stiffness, the
direct springs and fractional dampers of each bearing supports on its x
and y (``NewmarkGL`` supports: bounded SOE history, substeps), and the
unbalance force of a mass m e at phase ψ

    F_x + i F_y = m e (Ω² − i Ω̇) e^{i(φ + ψ)},   φ(t) = ∫ Ω dt.

**Constant speed.** The unbalance is a rotating phasor carried in the
integrator's affine state (``NewmarkGL(phasor=...)``): it turns by Ω h at
every internal step h = Δt/substeps, so the force is evaluated inside every
substep (held over a 1 ms step at 300 rad/s it would err by Ω Δt / 2 = 15 %),
and a step costs one affine map, as the planar shaft's.

**Speed profiles** (run-up, coast-down: Ω(t) piecewise linear).  The step
map depends on Ω through Ω G.  It is built per *speed band* (the speed
rounded to a multiple of ``band`` rad/s; the newest maps kept, so a
coast-down through the same speeds reuses the run-up's), and within a step
the difference from the band's speed and the Ω̇ term act as a force held
over the step, from the state extrapolated to the step's middle:

    F_corr = −(Ω − Ω_b) G (q̇_n + ½Δt q̈_n) − Ω̇ K_sdt (q_n + ½Δt q̇_n),

with the phasor set at every step start so that its phase is the
profile's, (Ω² − i Ω̇) e^{iφ}, at the step's middle (it turns at Ω_b
within the step: the rate error then cancels to second order).  Measured:
20 rad/s bands within 1.1e-4 of the orbit of 1 rad/s ones (docs/model.md).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ...core.newmark import NewmarkGL, SOEPropagator, StepRecord
from .physics import Rotor

# Internal steps per output step of the rotor.  The GL damper term is first
# order in the internal step, and a rotor's bearings work at the running
# speed: at 200 rad/s with c ω^α as large as k (α = 0.7) the steady orbit
# errs by 1.7e-3 of its amplitude at 32, 8.9e-4 at 64, 4.7e-4 at 128 (first
# order, measured); with the bounded history they cost nothing per step,
# only log2(substeps) compositions when a step map is built.
ROTOR_SUBSTEPS = 128


class SpeedProfile:
    """Ω(t) through the points (t_i, Ω_i) (s, rad/s), linear between them
    and constant beyond the ends; φ(t) = ∫₀ᵗ Ω dt exactly."""

    def __init__(self, points):
        pts = sorted((float(t), float(w)) for t, w in points)
        if not pts:
            raise ValueError("a speed profile needs at least one point")
        ts = [t for t, _ in pts]
        if len(set(ts)) != len(ts):
            raise ValueError("two points of a speed profile at one time")
        if not all(math.isfinite(t) and math.isfinite(w) for t, w in pts):
            raise ValueError("speed profile points must be finite")
        self.t = np.array(ts)
        self.w = np.array([w for _, w in pts])
        # φ at each point: trapezoids (exact for a linear Ω)
        self._phi = np.concatenate(([0.0], np.cumsum(np.diff(self.t) * 0.5 * (self.w[1:] + self.w[:-1]))))

    @classmethod
    def constant(cls, speed: float) -> SpeedProfile:
        return cls([(0.0, speed)])

    @classmethod
    def parse(cls, text: str) -> SpeedProfile:
        """``T0:W0,T1:W1,...`` (s:rad/s)."""
        try:
            return cls([tuple(float(x) for x in item.split(":")) for item in text.split(",") if item.strip()])
        except ValueError as e:
            raise ValueError(f"speed profile {text!r}: {e} (expected T0:W0,T1:W1,...)") from None

    def speed(self, t: float) -> float:
        return float(np.interp(t, self.t, self.w))

    def accel(self, t: float) -> float:
        """dΩ/dt at t (the slope of the segment t lies in; 0 beyond the ends)."""
        if self.t.size < 2 or t < self.t[0] or t >= self.t[-1]:
            return 0.0
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        return float((self.w[i + 1] - self.w[i]) / (self.t[i + 1] - self.t[i]))

    def angle(self, t: float) -> float:
        """φ(t) = ∫₀ᵗ Ω dt (rad), with φ(t_0) counted from t = 0 at the first speed."""
        t0 = self.t[0]
        if t <= t0:
            return self.w[0] * t
        i = min(int(np.searchsorted(self.t, t, side="right")) - 1, self.t.size - 1)
        dt = t - self.t[i]
        w = self.speed(t)
        return float(self.w[0] * t0 + self._phi[i] + 0.5 * dt * (self.w[i] + w))

    def constant_over(self, t0: float, t1: float) -> bool:
        """Ω is the same over [t0, t1]."""
        inside = self.w[(self.t > t0) & (self.t < t1)]
        w0 = self.speed(t0)
        return self.speed(t1) == w0 and bool(np.all(inside == w0))


class LiveSpeed:
    """Ω(t) commanded while the rotor runs (a motor drive): a speed command
    ramps to its target at ± ``max_accel`` (rad/s²), a torque T accelerates
    at T / I_p,total until changed; the speed stays within [0, ``max_speed``].
    One linear segment from the newest command on, so Ω(t) is continuous
    and φ(t) = ∫ Ω dt exact; the same questions as :class:`SpeedProfile`,
    answered for times from the newest command on (a drive keeps no past).
    A command acts from the time it is given (a step boundary)."""

    def __init__(self, speed: float = 0.0, max_accel: float = 100.0, max_speed: float = 1e4):
        self.max_accel, self.max_speed = float(max_accel), float(max_speed)
        self._segment(0.0, self._clamp(speed), 0.0, 0.0, 0.0)

    def _clamp(self, w: float) -> float:
        return min(max(float(w), 0.0), self.max_speed)

    def _segment(self, t0, w0, phi0, a, t1) -> None:
        self.t0, self.w0, self.phi0, self.a, self.t1 = float(t0), float(w0), float(phi0), float(a), float(t1)

    @property
    def target(self) -> float:
        """The speed the newest command leads to."""
        return self.w0 + self.a * (self.t1 - self.t0)

    def command_speed(self, t: float, target: float) -> None:
        """Ramp from Ω(t) to ``target`` (clamped to [0, max_speed]) at max_accel."""
        w, phi, target = self.speed(t), self.angle(t), self._clamp(target)
        d = target - w
        a = math.copysign(self.max_accel, d) if d else 0.0
        self._segment(t, w, phi, a, t + abs(d) / self.max_accel if d else t)

    def command_accel(self, t: float, accel: float) -> None:
        """Accelerate at ``accel`` (rad/s²: a torque over I_p) from Ω(t) until
        the next command, or until the speed reaches 0 or max_speed."""
        w, phi = self.speed(t), self.angle(t)
        end = self.max_speed if accel > 0 else 0.0
        if accel == 0 or w == end:
            return self._segment(t, w, phi, 0.0, t)
        self._segment(t, w, phi, accel, t + (end - w) / accel)

    def set_max_accel(self, t: float, max_accel: float) -> None:
        """A new ramp limit; a ramp under way goes on at it."""
        self.max_accel = float(max_accel)
        if self.a and self.t1 > t and abs(self.a) > self.max_accel:
            self.command_speed(t, self.target)

    def speed(self, t: float) -> float:
        return float(self.speeds(t))

    def accel(self, t: float) -> float:
        return self.a if self.t0 <= t < self.t1 else 0.0

    def angle(self, t: float) -> float:
        return float(self.angles(t))

    def constant_over(self, t0: float, t1: float) -> bool:
        return self.a == 0.0 or t0 >= self.t1

    def speeds(self, t) -> np.ndarray:
        """Ω at one time or many (from the newest command on)."""
        return self.w0 + self.a * (np.clip(t, self.t0, self.t1) - self.t0)

    def angles(self, t) -> np.ndarray:
        """φ at one time or many (from the newest command on): the ramp's
        integral, then the speed it ends at."""
        tau = np.clip(t, self.t0, self.t1) - self.t0
        w1 = self.w0 + self.a * (self.t1 - self.t0)
        return self.phi0 + self.w0 * tau + 0.5 * self.a * tau * tau + w1 * np.maximum(t - self.t1, 0.0)


class RotorRun(NamedTuple):
    t: np.ndarray            # (n + 1,) s, from 0
    speed: np.ndarray        # rad/s at each t
    probes: dict             # node -> (x, y), each (n + 1,) m


class RotorPlant:
    """The rotor stepped in time (Newmark–GL, bounded fractional memory,
    ``substeps`` internal steps per ``dt``), under unbalances [(node, m e
    (kg m), phase (rad)), ...], at the speed of ``profile`` (a SpeedProfile
    a LiveSpeed, or a constant speed in rad/s), from rest."""

    def __init__(self, rotor: Rotor, unbalances=(), profile=0.0, *, dt: float = 1e-3,
                 substeps: int = ROTOR_SUBSTEPS, history: str = "soe", form: str = "caputo",
                 band: float = 20.0, max_energy: float = 1e12):
        self.rotor = rotor
        self.profile = profile if isinstance(profile, (SpeedProfile, LiveSpeed)) else SpeedProfile.constant(profile)
        if not band > 0:
            raise ValueError(f"band must be positive (rad/s), got {band!r}")
        self.band = float(band)
        self.dt = float(dt)
        N = rotor.N
        w0 = self.profile.speed(0.0)
        self._wb = w0 if self.profile.constant_over(0.0, self.dt) else self._band_of(w0)
        dofs = [d for n, _b in rotor.bearings for d in rotor.node_dofs(n)[:2]]
        alpha = [a for _n, b in rotor.bearings for a in (b.alpha_x, b.alpha_y)]
        k, c, K, C0 = self._terms(self._wb)
        self.C0 = C0
        self._system = dict(M=rotor.M, dofs=dofs, alpha=alpha, dt=self.dt, history=history, form=form,
                            substeps=substeps)       # what a band's map is built from (with _terms)
        # the unbalance force per unit phasor (p = Ω² e^{iφ} at constant speed): F = U [Re p, Im p]
        U = np.zeros((N, 2))
        for node, me, phase in unbalances:
            x, y, _a, _b = rotor.node_dofs(rotor.node_index(node))
            U[x] += me * np.array([math.cos(phase), -math.sin(phase)])
            U[y] += me * np.array([math.sin(phase), math.cos(phase)])
        self.unbalances = list(unbalances)
        self._maps = {}              # band speed -> SOE propagator
        self.ig = NewmarkGL(rotor.M, K, dofs, k, c, alpha, self.dt, history=history, form=form,
                            max_energy=max_energy, substeps=substeps, C=C0 + self._wb * rotor.G,
                            phasor=(U, self._wb * self.dt / substeps, self._phasor(0.0)))
        self.ig.set_viscous(self.ig.C, cache=self._maps, key=self._wb)
        self.switches = 0            # changes of the step map so far
        self.maps_built = 1          # step maps built so far (one per speed band met, again once dropped)
        self.maps_ahead = 0          # of those, built ahead by a worker (build_ahead)
        self.ahead = None            # a MapWorker: the maps of the speeds ahead built off this thread
        self._ahead_keys = ()
        self._resync = False         # the phasor was set by a changing speed: set it again when it holds

    def _band_of(self, w: float) -> float:
        return round(w / self.band) * self.band

    def _terms(self, w: float):
        """The bearings at speed ``w`` (a speed-dependent one evaluated
        there, as the band's map is built): the supports' direct k and c
        (x, y of each), and K and the viscous C with the cross terms."""
        r = self.rotor
        K, C0 = r.K.copy(), np.zeros((r.N, r.N))
        k, c = [], []
        for n, b in r.bearings_at(w):
            x, y, _a, _b = r.node_dofs(n)
            k += [b.kxx, b.kyy]
            c += [b.cxx, b.cyy]
            K[x, y] += b.kxy
            K[y, x] += b.kyx
            C0[x, y] += b.cxy
            C0[y, x] += b.cyx
        if min(k + c) < 0:
            raise ValueError(f"a bearing's direct k or c is negative at {w:g} rad/s (from its table): the time "
                             "stepping takes direct springs and dampers of k, c >= 0")
        return k, c, K, C0

    def build_ahead(self, worker, record_dofs=()) -> None:
        """Have ``worker`` (a :class:`MapWorker`) build the step maps of the
        speeds ahead (the bands to the drive's target, and the target's own
        map) while this plant steps; until a band's map is there the plant
        steps on with the map it has, the difference from its speed acting
        as the held force it always is within a band (a real-time run, whose
        steps must never wait: the result then depends on when the maps
        arrive).  ``record_dofs``: the DOFs its advances record (their
        output rows come with the map).  None: every map built here, when
        first used (deterministic)."""
        self.ahead = worker
        self._ahead_keys = (tuple(int(d) for d in record_dofs),) if len(record_dofs) else ()
        self._around = None
        if worker is not None:
            self._prefetch_around(self.profile.speed(self.ig.t))

    AROUND = 5     # bands either side of a speed that holds, built while it holds (the next ramp's first)

    def _prefetch_around(self, w: float) -> None:
        """Ask for the bands nearest to speed ``w``, nearest first (once per held speed)."""
        if self._around == w:
            return
        self._around = w
        b0 = self._band_of(w)
        for i in range(1, self.AROUND + 1):
            for x in (b0 + i * self.band, b0 - i * self.band):
                if x >= 0 and x not in self._maps and not self.ahead.asked(x):
                    self.ahead.ask(x, self._spec(x))

    def _spec(self, w: float) -> dict:
        k, c, K, C0 = self._terms(w)
        return {**self._system, "K": K, "k": k, "c": c, "C": C0 + w * self.rotor.G, "dphi": w * self.ig.h,
                "U": self.ig.U, "keys": self._ahead_keys}

    def _have(self, w: float) -> bool:
        """Is the map of speed ``w`` here (or can it be built here)? With a
        worker: ask it for the map if it is not on its way, False until it
        has come."""
        if w in self._maps or self.ahead is None:
            return True
        got = self.ahead.take(w)
        if got is None:
            if self.ahead.broken:            # the worker is gone: build here from now on
                self.ahead = None
                return True
            self.ahead.ask(w, self._spec(w))
            return False
        if len(self._maps) >= self.MAPS:
            self._maps.pop(next(iter(self._maps)))
        self._maps[w] = SOEPropagator(self.ig, built=got)
        self.maps_ahead += 1
        self.maps_built += 1
        return True

    def _prefetch(self, w: float) -> None:
        """Ask for the maps between speed ``w`` and the drive's target (at
        most 8 bands ahead), and the target's own."""
        target = getattr(self.profile, "target", None)
        if target is None:
            return
        b0, b1 = self._band_of(w), self._band_of(target)
        step = self.band if b1 >= b0 else -self.band
        want = [b0 + i * step for i in range(1, min(int(round(abs(b1 - b0) / self.band)), 8) + 1)] + [target]
        for x in want:
            if x not in self._maps and not self.ahead.asked(x):
                self.ahead.ask(x, self._spec(x))

    MAPS = 12     # step maps kept (the newest): a speed about a band's edge does not rebuild

    def _use(self, wb: float) -> None:
        """The step map of speed wb (built once, kept while among the newest MAPS)."""
        self._wb = wb
        self.switches += 1
        if wb in self._maps:
            self._maps[wb] = self._maps.pop(wb)          # the newest again
        else:
            self.maps_built += 1
            if self.ahead is not None:
                self.ahead.forget(wb)                    # built here: the worker's, if it comes, is not kept
            if len(self._maps) >= self.MAPS:
                self._maps.pop(next(iter(self._maps)))
        if self.rotor.speed_dependent:       # the bearings at the band's speed (held across it)
            k, c, K, self.C0 = self._terms(wb)
            self.ig.settle()
            self.ig.k, self.ig.c, self.ig.K_struct = np.array(k, float), np.array(c, float), K
        self.ig.set_viscous(self.C0 + wb * self.rotor.G, wb * self.ig.h, cache=self._maps, key=wb)

    def _phasor(self, t: float) -> np.ndarray:
        """(Ω² − i Ω̇) e^{iφ(t)} as [Re, Im]."""
        pr = self.profile
        p = (pr.speed(t) ** 2 - 1j * pr.accel(t)) * np.exp(1j * pr.angle(t))
        return np.array([p.real, p.imag])

    @property
    def t(self) -> float:
        return self.ig.t

    def advance(self, n: int, dofs=()):
        """n steps; the displacements of ``dofs`` after each, (n, len(dofs))."""
        dofs = [int(d) for d in dofs]
        return self.record(n, dofs or [0]).u[:, :len(dofs)]

    def record(self, n: int, dofs, at=(), F=None) -> StepRecord:
        """n steps under the unbalance and a held external force ``F`` (N, N m
        per DOF; None: none): a StepRecord of the ``dofs``' displacements and
        the supports' forces at every step, and [u, v] after each step of
        ``at`` (1..n, increasing).  While the speed changes, step by step;
        from the step where it holds to the end, in one block (so the steps
        taken do not depend on how a run is cut into calls)."""
        dofs = [int(d) for d in dofs]
        F = np.zeros(self.rotor.N) if F is None else F
        at, pr, recs = [int(a) for a in at], self.profile, []
        done = 0
        while done < n:
            t0 = self.ig.t
            if pr.constant_over(t0, t0 + (n - done) * self.dt) and self._have(pr.speed(t0)):
                recs.append(self._constant(n - done, F, dofs, [a - done for a in at if a > done]))
                if self.ahead is not None:
                    self._prefetch_around(pr.speed(t0))
                break
            recs.append(self._step(F, dofs, done + 1 in at))
            done += 1
        if len(recs) == 1 and recs[0].states is not None:
            return recs[0]
        states = [r.states for r in recs if r.states is not None and r.states.size]
        return StepRecord(np.concatenate([r.t for r in recs]), np.vstack([r.u for r in recs]),
                          np.vstack([r.support_force for r in recs]),
                          np.vstack(states) if states else np.zeros((0, 2 * self.rotor.N)))

    def _constant(self, n, F, dofs, at) -> StepRecord:
        """n steps at a speed that holds: its own map, the phasor turning by itself."""
        w = self.profile.speed(self.ig.t)
        if w != self._wb or self._resync:         # the exact speed's map; the phasor from the profile
            self._use(w)
            self.ig.p = self._phasor(self.ig.t)
            self._resync = False
        return self.ig.advance(n, F, record_dofs=dofs, at=at)

    def _step(self, F_ext, dofs, state: bool) -> StepRecord:
        """One step of a changing speed: the band's map, the phasor set to
        the profile's, the band's residual and Ω̇ as a force held over it."""
        ig, r, pr = self.ig, self.rotor, self.profile
        t = ig.t
        tm = t + 0.5 * self.dt
        w, wdot = pr.speed(tm), pr.accel(tm)
        wb = self._band_of(w)
        # a band's map from the worker once it has come; built here if the
        # speed has moved more than a band from the map this plant steps with
        # (held-force steps over a larger gap lose stability: measured on the
        # shipped rotor, maps 0.2 s late on a 100 rad/s² ramp are fine, 0.4 s
        # late diverge)
        if wb != self._wb and (self._have(wb) or abs(w - self._wb) > self.band):
            self._use(wb)
        if self.ahead is not None:
            self._prefetch(w)
        wb = self._wb              # the band's map, or the one this plant still steps with
        # the phasor turns at the band's speed within the step: set so that
        # its phase is the profile's at the step's middle (the error of the
        # turn rate then cancels over the step, to second order)
        pm = self._phasor(tm)
        rot = np.exp(-0.5j * wb * self.dt)
        ig.p = np.array([(pm[0] + 1j * pm[1]) * rot]).view(float)
        self._resync = True
        h = 0.5 * self.dt            # the state at the step's middle, extrapolated: a second-order hold
        F = F_ext - (w - wb) * (r.G @ (ig.v + h * ig.a)) - wdot * (r.Ksdt @ (ig.u + h * ig.v))
        return ig.advance(1, F=F, record_dofs=dofs, at=[1] if state else ())

    def run(self, t_end: float, probes=()) -> RotorRun:
        """From now to ``t_end`` (s): the speed and the x, y of each probe node at every step."""
        n = int(round((t_end - self.ig.t) / self.dt))
        if n < 0:
            raise ValueError(f"t_end {t_end} is before the plant's time {self.ig.t}")
        nodes = [self.rotor.node_index(p) for p in probes]
        dofs = [d for node in nodes for d in self.rotor.node_dofs(node)[:2]]
        u0 = self.ig.u[dofs]
        out = np.vstack((u0, self.advance(n, dofs))) if n else u0[None, :]
        t = (self.ig.n - n + np.arange(n + 1)) * self.dt
        speed = np.array([self.profile.speed(x) for x in t])
        return RotorRun(t, speed, {node: (out[:, 2 * j], out[:, 2 * j + 1]) for j, node in enumerate(nodes)})


def build_band_map(spec: dict) -> dict:
    """The step map of one speed band (``RotorPlant._spec``), built where it
    is called (a worker process: :class:`MapWorker`), on one BLAS thread."""
    try:
        from threadpoolctl import threadpool_limits
        limit = threadpool_limits(limits=1, user_api="blas")
    except ImportError:
        limit = None
    try:
        ig = NewmarkGL(spec["M"], spec["K"], spec["dofs"], spec["k"], spec["c"], spec["alpha"], spec["dt"],
                       history=spec["history"], form=spec["form"], substeps=spec["substeps"], C=spec["C"],
                       phasor=(spec["U"], spec["dphi"], np.zeros(2)))
        return SOEPropagator(ig).export(spec["keys"])
    finally:
        if limit is not None:
            limit.unregister()


def _worker_start() -> None:
    import os
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the plant's to handle, not its helper's
    try:
        os.nice(10)              # the plant's threads first when the cores are busy: the maps can wait
    except OSError:
        pass


class MapWorker:
    """A process of its own that builds step maps (:func:`build_band_map`)
    asked for by key, so that the plant's thread never waits for one: its
    ~0.1 s of numpy per band would stall a real-time run (and a thread of
    the plant's process would hold its interpreter).  Started when first
    asked; ``close`` ends it."""

    def __init__(self):
        self._pool = None
        self._jobs = {}
        self.broken = False

    def _start(self):
        import concurrent.futures
        import multiprocessing
        self._pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_start)

    def asked(self, key) -> bool:
        return key in self._jobs

    def ask(self, key, spec: dict) -> None:
        if self.broken or key in self._jobs:
            return
        try:
            if self._pool is None:
                self._start()
            self._jobs[key] = self._pool.submit(build_band_map, spec)
        except Exception:            # no process could be started, or it has died
            self.broken = True

    def forget(self, key) -> None:
        job = self._jobs.pop(key, None)
        if job is not None:
            job.cancel()

    def take(self, key):
        """The map of ``key`` if it has been built (once), else None."""
        job = self._jobs.get(key)
        if job is None or not job.done():
            return None
        del self._jobs[key]
        try:
            return job.result()
        except Exception:
            self.broken = True
            return None

    def close(self) -> None:
        """End the worker now: the maps it was building are not waited for
        (the interpreter's exit would otherwise join it, queued builds and all)."""
        if self._pool is not None:
            procs = list(getattr(self._pool, "_processes", {}).values())    # concurrent.futures' own
            self._pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()
            self._pool = None
        self._jobs.clear()
