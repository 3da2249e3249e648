"""Complex eigenmodes of the shaft on fractional bearings, eqs. (17)-(18):

    (-λ_r M + K_shaft + K*_supp(ω_r)) Φ_r = 0,
    K*_supp(ω) = Σ_j (k_j + c_j (iω)^α_j) e_j e_jᵀ,
    ω_r = Re √λ_r,   η_r = Im λ_r / Re λ_r.

Method.  In the undamped modal basis (K_shaft + Σ k_j e_j e_jᵀ, M), with
eigenvalues λ0_i and bearing rows U (2 × N), the damped problem is
diag(λ0) + Uᵀ D(ω) U with D = diag(c_j (iω)^α_j): a diagonal plus a rank-2
term.  For fixed ω its eigenvalues are the roots of the 2×2 secular
determinant det(I + D Σ_i u_i u_iᵀ / (λ0_i - λ)), O(N) per evaluation; the
pole at λ0_r is removed analytically (matrix determinant lemma) so the root
near mode r is found by a complex secant iteration.  The outer condition
ω = Re √λ(ω) is solved by a secant iteration on ω (fixed-point iteration
alone stalls at heavy damping).  Everything is exact: no modal truncation.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np

from .shaft import Shaft


@dataclass(frozen=True)
class ComplexMode:
    lam: complex            # λ_r
    omega: float            # ω_r = Re √λ_r (rad/s)
    loss_factor: float      # η_r = Im λ_r / Re λ_r
    shape: np.ndarray       # complex Φ_r (N,), largest component = 1
    iterations: int         # outer (ω) iterations
    residual: float         # normwise backward error of (17) at ω_r
    omega_undamped: float   # ω of the undamped mode it continues from
    rigid_body: bool = False  # λ = ω = 0: nothing holds the shaft in this mode (η reported as 0)
    pole: complex | None = None  # true pole s_r (Im > 0) of det(M s² + K + Σ(k + c s^α) e eᵀ); None if not oscillatory
    real_poles: tuple = ()       # the real poles found instead (overdamped or rigid-body modes)
    omega_error: float = 0.0     # estimated absolute error of ω_r (rad/s): iteration + basis

    @property
    def w_real(self) -> np.ndarray:
        """Real part of the transverse displacement, normalised to max |.| = 1."""
        w = self.shape[0::2].real
        mx = np.max(np.abs(w))
        return w / mx if mx > 0 else w

    @property
    def w_phase(self) -> np.ndarray:
        """Phase (rad) of the transverse displacement along the shaft."""
        return np.angle(self.shape[0::2])


@dataclass(frozen=True)
class ModalResults:
    modes: tuple
    elapsed_s: float = 0.0
    # every true pole (Im s > 0) below the band top, by the complete search of
    # core.allpoles, and that search's region and proof; a pole that no mode
    # continues to (a bearing's own, heavily damped) is here and in no mode
    poles: tuple = ()
    poles_search: dict | None = None

    @property
    def omega(self) -> np.ndarray:
        return np.array([m.omega for m in self.modes])

    @property
    def loss_factor(self) -> np.ndarray:
        return np.array([m.loss_factor for m in self.modes])

    @property
    def lam(self) -> np.ndarray:
        return np.array([m.lam for m in self.modes])

    # the eigenmodes topic's columns.  pole_re/pole_im: the true pole s_r when
    # pole_oscillatory = 1; otherwise the first real pole found (rigid body:
    # 0) and pole_im = 0.  Never NaN.
    FIELDS = ("omega", "loss_factor", "lambda_re", "lambda_im", "iterations", "residual", "rigid_body",
              "pole_re", "pole_im", "pole_oscillatory")

    def columns(self) -> np.ndarray:
        """One row per mode, the columns of ``FIELDS``."""
        def pole(m):
            if m.pole is not None:
                return m.pole.real, m.pole.imag, 1.0
            return (m.real_poles[0] if m.real_poles else 0.0), 0.0, 0.0
        return np.array([[m.omega, m.loss_factor, m.lam.real, m.lam.imag, m.iterations, m.residual,
                          float(m.rigid_body), *pole(m)] for m in self.modes], float).reshape(-1, len(self.FIELDS))

    def as_dict(self, shapes: bool = True) -> dict:
        out = []
        for i, m in enumerate(self.modes):
            d = {"mode": i + 1, "omega": m.omega, "frequency_hz": m.omega / (2 * math.pi),
                 "loss_factor": m.loss_factor, "lambda": [m.lam.real, m.lam.imag],
                 "iterations": m.iterations, "residual": m.residual,
                 "omega_undamped": m.omega_undamped, "rigid_body": m.rigid_body,
                 "omega_error": m.omega_error,
                 "pole": None if m.pole is None else [m.pole.real, m.pole.imag],
                 "real_poles": list(m.real_poles)}
            if shapes:
                d["w_real"] = m.w_real.tolist()
                d["w_phase"] = m.w_phase.tolist()
            out.append(d)
        return {"modes": out, "elapsed_s": self.elapsed_s, "poles": [[p.real, p.imag] for p in self.poles],
                "poles_search": self.poles_search}


def _d_of(shaft: Shaft, omega: float) -> np.ndarray:
    """Damper part of K*_supp at the real frequency ω: c_j (iω)^α_j (springs are in the basis)."""
    return _d_at(shaft, 1j * omega)


def _det_adj(A: np.ndarray):
    """det(A) and adj(A) of a small B × B matrix (B = number of bearings),
    by cofactors, so that adj stays defined where A is singular.  B ≤ 2
    (the common cases) in closed form: this runs in the inner iteration."""
    B = A.shape[0]
    if B == 1:
        return A[0, 0], np.ones((1, 1), A.dtype)
    if B == 2:
        return (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0],
                np.array([[A[1, 1], -A[0, 1]], [-A[1, 0], A[0, 0]]]))
    adj = np.empty_like(A)
    for i in range(B):
        for j in range(B):
            minor = np.delete(np.delete(A, j, axis=0), i, axis=1)
            adj[i, j] = (-1) ** (i + j) * np.linalg.det(minor)
    return A[0] @ adj[:, 0], adj


class _Secular:
    """The damped problem in the undamped basis: diag(λ0) + U D Uᵀ, a
    diagonal plus a rank-B term (B bearings, D = their damper stiffnesses)."""

    def __init__(self, lam0, U):
        self.lam0 = lam0
        self.U = U           # (N, B): row i = u_i, mode i at the bearings
        B = U.shape[1]
        self.B = B
        # u_i u_iᵀ flattened: G = Σ u_i u_iᵀ/(λ0_i - λ) is one product with them
        self.P = (U[:, :, None] * U[:, None, :]).reshape(-1, B * B)
        self.eye = np.eye(B)

    def f(self, lam, d, r):
        """δ det(I + D G) with the λ0_r pole removed (δ = λ0_r - λ),
        G = Σ_{i≠r} u_i u_iᵀ/(λ0_i - λ).  By the matrix determinant lemma
        δ det(A + D u_r u_rᵀ/δ) = δ det A + u_rᵀ adj(A) D u_r, A = I + D G."""
        delta = self.lam0 - lam
        delta[r] = np.inf                         # excludes mode r from G
        B = self.B
        A = self.eye + d[:, None] * ((1.0 / delta) @ self.P).reshape(B, B)
        u = self.U[r]
        det, adj = _det_adj(A)
        return det * (self.lam0[r] - lam) + u @ adj @ (d * u)

    def root(self, lam_start, d, r, tol=1e-14, maxit=60):
        x0 = lam_start
        x1 = lam_start * (1 + 1e-6) + 1e-9 * (abs(lam_start) + 1.0) * 1j
        f0, f1 = self.f(x0, d, r), self.f(x1, d, r)
        for _ in range(maxit):
            if f1 == f0:
                break
            x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
            x0, f0 = x1, f1
            x1, f1 = x2, self.f(x2, d, r)
            if abs(x1 - x0) <= tol * max(abs(x1), 1e-30):
                break
        return x1

    def vector(self, lam, d, r):
        """Null vector in modal coordinates: x_i = -u_i·ξ / (λ0_i - λ)."""
        U, lam0 = self.U, self.lam0
        delta = lam0 - lam
        if np.all(d == 0):
            x = np.zeros(lam0.size, complex)
            x[r] = 1.0
            return x
        G = (U.T / delta) @ U
        M2 = np.eye(self.B) + d[:, None] * G
        xi = np.linalg.svd(M2)[2][-1].conj()       # null vector of I + D G
        return -(U @ xi) / delta


def complex_modes(shaft: Shaft, n_modes: int = 10, rtol: float = 1e-10,
                  start: ModalResults | None = None, max_iter: int = 100) -> ModalResults:
    """First ``n_modes`` complex modes of (17), each to relative ``rtol`` in ω.

    ``start``: a previous solution (other bearing parameters) to continue
    from, so that modes keep their identity as α, k or c change.
    """
    import time
    t0 = time.perf_counter()
    for j, b in enumerate(shaft.bearings):
        if b.alpha == 0 and b.c > 0:   # c D^0 is a spring c: it belongs in the basis
            shaft = shaft.with_bearing(j, k=b.k + b.c, c=0.0)
    lam0, Phi0 = shaft.undamped_modes()
    N = lam0.size
    n_modes = int(n_modes)
    if not 1 <= n_modes <= N:
        raise ValueError(f"n_modes must be in [1, {N}], got {n_modes}")
    n_rigid = rigid_body_count(shaft)
    if n_rigid:
        lam0 = lam0.copy()
        lam0[:n_rigid] = 0.0        # exactly: numerically they come out at ±1e-9
    U = Phi0[shaft.bearing_dofs, :].T.copy()
    sec = _Secular(lam0, U)
    modes = []
    for r in range(n_modes):
        if r < n_rigid:
            # Nothing holds the shaft statically in this mode and the dampers
            # vanish at ω = 0 (α > 0): λ = 0, ω = 0 is the root of (17).
            # η = Im λ / Re λ is 0/0 there; it is reported as 0 and flagged.
            modes.append((r, 0j, 0.0, 0))
            continue
        lam_guess = complex(start.modes[r].lam) if start is not None and r < len(start.modes) else complex(lam0[r])
        try:
            lam, omega, it = _solve_mode(shaft, sec, r, lam_guess, rtol, max_iter)
        except ArithmeticError:
            lam, omega, it = _continuation(shaft, sec, r, rtol, max_iter)
        modes.append((r, lam, omega, it))
    # identity check: two modes converging to one root → continue in damping
    lams = np.array([m[1] for m in modes])
    for i in range(n_rigid, len(modes)):
        if np.any(np.abs(lams[:i] - lams[i]) < 1e-8 * abs(lams[i]) + 1e-12):
            r = modes[i][0]
            lam, omega, it = _continuation(shaft, sec, r, rtol, max_iter)
            modes[i] = (r, lam, omega, it)
            lams[i] = lam
    out, roots = [], []
    Kshaft, M = shaft.K_shaft, shaft.M
    nK, nM = np.linalg.norm(Kshaft, 1) + shaft.k.max(), np.linalg.norm(M, 1)
    for r, lam, omega, it in modes:
        if r < n_rigid:
            phi = Phi0[:, r].astype(complex)      # the rigid-body shape itself
        else:
            x = sec.vector(lam, _d_of(shaft, omega), r)
            phi = Phi0 @ x
        phi = phi / phi[np.argmax(np.abs(phi))]
        Kstar = Kshaft.astype(complex)
        Kstar[shaft.bearing_dofs, shaft.bearing_dofs] += np.array(
            [b.support_stiffness(omega) for b in shaft.bearings])
        # normwise backward error of (17) (Tisseur 2000): ~1e-16 when exact
        resid = np.linalg.norm(Kstar @ phi - lam * (M @ phi), 1) / (
            (nK + abs(lam) * nM) * np.linalg.norm(phi, 1))
        eta = 0.0 if r < n_rigid else lam.imag / lam.real
        roots.append(None if r < n_rigid else true_pole(shaft, sec, r, lam))
        err = 0.0 if r < n_rigid else _omega_error(shaft, sec, r, lam, omega)
        mode = ComplexMode(lam, omega, eta, phi, it, float(resid), math.sqrt(lam0[r]), r < n_rigid,
                           omega_error=err)
        if not (math.isfinite(omega) and math.isfinite(eta) and np.all(np.isfinite(phi))):
            raise ArithmeticError(f"mode {r + 1}: no finite solution of (17) was found "
                                  f"(omega = {omega!r}, loss factor = {eta!r})")
        out.append(mode)
    out = [replace(m, pole=pole, real_poles=reals)
           for m, (pole, reals) in zip(out, _assign_poles(shaft, roots, n_rigid))]
    every, search = _every_pole(shaft, out)
    return ModalResults(tuple(out), time.perf_counter() - t0, every, search)


def _every_pole(shaft: Shaft, modes: list):
    """Every true pole below the band of ``modes`` (1.2 × the highest of
    their ω_r and poles): :func:`.allpoles.all_poles` on the shaft, checked
    by the argument principle."""
    from .allpoles import all_poles
    top = max([m.omega for m in modes] + [m.pole.imag for m in modes if m.pole is not None] + [1.0])
    found = all_poles(shaft.system(), omega_max=1.2 * top)
    search = {"omega_min": found.omega_min, "omega_top": found.omega_top, "sigma": found.sigma,
              "count": found.count, "complete": found.complete}
    own = [m.pole for m in modes if m.pole is not None]      # the modes' own, refined in the modal basis
    every = []
    for p in found.poles:
        near = [q for q in own if abs(q - p) <= 1e-6 * abs(p)]
        every.append(complex(near[0] if near else p))
    return tuple(every), search


def _d_at(shaft: Shaft, s: complex) -> np.ndarray:
    """Damper part of the support stiffness at complex s: c_j s^α_j
    (principal branch, the cut on the negative real axis)."""
    return np.array([b.c * complex(s) ** b.alpha if b.c > 0 else 0j for b in shaft.bearings])


def true_pole(shaft: Shaft, sec: "_Secular", r: int, lam_r: complex, tol: float = 1e-14):
    """The true pole of mode r: the root of det(M s² + K + Σ (k + c s^α) e eᵀ)
    near s = i √λ_r on the principal sheet, by a secant iteration on the
    secular determinant with λ = -s² and the dampers evaluated at s itself
    (not at iω as in (17)).  Returns s (Im s > 0) for an oscillatory mode;
    a real s when the iteration lands on the real axis (an overdamped mode;
    see :func:`_viscous_real_poles`); None when it does not converge."""
    def F(s):
        return sec.f(-s * s, _d_at(shaft, s), r)

    x0 = 1j * np.sqrt(complex(lam_r))         # λ ≈ -s²; principal root: Im x0 ≥ 0
    x1 = x0 * (1 + 1e-7) + 1e-9 * abs(x0) * 1j
    f0, f1 = F(x0), F(x1)
    with np.errstate(all="ignore"):
        for _ in range(80):
            if f1 == f0 or not np.isfinite(f1):
                break
            x0, x1, f0 = x1, x1 - f1 * (x1 - x0) / (f1 - f0), f1
            f1 = F(x1)
            if abs(x1 - x0) <= tol * abs(x1):
                break
    if not (np.isfinite(x1) and abs(x1 - x0) <= 1e-10 * abs(x1)):
        return None
    return complex(x1.real, abs(x1.imag)) if abs(x1.imag) > 1e-9 * abs(x1) else float(x1.real)


def _viscous_real_poles(shaft: Shaft) -> np.ndarray:
    """All real poles of a shaft with viscous bearings (α = 1): the real
    eigenvalues of the linearised quadratic eigenproblem, ascending in |s|."""
    ev = np.linalg.eigvals(shaft.viscous_state_matrix())
    real = ev[np.abs(ev.imag) <= 1e-9 * np.abs(ev)].real
    return real[np.argsort(np.abs(real))]


def _assign_poles(shaft: Shaft, found: list, n_rigid: int):
    """(pole or None, real poles) per mode.  Oscillatory poles are the secant
    roots; for viscous bearings the overdamped modes share out the real poles
    of the quadratic eigenproblem, two each (the one the secant found
    first), so that two modes never report the same pair; and a complex
    root two secants both reached is given to the first mode only.  With α < 1 a
    real root would lie on the branch cut: not a pole, none is reported."""
    out, seen = [], []
    for r, s in enumerate(found):
        if r < n_rigid:
            out.append((None, (0.0,)))
        elif isinstance(s, complex) and not any(abs(s - t) <= 1e-9 * abs(s) for t in seen):
            seen.append(s)
            out.append((s, ()))
        else:      # not oscillatory, or the root of a mode already given it: not found for this one
            out.append((None, ()))
    over = [r for r, s in enumerate(found) if r >= n_rigid and not isinstance(s, complex)]
    if not over or not np.all(shaft.alpha == 1.0):
        return out
    free = [x for x in _viscous_real_poles(shaft) if abs(x) > 1e-9 * max(1.0, abs(x))]
    for r in over:
        pair = []
        if free:                                    # the one its secant found, else the slowest left
            i = 0 if found[r] is None else int(np.argmin([abs(x - found[r]) for x in free]))
            pair.append(free.pop(i))
        if free and pair:                           # and its partner: the nearest in log|s|
            pair.append(free.pop(int(np.argmin([abs(math.log(abs(x) / abs(pair[0]))) for x in free]))))
        out[r] = (None, tuple(sorted(pair)))
    return out


def rigid_body_count(shaft: Shaft) -> int:
    """Rigid-body modes of the supported shaft: a free beam has two (bounce
    and rock); each support that resists a static displacement (a spring
    k > 0, or a damper with α = 0, which is a spring c) at its own node
    removes one, up to both."""
    static = {int(dof) for dof, b in zip(shaft.bearing_dofs, shaft.bearings)
              if b.k > 0 or (b.alpha == 0 and b.c > 0)}
    return max(0, 2 - len(static))


def _omega_error(shaft, sec, r, lam, omega) -> float:
    """Error estimate of ω_r: what is left of the fixed point ω = Re √λ(ω),
    plus the undamped basis (eigenvalues refined to ~1e-15; the bearing rows
    u_i carry the vectors' error δ, and the damper shift λ - λ0_r scales as
    u², so δλ ≈ 2 δ |λ - λ0_r|), plus rounding."""
    lam_chk = sec.root(lam, _d_of(shaft, omega), r)
    iteration = abs(_omega_of(lam_chk) - omega)
    delta = float(shaft.vector_error[r])          # set with the basis by undamped_modes()
    basis = 2.0 * delta * abs(lam - sec.lam0[r]) / (2.0 * max(omega, 1e-300))
    return float(iteration + basis + 4e-16 * omega)


def _omega_of(lam: complex) -> float:
    return float(np.sqrt(complex(lam)).real)   # principal root: Re ≥ 0


def _solve_mode(shaft, sec, r, lam_guess, rtol, max_iter, scale=1.0):
    """Secant on g(ω) = Re√λ(ω) - ω, λ(ω) the secular root near mode r."""
    def lam_of(omega, guess):
        return sec.root(guess, scale * _d_of(shaft, omega), r)

    w0 = _omega_of(lam_guess)
    lam_a = lam_of(w0, lam_guess)
    g0 = _omega_of(lam_a) - w0
    if abs(g0) <= rtol * max(w0, 1e-300):
        return lam_a, _omega_of(lam_a), 1
    w1 = w0 + g0                     # one fixed-point step to start the secant
    lam_b = lam_of(w1, lam_a)
    g1 = _omega_of(lam_b) - w1
    it = 2
    while abs(g1) > rtol * max(abs(w1), 1e-300) and it < max_iter:
        if g1 == g0:
            break
        w2 = w1 - g1 * (w1 - w0) / (g1 - g0)
        if not w2 > 0:
            w2 = 0.5 * w1
        w0, g0 = w1, g1
        w1 = w2
        lam_b = lam_of(w1, lam_b)
        g1 = _omega_of(lam_b) - w1
        it += 1
    if abs(g1) > rtol * max(abs(w1), 1e-300):
        raise ArithmeticError(f"mode {r + 1}: ω iteration did not converge ({it} iterations)")
    return lam_b, _omega_of(lam_b), it


def _continuation(shaft, sec, r, rtol, max_iter):
    """Follow mode r from the undamped problem as the dampers are ramped in."""
    lam = complex(sec.lam0[r])
    total = 0
    for s in np.geomspace(1e-3, 1.0, 25):
        lam, omega, it = _solve_mode(shaft, sec, r, lam, rtol, max_iter, scale=s)
        total += it
    return lam, omega, total
