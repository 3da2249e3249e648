"""The 1-DOF fractional oscillator  m x'' + c D^α x + k x = F(t)   (1).

Poles (eqs. 5-6), time responses (eqs. 12-16), critical damping (sec. 2.2.2)
and an exact inverse-Laplace reference for the responses.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
import math

import numpy as np

from .choices import EXCITATIONS, SCHEMES, check_choice, check_number
from .fractional import check_alpha, gl_coefficients
from .newmark import NewmarkGL


@dataclass(frozen=True)
class OscillatorParams:
    """m (kg), c (N s^α/m), k (N/m), α: validated on construction."""

    m: float = 1.0
    c: float = 1.0
    k: float = 1.0
    alpha: float = 0.5

    def __post_init__(self):
        for name, allow_zero in (("m", False), ("c", True), ("k", True)):
            x = check_number(name, getattr(self, name), positive=not allow_zero, nonnegative=allow_zero)
            object.__setattr__(self, name, x)
        object.__setattr__(self, "alpha", check_alpha(self.alpha))

    @property
    def omega0(self) -> float:
        return math.sqrt(self.k / self.m)


def char_poly(p: OscillatorParams, s):
    """m s² + c s^α + k on the principal branch (5)."""
    s = np.asarray(s, dtype=complex)
    return p.m * s * s + p.c * s ** p.alpha + p.k


def _char_poly_ds(p, s):
    return 2 * p.m * s + p.c * p.alpha * s ** (p.alpha - 1)


# ---------------------------------------------------------------------------
# Poles
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class PoleResult:
    """Poles of (5).

    ``poles`` are the true roots of (5) on the principal branch (a conjugate
    pair for 0 < α < 1; two roots of the quadratic at α = 1; ±i√((k+c)/m) at
    α = 0).  ``r_roots`` are the 2q roots of the substituted polynomial (6),
    r = s^(1/q), with α ≈ p/q; ``r_true`` flags those with |arg r| < π/q;
    ``s_images`` = r^q are their images in the s plane.
    """

    params: OscillatorParams
    poles: np.ndarray
    omega_d: float
    decay_rate: float
    residual: float
    p: int
    q: int
    r_roots: np.ndarray
    r_true: np.ndarray
    s_images: np.ndarray
    newton_iterations: int
    centroids: tuple = field(default=(0j, 0j))

    def as_dict(self) -> dict:
        cpx = lambda z: [float(np.real(z)), float(np.imag(z))]  # noqa: E731
        return {
            "m": self.params.m, "c": self.params.c, "k": self.params.k,
            "alpha": self.params.alpha,
            "poles": [cpx(z) for z in self.poles],
            "omega_d": self.omega_d, "decay_rate": self.decay_rate,
            "residual": self.residual,
            "rational_alpha": [self.p, self.q],
            "r_roots": [cpx(z) for z in self.r_roots],
            "r_true": [bool(b) for b in self.r_true],
            "s_images": [cpx(z) for z in self.s_images],
            "centroids": [cpx(z) for z in self.centroids],
            "newton_iterations": self.newton_iterations,
        }


def poles(p: OscillatorParams, max_denominator: int = 24, tol: float = 1e-14) -> PoleResult:
    """Poles of m s² + c s^α + k = 0 for any α in [0, 1].

    α is approximated by p/q (denominator ≤ ``max_denominator``), the
    polynomial (6) m r^(2q) + c r^p + k in r = s^(1/q) is solved, the roots
    with |arg r| < π/q are mapped to s = r^q, and each is refined by Newton on
    (5) itself with the exact α.  ``residual`` is max |(5)| / (k + c + m).
    α = 0 and α = 1 are solved in closed form.
    """
    m, c, k, a = p.m, p.c, p.k, p.alpha
    scale = m + c + k
    frac = Fraction(a).limit_denominator(max_denominator)
    pp, q = frac.numerator, frac.denominator
    if pp == 0:
        pp, q = 0, 1
    coeffs = np.zeros(2 * q + 1)
    coeffs[0] = m
    coeffs[2 * q - pp] += c
    coeffs[-1] += k
    r = np.roots(coeffs)
    r_true = np.abs(np.angle(r)) < math.pi / q - 1e-12
    s_img = r ** q
    iters = 0
    if a == 0.0:
        w = math.sqrt((k + c) / m)
        roots = np.array([1j * w, -1j * w])
    elif a == 1.0:
        roots = np.roots([m, c, k]).astype(complex)
        roots = roots[np.argsort(-roots.imag)]
    else:
        start = s_img[r_true]
        start = start[start.imag >= 0]
        if start.size != 1:
            raise ArithmeticError(f"expected one true pole in the upper half plane, got {start.size}")
        s = complex(start[0])
        iters = 0
        while iters < 59:                 # Newton on (5); iters is reported
            iters += 1
            ds = complex(char_poly(p, s)) / complex(_char_poly_ds(p, s))
            s -= ds
            if abs(ds) <= tol * max(1.0, abs(s)):
                break
        roots = np.array([s, s.conjugate()])
    res = float(np.max(np.abs(char_poly(p, roots))) / scale)
    upper = roots[np.argmax(roots.imag)]
    omega_d = float(max(upper.imag, 0.0))
    decay = float(-np.max(roots.real)) if a == 1.0 and omega_d == 0 else float(-upper.real)
    left, right = r[r.real < 0], r[r.real >= 0]
    cent = (complex(left.mean()) if left.size else 0j, complex(right.mean()) if right.size else 0j)
    return PoleResult(p, roots, omega_d, decay, res, pp, q, r, r_true, s_img, iters, cent)


# ---------------------------------------------------------------------------
# Time responses
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Response:
    """x(t) sampled at t = n Δt, n = 0..n_steps."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    scheme: str
    excitation: str
    form: str
    order: float  # formal order of accuracy in Δt for this α and scheme


