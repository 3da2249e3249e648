"""Fractional operators: Grünwald–Letnikov (GL) coefficients and derivatives,
the two history representations used by the integrators, and the
Mittag-Leffler function used as an independent reference.

Paper: Zarraga et al., Symmetry 2019, 11, 1499, eqs. (12)-(14).

Conventions
-----------
``g[j] = A_{j+1}`` is the GL weight of lag ``j`` (``g[0] = 1``), so that

    D^α f(t_n) ≈ Δt^(-α) Σ_{j=0}^{n} g[j] f(t_{n-j})            (14)

Applied to ``f`` itself this approximates the Riemann–Liouville derivative;
applied to ``f - f(0)`` it approximates the Caputo derivative (they differ
by ``f(0) t^(-α) / Γ(1-α)``).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math

import numpy as np
from scipy import special

from .choices import GL_FORMS, check_choice


def check_alpha(alpha: float, name: str = "alpha") -> float:
    """Return ``alpha`` as float, or raise ValueError naming the argument."""
    a = float(alpha)
    if not math.isfinite(a) or a < 0.0 or a > 1.0:
        raise ValueError(f"{name} must be a real number in [0, 1], got {alpha!r}")
    return a


def gl_coefficients(alpha: float, n: int) -> np.ndarray:
    """GL weights ``g[j] = A_{j+1}``, j = 0..n-1, by the recursion (12)-(13).

    A_1 = 1, A_{j+1} = (j - α - 1)/j · A_j.  For 0 < α < 1 the weights after
    the first are negative, decay like j^(-1-α) and sum (over all j) to 0.
    """
    alpha = check_alpha(alpha)
    if n <= 0:
        return np.zeros(0)
    j = np.arange(1, n, dtype=float)
    factors = (j - alpha - 1.0) / j
    return np.concatenate(([1.0], np.cumprod(factors)))


def gl_derivative(f, dt: float, alpha: float, form: str = "caputo") -> np.ndarray:
    """Fractional derivative of order ``alpha`` of samples ``f[n] = f(n Δt)``.

    Parameters
    ----------
    f : array_like, shape (n,)
        Samples on a uniform grid starting at t = 0.
    dt : float
        Grid spacing Δt (s).
    alpha : float
        Order, 0 ≤ α ≤ 1.
    form : {"caputo", "riemann_liouville"}
        Caputo applies (14) to ``f - f[0]``, Riemann–Liouville to ``f``.

    Returns
    -------
    ndarray, shape (n,)
        D^α f at every sample, first order accurate in Δt. O(n log n) (FFT).
    """
    check_choice("form", form, GL_FORMS)
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    f = np.asarray(f, dtype=float)
    if form == "caputo":
        f = f - f[0]
    g = gl_coefficients(alpha, f.size)
    from scipy.signal import fftconvolve

    return fftconvolve(g, f)[: f.size] * dt ** (-alpha)


# ---------------------------------------------------------------------------
# Histories of the fractional damper.
#
# The integrators need, at every step, the lagged part of the GL sum of a
# scalar signal z (a bearing's relative displacement):
#     lagged(n) = Σ_{j=1}^{n} g[j] z[n+1-j]      (the sum in eq. (22))
# FullGLHistory keeps every sample (exact, O(n) per step); SOEHistory keeps
# a short exact window plus a sum of exponentials for the tail (O(1)).
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SOEKernel:
    """Sum-of-exponentials approximation of the GL tail weights.

    For lags j > ``window``: g[j] ≈ Σ_l weights[l] · exp(-rates[l] · j).

    It comes from the exact Laplace representation of the GL weights,

        g[j] = -sin(πα)/π ∫_0^∞ e^{-s j} e^{s α} (1 - e^{-s})^α ds,

    (a Beta integral; valid for j ≥ 1), discretised with the trapezoidal rule
    in x = ln s, which converges exponentially in the node spacing.  The rates
    do not depend on α, so a change of α only changes the weights and the
    stored history stays valid.
    """

    alpha: float
    window: int
    rates: np.ndarray
    weights: np.ndarray
    max_lag: int
    rel_error: float  # max |g - ĝ| / |g| measured over lags (window, max_lag]


@lru_cache(maxsize=8)
def _soe_rates(window: int, max_lag: int, h: float) -> np.ndarray:
    # Upper end: e^{-s (window+1)} below 1e-17.  Lower end: the part of the
    # integral below s_min is (s_min j)^(1+α)/Γ(2+α) relative, < 1e-10 at
    # j = max_lag even for α → 0.
    x_hi = math.log(40.0 / (window + 1))
    x_lo = math.log(1e-10 / max_lag)
    n = int(math.ceil((x_hi - x_lo) / h)) + 1
    return np.exp(np.linspace(x_lo, x_hi, n))


def soe_kernel(alpha: float, window: int = 16, max_lag: int = 10**9,
               node_spacing: float = 0.45) -> SOEKernel:
    """Build the sum-of-exponentials tail of the GL weights for order α.

    ``node_spacing`` (in ln s) sets the accuracy: the trapezoidal error is
    about exp(-π²/h); 0.45 gives ~1e-9 relative on every lag up to
    ``max_lag`` (1e9 steps = 11.6 days at 1 kHz).  Beyond ``max_lag`` the
    approximation still decays, only faster than the true weights.
    """
    alpha = check_alpha(alpha)
    s = _soe_rates(int(window), int(max_lag), float(node_spacing))
    x = np.log(s)
    h = x[1] - x[0]
    # trapezoid in x: ds = s dx; end weights halved
    trap = np.full(s.size, h)
    trap[0] *= 0.5
    trap[-1] *= 0.5
    with np.errstate(divide="ignore"):
        integrand = s * np.exp(s * alpha) * (-np.expm1(-s)) ** alpha
    weights = -math.sin(math.pi * alpha) / math.pi * trap * integrand
    rel = _soe_rel_error(alpha, window, max_lag, s, weights)
    return SOEKernel(alpha, int(window), s, weights, int(max_lag), rel)


def _soe_rel_error(alpha, window, max_lag, s, w) -> float:
    if alpha in (0.0, 1.0):
        return 0.0  # g[j] = 0 for j ≥ 2 exactly, and so are the weights
    lags = np.unique(np.concatenate((
        np.arange(window + 1, window + 200),
        np.geomspace(window + 200, max_lag, 400).astype(np.int64))))
    exact = gl_weight(alpha, lags)
    approx = np.exp(-np.outer(lags, s)) @ w
    return float(np.max(np.abs(approx - exact) / np.abs(exact)))


def gl_weight(alpha: float, j) -> np.ndarray:
    """g[j] = Γ(j-α) / (Γ(-α) Γ(j+1)) for arbitrary (large) lags j ≥ 1."""
    j = np.asarray(j, dtype=float)
    # Γ(j-α)/Γ(j+1) = 1/poch(j-α, 1+α); poch stays accurate for huge j,
    # where a difference of log-gammas would lose ~1e-6 relative at j = 1e9.
    return -alpha / special.gamma(1.0 - alpha) / special.poch(j - alpha, 1.0 + alpha)


class FullGLHistory:
    """Exact GL history of B scalar signals, every sample stored.

    Cost per step and storage grow linearly with the step number: the
    reference against which the bounded history is measured.
    """

    def __init__(self, alphas, z0):
        self.alphas = np.array(alphas, dtype=float)
        B = self.alphas.size
        self._z = np.zeros((B, 1024))
        self._z[:, 0] = z0
        self._n = 1  # number of stored samples z[0..n-1]
        self._g = np.vstack([gl_coefficients(a, 1025) for a in self.alphas])

    def set_alpha(self, b: int, alpha: float) -> None:
        self.alphas[b] = alpha
        self._g[b] = gl_coefficients(alpha, self._g.shape[1])

    def take_weights(self, other: "FullGLHistory") -> None:
        """The orders of ``other`` (the stored samples kept)."""
        for b, a in enumerate(other.alphas):
            if a != self.alphas[b]:
                self.set_alpha(b, a)

    def lagged(self) -> np.ndarray:
        """Σ_{j=1}^{n} g[j] z[n-j]  (n = samples stored; lag 1 = newest)."""
        n = self._n
        zr = self._z[:, n - 1::-1] if n > 0 else self._z[:, :0]
        return np.einsum("bj,bj->b", self._g[:, 1:n + 1], zr)

    def snapshot(self):
        return self._n   # samples past n are simply overwritten later

    def restore(self, n) -> None:
        self._n = n

    def push(self, z) -> None:
        if self._n == self._z.shape[1]:
            cap = 2 * self._n
            self._z = np.hstack((self._z, np.zeros_like(self._z)))
            self._g = np.vstack([gl_coefficients(a, cap + 1) for a in self.alphas])
        self._z[:, self._n] = z
        self._n += 1

    @property
    def size(self) -> int:
        """Stored samples per signal."""
        return self._n

    def nbytes(self) -> int:
        return self._z.nbytes + self._g.nbytes


class SOEHistory:
    """Bounded GL history: exact last ``window`` lags + sum of exponentials.

    Storage is B × (window + L) numbers whatever the run length; the error on
    ``lagged()`` is at most ``rel_error · max|z|`` (since Σ_{j≥1}|g[j]| = 1).
    """

    def __init__(self, alphas, z0, window: int = 16, max_lag: int = 10**9,
                 node_spacing: float = 0.45):
        self.alphas = np.array(alphas, dtype=float)
        self._opts = (int(window), int(max_lag), float(node_spacing))
        self.kernels = [soe_kernel(a, *self._opts) for a in self.alphas]
        rates = self.kernels[0].rates
        B, K, L = self.alphas.size, int(window), rates.size
        self.window = K
        self.decay = np.exp(-rates)                    # e^{-s}
        self.entry = np.exp(-rates * (K + 1))          # e^{-s (K+1)}
        self.W = np.zeros((B, K))                      # W[:, i] = z at lag i+1
        self.W[:, 0] = z0
        self.S = np.zeros((B, L))
        self._refresh_weights()
        self._n = 1
        self.max_abs = np.abs(np.asarray(z0, dtype=float)) * np.ones(B)

    def _refresh_weights(self):
        K = self.window
        self.g_win = np.vstack([gl_coefficients(a, K + 1)[1:] for a in self.alphas])
        self.w_soe = np.vstack([k.weights for k in self.kernels])

    def set_alpha(self, b: int, alpha: float) -> None:
        self.alphas[b] = alpha
        self.kernels[b] = soe_kernel(alpha, *self._opts)
        self._refresh_weights()

    def take_weights(self, other: "SOEHistory") -> None:
        """The orders and weights of ``other``, a history of the same options
        (the same window and rates): the window and tail sums kept."""
        if other._opts != self._opts or other.alphas.size != self.alphas.size:
            raise ValueError("take_weights: the other history has other options")
        self.alphas = other.alphas.copy()
        self.kernels = list(other.kernels)
        self.g_win, self.w_soe = other.g_win, other.w_soe

    def lagged(self) -> np.ndarray:
        return self.lagged_of(self.W, self.S)

    def lagged_of(self, W, S):
        """Σ_j g[j] z[n-j] of a window W (B, K, ...) and tail S (B, L, ...):
        also for stacks of states (trailing axes), as the propagator needs."""
        ex = (slice(None), slice(None)) + (None,) * (W.ndim - 2)
        return (self.g_win[ex] * W).sum(1) + (self.w_soe[ex] * S).sum(1)

    def shifted(self, W, S, z):
        """(W, S) one step later with the new sample z (B, ...): the sample
        leaving the window enters the exponential tail at lag K+1."""
        ex = (None, slice(None)) + (None,) * (W.ndim - 2)
        S1 = self.decay[ex] * S + self.entry[ex] * W[:, -1:]
        return np.concatenate((z[:, None], W[:, :-1]), axis=1), S1

    def pack(self) -> np.ndarray:
        """The window and the tail as one vector (W row by row, then S): the
        history's part of an affine state."""
        return np.concatenate((self.W.ravel(), self.S.ravel()))

    def unpack(self, X, n_pushed: int, zmax) -> None:
        """The history from a vector of :meth:`pack`'s layout, ``n_pushed``
        samples later, ``zmax`` the largest |z| among them (the error bound's)."""
        B, K = self.W.shape
        self.W = np.array(X[:B * K]).reshape(B, K)
        self.S = np.array(X[B * K:]).reshape(B, -1)
        self._n += int(n_pushed)
        self.max_abs = np.maximum(self.max_abs, zmax)

    def snapshot(self):
        # W, S and max_abs are replaced by every push, never changed in place
        return (self.W, self.S, self._n, self.max_abs)

    def restore(self, snap) -> None:
        self.W, self.S, self._n, self.max_abs = snap

    def push(self, z) -> None:
        z = np.asarray(z, dtype=float)
        self.W, self.S = self.shifted(self.W, self.S, z)
        self._n += 1
        self.max_abs = np.maximum(self.max_abs, np.abs(z))

    @property
    def size(self) -> int:
        return self.W.shape[1] + self.S.shape[1]

    @property
    def rel_error(self) -> float:
        return max(k.rel_error for k in self.kernels)

    def error_bound(self) -> np.ndarray:
        """Bound on |lagged_soe - lagged_full| per signal (units of z):
        rel_error · Σ_{j>K}|g[j]| · max|z|.  The tail sum of the weights is
        |Σ_{j=0}^{K} g[j]| (for 0 < α < 1 every g[j], j ≥ 1, is negative and
        Σ_j g[j] = 0).  max|z| is the running maximum of the samples the
        stepping sees: every step when stepped one by one; with the
        propagator, every output step and the window at each block end."""
        tail = np.abs(1.0 + self.g_win.sum(axis=1))     # |g[0] + ... + g[K]|, g[0] = 1
        return self.rel_error * tail * self.max_abs

    def nbytes(self) -> int:
        return self.W.nbytes + self.S.nbytes


