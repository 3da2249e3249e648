"""Newmark (average acceleration) time integration of a linear structure on
fractional (spring + c·D^α) supports, paper eqs. (19)-(25).

One step solves

    M ü_{n+1} + C̄ u̇_{n+1} + K u_{n+1} = F̄_{n+1}                      (20)
    C̄ = Δt^(1-α) C                                                   (21)
    F̄_{n+1} = F_{n+1} - Δt^(-α) C [z_n + Σ_{j=1}^{n} A_{j+1} z_{n+1-j}]  (22)

per support j, where z = w_j - y_j is the support's relative displacement
(base excitation y_j acts through both spring and damper) and the history is
taken on z - z_0 (Caputo form, default).  Writing Δt ż_{n+1} ≈ z_{n+1} - z_n
shows that the damper force c Δt^(-α)[Δt ż_{n+1} + z_n + Σ...] is the GL sum
(14) of z at t_{n+1}.

Forms of the history (``form``):

* ``caputo`` (default): history on z - z_0, a shaft held still at u_0 before
  release; this reproduces the paper's seismic results.
* ``riemann_liouville``: GL on z itself, z_0 included at its lag.
* ``paper_literal``: eq. (22) exactly as printed: z_0 appears only as the
  ``z_n`` term at n = 0, which adds a spurious impulse -Δt^(-α) c z_0 at the
  first step (kept to show the effect, see docs/model.md).

Two histories (``history``): ``full`` (exact GL sum, cost O(n) per step)
and ``soe`` (bounded: exact window + sum of exponentials, see
:mod:`fracdamp_ros.core.fractional`).  With ``soe`` every step is an affine
map of a fixed-size state, so ``advance`` applies precomputed powers of that
map: one matrix-vector product per block of steps.

Deferred state (``soe``).  A plant stepped one output step at a time (a
controller in the loop at the output rate) would pay that product, ~80 µs
for the 618-dimensional state of the default shaft, at every step.  The
outputs (end displacement, support forces) are a few rows of it, and rows
are cheap: from the state X_0 at the start of a block, with the input w_0
held and increments δ_j from steps j,

    y_k = O_k X_0 + P_k w_0 + Σ_j P_{k-j} δ_j,
    X_k = T^k X_0 + G_k w_0 + Σ_j G_{k-j} δ_j,

so a step of a block costs the rows of its outputs, and the full state is
formed into the integrator when the block ends (40 steps), when the state
is set, when the system changes, or on an explicit :meth:`NewmarkGL.settle`.
Reading ``u``, ``v``, ... computes the state from the block without forming
it, so a run is the same whether or not (and how often) it is read.  An
input that changes one node is a sparse δ: its G columns are computed once
per propagator.  Same arithmetic, other rounding (~1e-15).
The energy check runs whenever the state is formed (at least every block);
every step's outputs are checked to be finite.

Substeps.  The GL term is first order in the step, so a lightly damped mode
accumulates phase error over a run (seismic case 4 at Δt = 1 ms: 23 % of the
release).  With ``substeps = s`` the scheme runs at h = Δt/s internally, the
inputs held over each output step Δt.  For ``soe`` the output-step map is
the fine map composed s times, T(Δt) = T(h)^s and G = Σ_{i<s} T(h)^i B(h),
built once: a step costs what it did without substeps.  ``full`` takes the
s fine steps one by one (slow; for verification).  ``paper_literal`` is the
paper's scheme at its own step, so it always runs with s = 1.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .choices import FORMS, HISTORIES, check_choice, check_number
from .fractional import FullGLHistory, SOEHistory, check_alpha

BETA, GAMMA = 0.25, 0.5  # average acceleration: unconditionally stable
MAX_SUBSTEPS = 1024
# Internal steps per output step for the node and the CLI: seismic case 4
# (the lightly damped 39 Hz rocking mode) at Δt = 1 ms is within 0.7 % of
# the 3 mm release with 32 (24 % with 1); bench/bench_substeps.py measures it.
DEFAULT_SUBSTEPS = 32
SOE_MAX_LAG = 10**9      # lags (output steps) the bounded history is accurate to: 11.6 days at 1 kHz


class NumericalDivergence(RuntimeError):
    """The integration produced non-finite values or runaway energy."""


class StepRecord(NamedTuple):
    """Per-step outputs of :meth:`NewmarkGL.advance` (arrays of length n)."""

    t: np.ndarray
    u: np.ndarray          # (n, len(dofs)) displacements of the recorded dofs
    support_force: np.ndarray  # (n, B) spring + damper force of each support
    states: np.ndarray | None = None   # (len(at), 2N): [u, v] after each step of ``at``


def _check_positive(name, x, allow_zero=False):
    return check_number(name, x, positive=not allow_zero, nonnegative=allow_zero)


def _state(name: str):
    """An attribute of the integrator's state.  Reading it never changes
    the run: during a deferred block it is computed from the block (and
    kept for the next reads at the same step), the block left as it is;
    setting it first forms the block (see the module docstring)."""
    attr = "_" + name

    def get(self):
        d = self._deferred
        if d is None:
            return getattr(self, attr)
        return self._prop.peek(d)[name]

    def set(self, value):
        self.settle()
        setattr(self, attr, value)
    return property(get, set, doc=f"the integrator's {name} (state)")


class NewmarkGL:
    """Newmark–GL integrator of ``M ü + Σ_j c_j D^α_j z_j e_j + K u = F``.

    Parameters
    ----------
    M, K_struct : ndarray (N, N)
        Mass and structural stiffness (without supports).
    dofs : sequence of int, length B
        Degree of freedom of each support (0-based).
    k, c, alpha : sequence of float, length B
        Support spring (N/m), damper coefficient (N s^α/m) and order.
    dt : float
        Time step (s).
    u0, v0 : ndarray (N,), optional
        Initial state; the initial acceleration follows from the equation of
        motion at t = 0 (a consistent start).
    F0, y0 : initial force (N,) and base displacement (B,).
    history : {"soe", "full"}
    form : {"caputo", "riemann_liouville", "paper_literal"}
    max_energy : float
        Energy (J) above which the run is declared divergent.
    substeps : int
        Internal steps per output step ``dt`` (inputs held over ``dt``).
    """

    u, v, a, fd, yprev, p = (_state(n) for n in ("u", "v", "a", "fd", "yprev", "p"))

    def __init__(self, M, K_struct, dofs, k, c, alpha, dt, *, u0=None, v0=None,
                 F0=None, y0=None, history="soe", form="caputo",
                 max_energy=1e12, history_opts=None, substeps=1, C=None, phasor=None):
        self._deferred = None      # steps taken but not yet formed into the state (_Deferred)
        self.M = np.array(M, dtype=float)
        self.K_struct = np.array(K_struct, dtype=float)
        N = self.M.shape[0]
        if self.M.shape != (N, N) or self.K_struct.shape != (N, N):
            raise ValueError("M and K_struct must be square and of equal size")
        self.N = N
        self.dofs = np.array(dofs, dtype=int)
        B = self.dofs.size
        self.B = B
        if np.any(self.dofs < 0) or np.any(self.dofs >= N):
            raise ValueError(f"support dofs must lie in [0, {N - 1}]")
        self.k = np.array([_check_positive("k", x, True) for x in np.broadcast_to(k, B)])
        self.c = np.array([_check_positive("c", x, True) for x in np.broadcast_to(c, B)])
        self.alpha = np.array([check_alpha(x) for x in np.broadcast_to(alpha, B)])
        self.dt = _check_positive("dt", dt)
        if int(substeps) != substeps or not 1 <= int(substeps) <= MAX_SUBSTEPS:
            raise ValueError(f"substeps must be an integer in [1, {MAX_SUBSTEPS}], got {substeps!r}")
        self.substeps = 1 if form == "paper_literal" else int(substeps)
        self.h = self.dt / self.substeps            # the internal step
        check_choice("form", form, FORMS)
        check_choice("history", history, HISTORIES)
        self.form = form
        self.history_kind = history
        self.max_energy = float(max_energy)
        self._history_opts = dict(history_opts or {})
        if history == "soe":      # the lag range (in fine steps) covers as much time as without substeps
            self._history_opts.setdefault("max_lag", SOE_MAX_LAG * self.substeps)
        self.E = np.zeros((N, B))
        self.E[self.dofs, np.arange(B)] = 1.0
        # a viscous damping matrix beside the supports (a rotor: Ω G and
        # viscous cross-coupling; any real matrix), and a rotating force
        # U p(t): p turns by dphi per internal step, so the force is
        # evaluated at every internal step (an unbalance at constant speed)
        self.C = np.zeros((N, N)) if C is None else np.array(C, dtype=float).reshape(N, N)
        if phasor is None:
            self.U, self.dphi, p0 = np.zeros((N, 0)), 0.0, np.zeros(0)
        else:
            U, dphi, p0 = phasor
            self.U, self.dphi = np.array(U, dtype=float).reshape(N, 2), float(dphi)
            p0 = np.array(p0, dtype=float).reshape(2)
        c_, s_ = math.cos(self.dphi), math.sin(self.dphi)
        self.R = np.array([[c_, -s_], [s_, c_]])[:self.U.shape[1], :self.U.shape[1]]
        self._p0 = p0
        dt_ = self.h
        self._coef = (1 / (BETA * dt_**2), GAMMA / (BETA * dt_), 1 / (BETA * dt_),
                      1 / (2 * BETA) - 1, GAMMA / BETA - 1, dt_ * (GAMMA / (2 * BETA) - 1))
        self._rebuild_matrices()
        self._init_state(u0, v0, F0, y0)

    # ------------------------------------------------------------------ setup
    # what _rebuild_matrices builds from the parameters (take_system takes them whole)
    _DERIVED = ("K", "h_neg_alpha", "cbar", "Keff_inv", "KM", "KE", "KC", "KU")

    def _rebuild_matrices(self):
        K = self.K_struct + (self.E * self.k) @ self.E.T
        cbar = self.c * self.h ** (1.0 - self.alpha)   # (21)
        a0, a1 = self._coef[0], self._coef[1]
        Keff_inv = np.linalg.inv(K + a0 * self.M + a1 * (self.C + (self.E * cbar) @ self.E.T))
        # the solve of a step, folded into products: u1 = K⁻¹F + K⁻¹M p + K⁻¹E s (+ K⁻¹C q + K⁻¹U p)
        derived = {"K": K, "h_neg_alpha": self.h ** (-self.alpha),     # h^(-α) per support (h = Δt without substeps)
                   "cbar": cbar, "Keff_inv": Keff_inv, "KM": Keff_inv @ self.M, "KE": Keff_inv @ self.E,
                   "KC": Keff_inv @ self.C if self.C.any() else None, "KU": Keff_inv @ self.U}
        assert tuple(derived) == self._DERIVED
        self.__dict__.update(derived)
        self._KF = (None, None)          # (F, K⁻¹F) of the last held force
        self._prop = None

    def _init_state(self, u0, v0, F0, y0):
        N, B = self.N, self.B
        u = np.zeros(N) if u0 is None else np.array(u0, dtype=float).reshape(N)
        v = np.zeros(N) if v0 is None else np.array(v0, dtype=float).reshape(N)
        F = np.zeros(N) if F0 is None else np.array(F0, dtype=float).reshape(N)
        y = np.zeros(B) if y0 is None else np.array(y0, dtype=float).reshape(B)
        z0 = u[self.dofs] - y
        self.offset = z0.copy() if self.form == "caputo" else np.zeros(B)
        hist_z0 = z0 if self.form == "riemann_liouville" else np.zeros(B)
        fd0 = self._initial_damper_force(z0, v[self.dofs])
        a = np.linalg.solve(self.M, F + self.U @ self._p0 + self.E @ (self.k * y) - self.K @ u - self.C @ v
                            - self.E @ fd0)
        self.n = 0
        if self.history_kind == "full":
            self._hist = FullGLHistory(self.alpha, hist_z0)
        else:
            self._hist = SOEHistory(self.alpha, hist_z0, **self._history_opts)
        self.u, self.v, self.a = u, v, a
        self.yprev = y.copy()
        self.fd = fd0
        self.p = self._p0.copy()

    def _initial_damper_force(self, z0, vz0):
        """Damper force at t = 0 that makes a_0 consistent with the history."""
        viscous = self.alpha == 1.0
        fd = np.where(viscous, self.c * vz0, 0.0)
        if self.form == "riemann_liouville":
            # discrete RL at t=0 (the continuous one is singular, z0 t^-α/Γ(1-α))
            fd = np.where(viscous, fd, self.c * self.h_neg_alpha * z0)
        return fd

    def set_support(self, j: int, *, k=None, c=None, alpha=None):
        """Change a support's parameters between steps; the history is kept."""
        self.settle()                # a deferred block belongs to the old system
        newk = self.k[j] if k is None else _check_positive("k", k, True)
        newc = self.c[j] if c is None else _check_positive("c", c, True)
        newa = self.alpha[j] if alpha is None else check_alpha(alpha)
        self.k[j], self.c[j] = newk, newc
        if newa != self.alpha[j]:
            self.alpha[j] = newa
            self._hist.set_alpha(j, newa)
        self._rebuild_matrices()

    def set_viscous(self, C, dphi: float | None = None, cache=None, key=None) -> None:
        """Change the viscous matrix C (and the rotating force's turn per
        internal step) between steps, state and history kept (a rotor whose
        speed changes: C = C_0 + Ω G).  With ``cache`` (a dict) and ``key``,
        the SOE propagator of that system is kept there and reused when the
        same key comes again (a run-up through speed bands)."""
        self.settle()
        self.C = np.array(C, dtype=float).reshape(self.N, self.N)
        if dphi is not None and self.U.shape[1]:
            self.dphi = float(dphi)
            c_, s_ = math.cos(self.dphi), math.sin(self.dphi)
            self.R = np.array([[c_, -s_], [s_, c_]])
        old = None if cache is None else cache.get(key)
        self._rebuild_matrices()
        if old is not None:
            self._prop, old.ig = old, self
        elif cache is not None and self.history_kind == "soe":
            cache[key] = self._propagator()

    # ------------------------------------------------------------- stepping
    @property
    def t(self) -> float:
        return self.n * self.dt

    def _newmark(self, u, v, a, yprev, F, y, H, p1=None):
        """One Newmark step given the GL history term H (per support) and
        the rotating force's phasor at the step's end ``p1``.

        Works on single states (N,) or on column stacks (N, ncols), which is
        how the SOE propagator is assembled from this very code.
        """
        a0, a1, a2, a3, a4, a5 = self._coef
        col = (slice(None),) + (None,) * (u.ndim - 1)
        d = self.dofs
        s_supp = (self.k[col] * y + self.cbar[col] * (a1 * u[d] + a4 * v[d] + a5 * a[d])
                  - self.c[col] * self.h_neg_alpha[col] * (H - (y - yprev)))
        u1 = self._solve_force(F) + self.KM @ (a0 * u + a2 * v + a3 * a) + self.KE @ s_supp
        if self.KC is not None:
            u1 = u1 + self.KC @ (a1 * u + a4 * v + a5 * a)
        if p1 is not None and p1.shape[0]:
            u1 = u1 + self.KU @ p1
        acc1 = a0 * (u1 - u) - a2 * v - a3 * a
        v1 = v + self.h * ((1 - GAMMA) * a + GAMMA * acc1)
        fd1 = self.c[col] * self.h_neg_alpha[col] * (self.h * v1[d] - (y - yprev) + H)
        return u1, v1, acc1, fd1

    def _solve_force(self, F):
        """K⁻¹F, reused while a single force vector is held."""
        if F.ndim > 1:
            return self.Keff_inv @ F
        last, KF = self._KF
        if last is None or not np.array_equal(last, F):
            KF = self.Keff_inv @ F
            self._KF = (F.copy(), KF)
        return KF

    def _newest(self, u, yprev):
        """z_n - offset, the 'z_n' term of (22), taken from the state."""
        col = (slice(None),) + (None,) * (u.ndim - 1)
        return u[self.dofs] - yprev - self.offset[col]

    def step(self, F=None, y=None):
        """Advance one step with force F_{n+1} (N,) and base y_{n+1} (B,)."""
        F = np.zeros(self.N) if F is None else np.asarray(F, dtype=float)
        y = self.yprev if y is None else np.asarray(y, dtype=float)
        self._step(F, y)
        self._check()

    def _step(self, F, y):
        """One output step: ``substeps`` internal steps with F and y held."""
        for _ in range(self.substeps):
            H = self._newest(self.u, self.yprev) + self._hist.lagged()
            p1 = self.R @ self.p
            u1, v1, acc1, fd1 = self._newmark(self.u, self.v, self.a, self.yprev, F, y, H, p1)
            self._hist.push(u1[self.dofs] - y - self.offset)
            self.u, self.v, self.a, self.fd, self.yprev, self.p = u1, v1, acc1, fd1, y.copy(), p1
        self.n += 1

    def advance(self, n: int, F=None, y=None, record_dofs=None, at=()):
        """Advance ``n`` steps with F and y held (zero-order hold).

        Returns a :class:`StepRecord` of the ``record_dofs`` displacements and
        the support forces at every step when ``record_dofs`` is given, and
        the full displacement and velocity after each step number in ``at``
        (1..n, increasing: a node's publish ticks inside a long advance).
        On divergence the state is rolled back and NumericalDivergence raised.
        """
        n = int(n)
        F = np.zeros(self.N) if F is None else np.array(F, dtype=float).reshape(self.N)
        if y is None:                     # held: the base of the last step (of a deferred block too)
            d = self._deferred
            y = (self._yprev if d is None else d.w[self.N:self.N + self.B]).copy()
        else:
            y = np.array(y, dtype=float).reshape(-1)
            y = np.full(self.B, y[0]) if y.size == 1 else y.reshape(self.B)
        rec = None if record_dofs is None else tuple(int(i) for i in np.atleast_1d(record_dofs))
        saved = self._snapshot()
        try:
            at = [int(a) for a in at]
            if at and (rec is None or not 0 < at[0] <= at[-1] <= n
                       or any(b <= a for a, b in zip(at, at[1:]))):
                raise ValueError(f"at must be increasing step numbers in 1..{n} (with record_dofs)")
            # soe: the propagator, also for a single step (a step of a deferred
            # block, ~45 µs, costs less than an explicit step, ~70 µs)
            if self.history_kind == "soe":
                out = self._propagator().advance(n, F, y, rec, at)
            else:
                out = self._loop(n, F, y, rec, at)
            self._check()
        except NumericalDivergence:
            self._restore(saved)
            raise
        return out

    def settle(self) -> None:
        """Form the state of a deferred block into the integrator (a no-op
        without one).  This changes the rounding of what follows (~1e-15);
        reading the state does not."""
        d, self._deferred = self._deferred, None
        if d is not None:
            d.prop.form(d)


    @property
    def hist(self):
        """The fractional history object as last formed (during a deferred
        block: at the block's start; :meth:`settle` first for the newest)."""
        return self._hist

    def _loop(self, n, F, y, rec, at=()):
        t0 = self.n
        rec = None if rec is None else list(rec)
        us = np.empty((n, 0 if rec is None else len(rec)))
        fs = np.empty((n, self.B))
        states, wanted = np.empty((len(at), 2 * self.N)), {a: j for j, a in enumerate(at)}
        for i in range(n):
            self._step(F, y)
            if rec is not None:
                us[i] = self.u[rec]
                fs[i] = self.support_forces()
            if i + 1 in wanted:
                states[wanted[i + 1]] = np.concatenate((self.u, self.v))
        if rec is None:
            return None
        return StepRecord((t0 + 1 + np.arange(n)) * self.dt, us, fs, states)

    # --------------------------------------------------------------- outputs
    def support_forces(self) -> np.ndarray:
        """Force in each support: spring k (w_j - y_j) + fractional damper."""
        return self.k * (self.u[self.dofs] - self.yprev) + self.fd

    def energy(self) -> float:
        """Kinetic + strain energy (J), bearing springs included."""
        return 0.5 * (self.v @ self.M @ self.v + self.u @ self.K @ self.u)

    def history_error_bound(self) -> float:
        """Bound on the damper-force error of the bounded history (N).  Read
        without forming a deferred block (so that when it is read, e.g. by a
        node's diagnostics, does not change the rounding of the run)."""
        if self.history_kind == "full":
            return 0.0
        return float(np.max(self.c * self.h_neg_alpha * self._hist.error_bound()))

    def history_info(self) -> dict:
        """Kind, size per support, bytes and error bound of the history (no
        deferred block is formed to read them)."""
        h = self._hist
        return {"kind": self.history_kind, "size_per_bearing": int(h.size),
                "bytes": int(h.nbytes()), "error_bound_N": self.history_error_bound()}

    def _check(self):
        if self._deferred is not None:       # not formed yet: the propagator checked its outputs
            return
        if not (np.all(np.isfinite(self.u)) and np.all(np.isfinite(self.v))):
            raise NumericalDivergence(f"non-finite state at step {self.n}")
        e = self.energy()
        if not e <= self.max_energy:
            raise NumericalDivergence(
                f"energy {e:.3e} J exceeds max_energy {self.max_energy:.3e} J at step {self.n}")

    def _snapshot(self):
        # arrays are replaced, never mutated, by a step: references suffice,
        # except for the history and a deferred block, which are copied
        d = self._deferred
        return (self._u, self._v, self._a, self._fd, self._yprev, self._p, self.n, self._hist.snapshot(),
                None if d is None else d.copy())

    def _restore(self, s):
        self._u, self._v, self._a, self._fd, self._yprev, self._p, self.n, hs, self._deferred = s
        self._hist.restore(hs)

    def _system_key(self):
        """What T and Bw depend on: the system and its parameters, not the state."""
        return (self.history_kind, self.form, self.dt, self.substeps, sorted(self._history_opts.items()),
                *(x.tobytes() for x in (self.M, self.K_struct, self.dofs, self.k, self.c, self.alpha, self.C,
                                        self.U, self.R)))

    def _structure_key(self):
        """What an integrator's system is besides its supports' parameters."""
        return (self.history_kind, self.form, self.dt, self.substeps, sorted(self._history_opts.items()),
                *(x.tobytes() for x in (self.M, self.K_struct, self.dofs, self.C, self.U, self.R)))

    def take_system(self, other: "NewmarkGL") -> None:
        """Every support at once as in ``other``, an integrator of the same
        structure built and prepared elsewhere: its parameters and all that
        is built from them (the step's matrices, the history's weights, the
        propagator) are taken, this one's state and history kept.  The
        same as :meth:`set_support` for each support, without building
        anything here: the node swaps a change in between two steps."""
        if other._structure_key() != self._structure_key():
            raise ValueError("take_system: the other integrator is of another structure")
        self.settle()                # a deferred block belongs to the old system
        self.k, self.c, self.alpha = other.k.copy(), other.c.copy(), other.alpha.copy()
        for name in self._DERIVED:
            setattr(self, name, getattr(other, name))
        self._KF = (None, None)
        self._hist.take_weights(other._hist)
        self._prop = other._prop
        if self._prop is not None:
            self._prop.ig = self

    def adopt_propagator(self, other: "NewmarkGL | None") -> None:
        """Reuse the SOE propagator of another integrator of the same system
        (a reset: new state), instead of rebuilding it."""
        if other is not None and other._prop is not None and other._system_key() == self._system_key():
            self.settle()
            self._prop = other._prop
            self._prop.ig = self

    def prepare(self, record_dofs=None) -> None:
        """Build what ``advance`` needs now (the SOE propagator, the powers
        of its block sizes and, for ``record_dofs``, the rows of those
        outputs), so that the first call after a start or a parameter change
        does not pay for it (a bearing change is prepared off the simulation
        thread and swapped in ready)."""
        if self.history_kind == "soe":
            prop = self._propagator()
            for m in prop.BLOCKS:
                prop.powers[m]
            if record_dofs is not None:
                prop._outputs(tuple(int(i) for i in np.atleast_1d(record_dofs)))

    def _propagator(self):
        if self._prop is None:
            self._prop = SOEPropagator(self)
        return self._prop