def _force_samples(excitation, n, dt, force):
    F = np.zeros(n + 1)
    if excitation == "impulse":
        F[0] = 1.0 / dt        # (15): unit area on 0 < t < Δt
    elif excitation == "step":
        F[:] = 1.0             # (16), right limit at t = 0
    elif excitation == "force":
        f = np.asarray(force, dtype=float)
        if f.ndim != 1 or f.size != n + 1 or not np.all(np.isfinite(f)):
            raise ValueError(f"force must be {n + 1} finite samples (t = 0..t_end), got shape {f.shape}")
        F[:] = f
    return F


def response(p: OscillatorParams, excitation: str = "ic", *, x0: float = 0.0, v0: float = 0.0,
             dt: float = 1e-3, t_end: float = 20.0, scheme: str = "newmark",
             form: str = "caputo", history: str = "full", force=None, substeps: int = 1) -> Response:
    """Time response of (1) to initial conditions, an impulse, a step, or a
    sampled force ``force[n] = F(n Δt)``.

    Schemes
    -------
    ``euler``: the paper's explicit scheme, forward Euler with the GL sum
    (14); first order, conditionally stable (Δt ≪ 1/ω).
    ``newmark``: the implicit Newmark–GL scheme used for the shaft
    (eqs. 19-22 with one DOF); unconditionally stable, first order for
    0 < α < 1 (the GL error), second order at α = 0 and α = 1.  The impulse
    (15) is applied as its limit, an initial velocity 1/m, since the
    trapezoidal rule would see only half of a one-sample force.

    ``form`` is ``caputo`` (history on x - x0, default) or
    ``riemann_liouville`` (GL on x itself).  ``substeps`` (``newmark``
    only): internal steps per Δt, the force F(t_{n+1}) held over each step.
    """
    check_choice("excitation", excitation, EXCITATIONS)
    check_choice("scheme", scheme, SCHEMES)
    x0, v0 = check_number("x0", x0), check_number("v0", v0)
    dt, t_end = check_number("dt", dt, positive=True), check_number("t_end", t_end, positive=True)
    n = int(round(t_end / dt))
    if n < 1 or n > 5_000_000:
        raise ValueError(f"t_end/dt must give 1..5e6 steps, got {n}")
    F = _force_samples(excitation, n, dt, force)
    if scheme == "euler":
        if substeps != 1:
            raise ValueError("substeps apply to the newmark scheme; euler is the paper's scheme as printed")
        x, v = _euler(p, F, x0, v0, dt, n, form)
    else:
        x, v = _newmark(p, F, x0, v0, dt, n, form, history, excitation, substeps)
    a = p.alpha
    order = 2.0 if (scheme == "newmark" and a in (0.0, 1.0)) else 1.0
    return Response(np.arange(n + 1) * dt, x, v, scheme, excitation, form, order)