# ---------------------------------------------------------------------------
# Mittag-Leffler reference
# ---------------------------------------------------------------------------


def mittag_leffler_relaxation(alpha: float, t, lam: float = 1.0) -> np.ndarray:
    """y(t) = E_α(-λ t^α), the solution of the Caputo relaxation D^α y = -λ y,
    y(0) = 1, for 0 < α < 1.

    Uses the completely-monotone integral representation (Gorenflo–Mainardi)

        E_α(-τ^α) = ∫_0^∞ e^{-r τ} K_α(r) dr,
        K_α(r) = sin(απ)/π · r^{α-1} / (r^{2α} + 2 r^α cos(απ) + 1),

    with τ = λ^{1/α} t, integrated by adaptive quadrature: an evaluation
    independent of any GL discretisation.
    """
    alpha = check_alpha(alpha)
    if not 0.0 < alpha < 1.0:
        raise ValueError("mittag_leffler_relaxation needs 0 < alpha < 1")
    tau = np.atleast_1d(np.asarray(t, dtype=float)) * lam ** (1.0 / alpha)
    sa, ca = math.sin(alpha * math.pi), math.cos(alpha * math.pi)

    def kern(r, tt):
        ra = r ** alpha
        return math.exp(-r * tt) * sa / math.pi * ra / r / (ra * ra + 2 * ra * ca + 1)

    from scipy import integrate  # here: a plant never needs it, and it costs 0.4 s to import

    out = np.empty(tau.size)
    for i, tt in enumerate(tau):
        if tt == 0:
            out[i] = 1.0
            continue
        # split at r = 1 (kernel peak region) for robust quadrature
        a, _ = integrate.quad(kern, 0.0, 1.0, args=(tt,), limit=200,
                              epsabs=1e-13, epsrel=1e-11)
        b, _ = integrate.quad(kern, 1.0, np.inf, args=(tt,), limit=200,
                              epsabs=1e-13, epsrel=1e-11)
        out[i] = a + b
    return out.reshape(np.shape(t)) if np.ndim(t) else out[0]