def _compose(first_a, then_b):
    """Affine maps (T, G) of a steps and of b steps: the map of a + b steps
    (b first) is (T_a T_b, G_a + T_a G_b), w held."""
    (Ta, Ga), (Tb, Gb) = first_a, then_b
    return Ta @ Tb, Ga + Ta @ Gb


def _repeat(step, m: int):
    """The map of m steps from the map of one, by binary powers."""
    result, power = None, step
    while True:
        if m & 1:
            result = power if result is None else _compose(power, result)
        m >>= 1
        if not m:
            return result
        power = _compose(power, power)


class _Powers(dict):
    """(T^m, G_m) for any m, each composed from its halves the first time it
    is asked for (so the block sizes are one list, SOEPropagator.BLOCKS, and
    a map used for single steps only, as in a run-up's speed bands, never
    pays for the others)."""

    def __init__(self, T, Bw):
        super().__init__({1: (T, Bw)})

    def __missing__(self, m):
        half = m // 2
        self[m] = _compose(self[m - half], self[half])
        return self[m]


class SOEPropagator:
    """The SOE Newmark–GL output step as an affine map X_{n+1} = T X_n + Bw w.

    X = [u, v, a, y_prev, f_damper, W, S] (fixed size), w = [F, y, offset].
    The internal step's map (T_h, B_h) is obtained by applying
    :meth:`NewmarkGL._newmark` and the SOE update to identity matrices, so
    it is the explicit step exactly; the output step is that map composed
    ``substeps`` times with w held.  ``advance`` then applies T^m per block
    of m output steps.
    """

    BLOCKS = (40, 10, 8, 5, 4, 2, 1)   # block sizes, largest first: the first is a deferred block's length
    # the state X, part by part: displacement, velocity, acceleration (N each),
    # base displacement at the last step and damper force (B each), the
    # exact GL window (B × K) and the exponential tail (B × L)
    PARTS = ("u", "v", "a", "y_prev", "f_damper", "window", "tail", "phasor")

    def __init__(self, integrator: NewmarkGL, built: dict | None = None):
        self.ig = ig = integrator   # the integrator whose step this map is
        h = ig._hist
        N, B, K, L = ig.N, ig.B, h.W.shape[1], h.S.shape[1]
        edges = np.cumsum([0, N, N, N, B, B, B * K, B * L, ig.U.shape[1]])
        self.part = {name: slice(int(edges[i]), int(edges[i + 1])) for i, name in enumerate(self.PARTS)}
        self.dim = int(edges[-1])
        self.nw = N + 2 * B
        self.K, self.L = K, L
        if built is None:
            I = np.eye(self.dim)
            fine = (self._affine_step(I, np.zeros((self.nw, self.dim))),
                    self._affine_step(np.zeros((self.dim, self.nw)), np.eye(self.nw)))
            self.T, self.Bw = _repeat(fine, ig.substeps)
        else:                       # made elsewhere by export() of the same system (a worker process)
            self.T, self.Bw = built["T"], built["Bw"]
            if self.T.shape != (self.dim, self.dim) or self.Bw.shape != (self.dim, self.nw):
                raise ValueError("a built map of another system's size")
        # (T^m, G_m = Σ_{i<m} T^i Bw) for every block size, made when first used
        self.powers = _Powers(self.T, self.Bw)
        self.block = max(self.BLOCKS)
        self._out_cache = dict(built.get("outputs", {})) if built is not None else {}
        self._w, self._gw, self._pw = None, {}, {}   # the held input and its products (_input_terms)
        self._gcols = {}        # input column c -> G_m[:, c] for m = 0..block (deferred blocks)

    def export(self, keys=()) -> dict:
        """What a propagator of the same system takes instead of building it
        (``SOEPropagator(ig, built=...)``): the step map and, for each tuple
        of recorded DOFs in ``keys``, its output rows."""
        return {"T": self.T, "Bw": self.Bw, "outputs": {tuple(k): self._outputs(tuple(k)) for k in keys}}

    def _split(self, X):
        """The parts of X (or of a stack of states, one per column), in PARTS order."""
        return [X[self.part[name]] for name in self.PARTS]

    def _affine_step(self, X, w):
        ig, B = self.ig, self.ig.B
        u, v, a, yprev, _fd, W, S, p = self._split(X)
        ncol = X.shape[1]
        W = W.reshape(B, self.K, ncol)
        S = S.reshape(B, self.L, ncol)
        F, y, off = w[:ig.N], w[ig.N:ig.N + B], w[ig.N + B:]
        h = ig._hist
        H = u[ig.dofs] - yprev - off + h.lagged_of(W, S)
        p1 = ig.R @ p
        u1, v1, acc1, fd1 = ig._newmark(u, v, a, yprev, F, y, H, p1)
        W1, S1 = h.shifted(W, S, u1[ig.dofs] - y - off)
        return np.vstack((u1, v1, acc1, y, fd1, W1.reshape(-1, ncol), S1.reshape(-1, ncol), p1))

    def pack(self):
        """The integrator's formed state as X (the history packs its own part)."""
        ig = self.ig
        return np.concatenate((ig._u, ig._v, ig._a, ig._yprev, ig._fd, ig._hist.pack(), ig._p))

    def unpack(self, X, n_steps, zmax):
        """X into the integrator's state, ``n_steps`` output steps after the
        state it was formed from (the step counter is the caller's)."""
        ig = self.ig
        u, v, a, yprev, fd, W, S, p = self._split(X)
        ig._u, ig._v, ig._a, ig._yprev, ig._fd, ig._p = u.copy(), v.copy(), a.copy(), yprev.copy(), fd.copy(), p.copy()
        ig._hist.unpack(np.concatenate((W, S)), n_steps * ig.substeps, zmax)

    def _outputs(self, rec):
        """Rows giving, at each step k = 1..40 of a block, u[rec], u_d - y_prev
        and the damper force, from the block's start state X and input w:
        out_k = O_k X + P_k w with O_k = R T^k, P_k = Σ_{i<k} R T^i Bw."""
        key = tuple(rec)
        if key not in self._out_cache:
            ig = self.ig
            r = len(rec)
            R = np.zeros((r + 2 * ig.B, self.dim))
            R[np.arange(r), list(rec)] = 1.0
            for j in range(ig.B):
                R[r + j, ig.dofs[j]] = 1.0
                R[r + j, self.part["y_prev"].start + j] = -1.0
                R[r + ig.B + j, self.part["f_damper"].start + j] = 1.0
            O, P = [], []
            Rk, Pk = R.copy(), np.zeros((R.shape[0], self.nw))
            for _ in range(self.block):
                Pk = Pk + Rk @ self.Bw
                Rk = Rk @ self.T
                O.append(Rk)
                P.append(Pk)
            self._out_cache[key] = (np.vstack(O), np.vstack(P), R.shape[0])
        return self._out_cache[key]

    def _input_terms(self, w):
        """G_m w per block size m, and P w of the outputs: reused while the
        input is held (most advances of a node), computed when it changes."""
        if self._w is None or self._w.tobytes() != w.tobytes():
            self._w, self._gw, self._pw = w, {}, {}
        return self._gw, self._pw

    def _output_rows(self, w, key):
        """(O, P w, nr): the output rows of ``key`` and their input term for w."""
        O, P, nr = self._outputs(key)
        _gws, pws = self._input_terms(w)
        if key not in pws:
            pws[key] = P @ w
        return O, pws[key], nr

    def _blocks(self, X, w, n, rows=None, out=None):
        """n steps with w held from X, in blocks of T^m (largest first): the
        state after them and the max |z| over the blocks' windows (the last
        min(K, m·substeps) internal samples of each); with ``rows`` (O, P w,
        nr) every step's outputs into ``out`` (n, nr)."""
        gws, _pws = self._input_terms(w)
        B, K, sub = self.ig.B, self.K, self.ig.substeps
        zmax, done = np.zeros(B), 0
        for m in self.BLOCKS:
            while n - done >= m:
                Tm, Gm = self.powers[m]
                if m not in gws:
                    gws[m] = Gm @ w
                if rows is not None:
                    O, Pw, nr = rows
                    out[done:done + m] = (O[:m * nr] @ X + Pw[:m * nr]).reshape(m, nr)
                X = Tm @ X + gws[m]
                done += m
                win = X[self.part["window"]].reshape(B, K)[:, :min(K, m * sub)]
                zmax = np.maximum(zmax, np.abs(win).max(axis=1))
        return X, zmax

    def advance(self, n, F, y, rec, at=()):
        """n output steps with F and y held, as steps of deferred blocks (the
        module docstring): each step's outputs from the rows O, P; the state
        formed at the end of a block and at every step of ``at``."""
        ig = self.ig
        w = np.concatenate((F, y, ig.offset))
        key = () if rec is None else rec
        O, P, nr = self._outputs(key)
        out = np.empty((n, nr))
        states = np.empty((len(at), 2 * ig.N))
        done = 0
        hx = None          # plain blocks run since the state was last unpacked: [X, steps, zmax]
        for j, target in enumerate(list(at) + [n]):
            while done < target:
                d = ig._deferred
                if d is None:
                    # nothing deferred: whole blocks (or the stretch to a step
                    # of ``at``, formed anyway) go in plain T^m blocks
                    held = target - done if j < len(at) else (target - done) // self.block * self.block
                    if held:
                        hx = self._held(w, key, done, done + held, out, hx)
                        done += held
                        continue
                    if hx is not None:             # a deferred tail follows: from the state so far
                        self.unpack(*hx)
                        hx = None
                        ig._check()
                    d = ig._deferred = self._begin(w, key)
                elif d.key != key:
                    ig.settle()
                    continue
                elif w.tobytes() != d.w.tobytes():    # a new input from step d.k of the block
                    d.step_input(w)
                m = min(target - done, self.block - d.k)
                out[done:done + m] = d.take(m)
                done += m
                if d.k == self.block:
                    ig.settle()
                    ig._check()                    # the energy, whenever a deferred block is formed
            if j < len(at):
                if hx is not None:
                    states[j] = hx[0][:2 * ig.N]
                    continue
                if ig._deferred is not None:
                    ig.settle()
                    ig._check()
                states[j] = np.concatenate((ig._u, ig._v))
        if hx is not None:
            self.unpack(*hx)
        if not math.isfinite(float(out.sum())):    # a NaN or an Inf anywhere (or past 1e308)
            raise NumericalDivergence(f"non-finite output before step {ig.n + n}")
        t0 = ig.n
        ig.n += n
        r, B = len(key), ig.B
        h = ig._hist                       # z at every output step (and the window's when formed)
        h.max_abs = np.maximum(h.max_abs, np.abs(out[:, r:r + B] - ig.offset).max(axis=0))
        if rec is None:
            return None
        forces = ig.k * out[:, r:r + B] + out[:, r + B:r + 2 * B]
        return StepRecord((t0 + 1 + np.arange(n)) * ig.dt, out[:, :r], forces, states)

    def _held(self, w, key, done, target, out, hx):
        """Steps done+1 .. target with w held in blocks of T^m (one product
        per block, no deferral), from ``hx`` = [X, steps, zmax] of earlier
        such stretches of the advance (None: from the formed state); their
        outputs into ``out``; returns the new [X, steps, zmax], unpacked by
        the caller when the advance needs the state itself."""
        X, steps, zmax = (self.pack(), 0, np.zeros(self.ig.B)) if hx is None else hx
        X, z = self._blocks(X, w, target - done, self._output_rows(w, key), out[done:target])
        return [X, steps + target - done, np.maximum(zmax, z)]

    def _begin(self, w, key) -> "_Deferred":
        """A deferred block from the integrator's (formed) state, input w."""
        O, Pw, nr = self._output_rows(w, key)
        return _Deferred(self, key, self.pack(), w, (O, self._outputs(key)[1], nr), Pw)

    def _g_columns(self, c: int) -> np.ndarray:
        """G_m[:, c] for m = 0..block (row m), G_m = Σ_{i<m} T^i Bw: what a
        unit input in column c from step j adds to the state at step j + m."""
        g = self._gcols.get(c)
        if g is None:
            g = np.zeros((self.block + 1, self.dim))
            b = self.Bw[:, c]
            for m in range(1, self.block + 1):
                g[m] = b + self.T @ g[m - 1]
            self._gcols[c] = g
        return g

    def _formed(self, d: "_Deferred") -> np.ndarray:
        """X, the state d.k steps into the deferred block d (computed once per step of it)."""
        if d.X_at is None or d.X_at[0] != d.k:
            X, _z = self._blocks(d.X0, d.w0, d.k)       # T^k X_0 + G_k w_0 (its windows are not the run's)
            for j, cols, vals in d.deltas:              # + Σ_j G_{k-j} δ_j, column by column
                for c, v in zip(cols, vals):
                    X = X + v * self._g_columns(c)[d.k - j]
            d.X_at = (d.k, X)
        return d.X_at[1]

    def peek(self, d: "_Deferred") -> dict:
        """The parts of the state d.k steps into d, without forming it into the integrator."""
        X = self._formed(d)
        return {"u": X[self.part["u"]], "v": X[self.part["v"]], "a": X[self.part["a"]],
                "yprev": X[self.part["y_prev"]], "fd": X[self.part["f_damper"]], "p": X[self.part["phasor"]]}

    def form(self, d: "_Deferred") -> None:
        """The state d.k steps into the deferred block d, into the integrator."""
        ig = self.ig
        X = self._formed(d)
        win = X[self.part["window"]].reshape(ig.B, self.K)[:, :min(self.K, d.k * ig.substeps)]
        self.unpack(X, d.k, np.abs(win).max(axis=1) if d.k else np.zeros(ig.B))