def _euler(p, F, x0, v0, dt, n, form):
    x = np.empty(n + 1)
    v = np.empty(n + 1)
    x[0], v[0] = x0, v0
    g = gl_coefficients(p.alpha, n + 1)
    off = x0 if form == "caputo" else 0.0
    xt = np.empty(n + 1)  # x - offset, the GL argument
    dta = dt ** (-p.alpha)
    for i in range(n):
        xt[i] = x[i] - off
        d_alpha = dta * np.dot(g[:i + 1], xt[i::-1])   # (14)
        acc = (F[i] - p.k * x[i] - p.c * d_alpha) / p.m
        x[i + 1] = x[i] + dt * v[i]
        v[i + 1] = v[i] + dt * acc
    return x, v


def _newmark(p, F, x0, v0, dt, n, form, history, excitation, substeps=1):
    if excitation == "impulse":
        v0, F = v0 + 1.0 / p.m, np.zeros_like(F)
    ig = NewmarkGL([[p.m]], [[0.0]], [0], [p.k], [p.c], [p.alpha], dt,
                   u0=[x0], v0=[v0], F0=[F[0]], history=history, form=form, substeps=substeps)
    x = np.empty(n + 1)
    v = np.empty(n + 1)
    x[0], v[0] = x0, v0
    if excitation in ("ic", "impulse", "step") and history == "soe":
        rec = ig.advance(n, F[1:2] if n else None, record_dofs=[0])
        x[1:] = rec.u[:, 0]
        v[1:] = np.nan  # velocities are not recorded on the fast path
        return x, v
    for i in range(1, n + 1):
        if history == "soe":
            ig.advance(1, F[i:i + 1])    # the composed map: substeps at the cost of one step
        else:
            ig.step(F[i:i + 1])
        x[i], v[i] = ig.u[0], ig.v[0]
    return x, v


# ---------------------------------------------------------------------------
# Exact reference by inverse Laplace transform
# ---------------------------------------------------------------------------

def exact_response(p: OscillatorParams, t, excitation: str = "ic", x0: float = 0.0,
                   v0: float = 0.0) -> np.ndarray:
    """Exact (Caputo) response for 0 < α < 1 by inverting its Laplace transform:

        X(s) = [m (s x0 + v0) + c s^(α-1) x0 + F(s)] / (m s² + c s^α + k),

    F(s) = 1 (impulse) or 1/s (step).  The Bromwich integral is the residues
    at the conjugate pole pair plus the integral along the branch cut,
    x(t) = 2 Re[N(s_p) e^{s_p t} / P'(s_p)] + 1/π ∫_0^∞ e^{-rt} Im X(r e^{-iπ}) dr
    (+ 1/k for the step, from the circle around the branch point).
    Evaluated by adaptive quadrature: independent of any time stepping.
    """
    a = p.alpha
    if not 0.0 < a < 1.0:
        raise ValueError("exact_response needs 0 < alpha < 1 (closed forms exist at 0 and 1)")
    if excitation not in ("ic", "impulse", "step"):
        raise ValueError(f"excitation must be ic, impulse or step, got {excitation!r}")
    sp = poles(p).poles[0]
    if excitation == "impulse":
        v0 = v0 + 1.0 / p.m

    def num(s):
        n_ = p.m * (s * x0 + v0) + p.c * s ** (a - 1) * x0
        if excitation == "step":
            n_ = n_ + 1.0 / s
        return n_

    def X(s):
        return num(s) / (p.m * s * s + p.c * s ** a + p.k)

    def cut(r, tt):
        s = complex(-r, -0.0)  # lower side of the cut: arg s = -π
        return math.exp(-r * tt) * X(s).imag

    from scipy import integrate  # here: the plants never need it, and it costs 0.4 s to import

    res_coef = num(sp) / complex(_char_poly_ds(p, sp))
    t = np.atleast_1d(np.asarray(t, dtype=float))
    out = np.empty(t.size)
    for i, tt in enumerate(t):
        pole_part = 2.0 * (res_coef * np.exp(sp * tt)).real
        if tt == 0:
            out[i] = x0
            continue
        br = 0.0
        for lo, hi in ((0.0, 1.0), (1.0, np.inf)):
            val, _ = integrate.quad(cut, lo, hi, args=(tt,), limit=400, epsabs=1e-13, epsrel=1e-11)
            br += val
        out[i] = pole_part + br / math.pi + (1.0 / p.k if excitation == "step" else 0.0)
    return out


def viscous_response(p: OscillatorParams, t, excitation="ic", x0=0.0, v0=0.0) -> np.ndarray:
    """Closed-form response at α = 1 (any damping ratio)."""
    if p.alpha != 1.0:
        raise ValueError("viscous_response needs alpha == 1")
    t = np.asarray(t, dtype=float)
    m, c, k = p.m, p.c, p.k
    if excitation == "impulse":
        v0 = v0 + 1.0 / m
    xs = 1.0 / k if excitation == "step" else 0.0
    x0 = x0 - xs
    s1, s2 = np.roots([m, c, k]).astype(complex)
    if abs(s1 - s2) < 1e-12 * (abs(s1) + 1):
        s = s1.real
        return xs + (x0 + (v0 - s * x0) * t) * np.exp(s * t)
    A = (v0 - s2 * x0) / (s1 - s2)
    B = x0 - A
    return xs + (A * np.exp(s1 * t) + B * np.exp(s2 * t)).real


# ---------------------------------------------------------------------------
# Critical damping
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class CriticalDamping:
    """Smallest c whose impulse response does not change sign, if any."""

    m: float
    k: float
    alpha: float
    exists: bool
    c_critical: float | None
    c_searched_max: float
    reason: str

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _impulse_changes_sign(alpha, c_tilde, tol=1e-9):
    """Nondimensional test (m = k = 1): does the impulse response go negative?"""
    p = OscillatorParams(1.0, c_tilde, 1.0, alpha)
    pr = poles(p)
    w = max(abs(pr.poles[0]), 1.0)
    dt = (2 * math.pi / w) / 400.0
    # long enough to see the first half-oscillation after the main lobe
    n = int(min(12 * math.pi / (pr.omega_d if pr.omega_d > 0 else w) / dt, 400_000))
    ig = NewmarkGL([[1.0]], [[0.0]], [0], [1.0], [c_tilde], [alpha], dt,
                   v0=[1.0], history="soe")
    peak = 0.0
    chunk = 2000
    done = 0
    while done < n:
        rec = ig.advance(min(chunk, n - done), record_dofs=[0])
        x = rec.u[:, 0]
        peak = max(peak, float(x.max()))
        if x.min() < -tol * peak:
            return True
        done += x.size
    return False


def critical_damping(m: float = 1.0, k: float = 1.0, alpha: float = 1.0,
                     c_max_factor: float = 1e3, rtol: float = 1e-4) -> CriticalDamping:
    """Smallest c for which the impulse response keeps its sign (sec. 2.2.2).

    Works in the scaled problem σ² + c̃ σ^α + 1 (s = ω0 σ, c = c̃ k ω0^(-α)),
    scans c̃ geometrically up to ``c_max_factor`` and bisects the first sign
    change.  For small α no such c exists in the range: reported, not guessed.
    At α = 1 the classical value 2√(km) is returned exactly.
    """
    p = OscillatorParams(m, 0.0, k, alpha)
    if p.k <= 0:
        raise ValueError("k must be positive for critical damping")
    scale = p.k * p.omega0 ** (-p.alpha)
    if p.alpha == 1.0:
        return CriticalDamping(p.m, p.k, 1.0, True, 2 * math.sqrt(p.k * p.m), c_max_factor * scale,
                               "closed form 2√(km)")
    if p.alpha == 0.0:
        return CriticalDamping(p.m, p.k, 0.0, False, None, c_max_factor * scale,
                               "alpha = 0 is a pure spring: the response always oscillates")
    grid = np.geomspace(0.5, c_max_factor, 40)
    prev = None
    for ct in grid:
        if not _impulse_changes_sign(p.alpha, ct):
            lo, hi = (prev if prev is not None else 0.0), ct
            while hi - lo > rtol * hi:
                mid = 0.5 * (lo + hi)
                if _impulse_changes_sign(p.alpha, mid):
                    lo = mid
                else:
                    hi = mid
            return CriticalDamping(p.m, p.k, p.alpha, True, hi * scale, c_max_factor * scale,
                                   "bisection on the sign of the Newmark-GL impulse response")
        prev = ct
    return CriticalDamping(p.m, p.k, p.alpha, False, None, c_max_factor * scale,
                           f"the impulse response changes sign for every c up to {c_max_factor:g} k ω0^-α")