class _Deferred:
    """Steps of a block taken but not yet formed into the state: the block's
    start state X0 and input w0, the input increments (step, columns,
    values), and Y, the outputs of the block's steps (rows of nr), formed
    CHUNK steps ahead as the block goes on (one product for a caller that
    takes a step at a time); X_at: the state peeked at, (step, X)."""

    CHUNK = 8
    __slots__ = ("prop", "key", "X0", "w0", "w", "O", "P", "nr", "Pw0", "Y", "ny", "k", "deltas", "X_at")

    def __init__(self, prop, key, X0, w0, rows, Pw0):
        self.prop, self.key, self.X0, self.w0, self.w = prop, key, X0, w0, w0
        self.O, self.P, self.nr = rows
        self.Pw0 = Pw0
        self.Y = np.empty(prop.block * self.nr)
        self.ny = 0               # steps of Y formed
        self.k, self.deltas = 0, []
        self.X_at = None

    def step_input(self, w) -> None:
        """Input w from step k on: y_i += P_{i-k} (w - w_prev) for the steps i > k."""
        delta = w - self.w
        cols = np.flatnonzero(delta)
        vals = delta[cols]
        nr, k = self.nr, self.k
        if self.ny > k:
            self.Y[k * nr:self.ny * nr] += self.P[:(self.ny - k) * nr, cols] @ vals
        self.deltas.append((k, cols.tolist(), vals.tolist()))
        self.w = w

    def take(self, m: int) -> np.ndarray:
        """The outputs of the next m steps, (m, nr)."""
        nr, end = self.nr, self.k + m
        while self.ny < end:                      # the next chunk of Y
            a, b = self.ny, min(self.prop.block, self.ny + self.CHUNK)
            y = self.O[a * nr:b * nr] @ self.X0 + self.Pw0[a * nr:b * nr]
            for j, cols, vals in self.deltas:
                y += self.P[(a - j) * nr:(b - j) * nr, cols] @ np.asarray(vals)
            self.Y[a * nr:b * nr] = y
            self.ny = b
        rows = self.Y[self.k * nr:end * nr].reshape(m, nr)
        self.k = end
        return rows

    def copy(self) -> "_Deferred":
        c = _Deferred.__new__(_Deferred)
        for name in self.__slots__:
            setattr(c, name, getattr(self, name))
        c.Y, c.deltas = self.Y.copy(), list(self.deltas)
        return c
