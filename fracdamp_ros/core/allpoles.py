"""Every pole of a fractional second-order system in a band, and the
count that proves none is missing (docs/model.md, "Every pole").

The systems of this package (the planar shaft, the rotor at a speed) are

    D(s) q = 0,   D(s) = s² M + s C + K + Σ_j c_j s^{α_j} e_{d_j} e_{d_j}ᵀ,

M, C, K real (C holds the gyroscopics Ω G and any viscous damper, K the
springs), each fractional damper (0 < α_j < 1) acting on one DOF d_j, and
s^α on its principal branch (cut on the negative real axis).

Why a search from the undamped or viscous modes misses poles: a fractional
damper c s^α with a large c makes poles of its own (the bearing and the
mass beside it moving against c s^α, heavily damped), and the modes of the
viscous system linearised at a frequency converge, under Newton, to the
poles they sit next to, two of them to the same one, leaving the bearing
poles unvisited.  Nothing in the viscous picture says they exist.

The search here is complete by construction, then checked:

1. With every α_j = p_j/q for one q (exact when q <= ``Q_EXACT``), D is a
   matrix polynomial in r = s^{1/q}, of degree 2q; its companion
   linearisation has *every* root r, and the roots with |arg r| < π/q are
   the poles on the principal sheet (s = r^q).  The companion is formed in
   a basis of the lowest undamped modes plus the residual flexibility of
   the damped DOFs (so it is small: its roots are candidates), and every
   candidate is converged by Newton on the full D(s) itself.
2. Other α: the nearest α' = p/q with q <= ``Q_EXACT``, its poles, then
   each continued in α from α' to α (Newton at each step).
3. The check: the argument principle on the full det D(s) around the
   rectangle ω_min < Im s < ω_top, |Re s| < σ counts the zeros inside; the
   count must equal the number of poles found there.  If it does not, the
   basis grows (up to the full model, where step 1 is the exact companion
   of the whole system) and the search runs again; a result whose count
   still disagrees is returned with ``complete = False``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from scipy import linalg
from scipy.linalg import lapack

Q_EXACT = 6          # the largest common denominator taken as it is (companion size 2q × basis)
CONTINUATION_STEPS = 6


@dataclass
class FractionalSystem:
    """D(s) = s² M + s C + K + Σ_j c_j s^{α_j} e_{d_j} e_{d_j}ᵀ (see the module)."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    frac: tuple = ()          # ((dof, c, alpha), ...), 0 < alpha < 1, c != 0
    _band: object = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        frac = []
        C, K = np.array(self.C, float), np.array(self.K, float)
        for d, c, a in self.frac:
            d, c, a = int(d), float(c), float(a)
            if c == 0.0:
                continue
            if a == 1.0:
                C[d, d] += c
            elif a == 0.0:
                K[d, d] += c
            else:
                frac.append((d, c, a))
        self.C, self.K, self.frac = C, K, tuple(frac)
        self.M = np.asarray(self.M, float)
        self.N = self.M.shape[0]

    def with_alphas(self, alphas) -> FractionalSystem:
        """The same system with the fractional orders replaced (in order)."""
        return FractionalSystem(self.M, self.C, self.K, tuple((d, c, a) for (d, c, _), a in zip(self.frac, alphas)))

    @property
    def alphas(self) -> list:
        return [a for _, _, a in self.frac]

    def D(self, s: complex, out: np.ndarray | None = None) -> np.ndarray:
        """D(s), into ``out`` (complex N × N) when given."""
        s = complex(s)
        Mc, Cc, Kc = self._complex()
        D = np.multiply(Mc, s * s, out=out)
        D += s * Cc if out is None else np.multiply(Cc, s, out=self._tmp)
        D += Kc
        for d, c, a in self.frac:
            D[d, d] += c * s ** a
        return D

    def dD(self, s: complex, out: np.ndarray | None = None) -> np.ndarray:
        """dD/ds, into ``out`` when given."""
        s = complex(s)
        Mc, Cc, _Kc = self._complex()
        D = np.multiply(Mc, 2 * s, out=out)
        D += Cc
        for d, c, a in self.frac:
            D[d, d] += c * a * s ** (a - 1)
        return D

    def _complex(self):
        """M, C, K as complex arrays, made once (complex × complex needs no casting loop),
        and a scratch buffer for D and dD."""
        if getattr(self, "_mck", None) is None:
            self._mck = tuple(np.asarray(A, complex) for A in (self.M, self.C, self.K))
            self._tmp = np.empty((self.N, self.N), complex)
        return self._mck

    def phase(self, s) -> np.ndarray:
        """det D(s) / |det D(s)| at the points ``s``, from a banded LU (D is banded: FE)."""
        if self._band is None:
            self._band = _Band(self)
        return self._band.phase(s)


class _Band:
    """D(s) in LAPACK band storage, for its determinant's phase in O(N b²)."""

    def __init__(self, sys: FractionalSystem):
        P = (sys.M != 0) | (sys.C != 0) | (sys.K != 0)
        i, j = np.nonzero(P)
        self.kl = int(max(0, (i - j).max())) if len(i) else 0
        self.ku = int(max(0, (j - i).max())) if len(i) else 0
        N, kl, ku = sys.N, self.kl, self.ku
        rows = 2 * kl + ku + 1
        self.mats = []
        for A in (sys.M, sys.C, sys.K):
            ab = np.zeros((rows, N))
            for off in range(-kl, ku + 1):            # A[i, i + off] at ab[kl + ku - off, i + off]
                dg = np.diagonal(A, off)
                if off >= 0:
                    ab[kl + ku - off, off:] = dg
                else:
                    ab[kl + ku - off, :N + off] = dg
            self.mats.append(ab)
        self.mats_t = [np.ascontiguousarray(ab.T, dtype=complex) for ab in self.mats]   # complex: no casting loops
        self.frac = [(kl + ku, d, c, a) for d, c, a in sys.frac]
        self._buf = np.empty((N, rows), complex)
        self._tmp = np.empty((N, rows), complex)
        self.N = N
        self._identity = np.arange(N)

    def phase(self, s) -> np.ndarray:
        """det D / |det D| at each of the points ``s`` (NaN where D is singular).
        One point at a time in two small buffers: a large temporary costs
        more in fresh pages than its arithmetic (measured: 6x here)."""
        Mt, Ct, Kt = self.mats_t
        buf, tmp = self._buf, self._tmp
        k = self.kl + self.ku
        out = []
        for x in np.atleast_1d(np.asarray(s, complex)).tolist():
            np.multiply(Mt, x * x, out=buf)
            np.multiply(Ct, x, out=tmp)
            buf += tmp
            buf += Kt
            for row, d, c, a in self.frac:
                buf[d, row] += c * x ** a
            lu, piv, info = lapack.zgbtrf(buf.T, self.kl, self.ku, overwrite_ab=1)
            d = lu[k]
            z = np.prod(d / np.abs(d)) if info == 0 else np.nan
            if np.count_nonzero(piv != self._identity) % 2:
                z = -z
            out.append(z if np.isfinite(z) else np.nan)
        return np.array(out, complex)


def count_zeros(sys: FractionalSystem, omega_top: float, sigma: float, omega_min: float, hints=()) -> int:
    """The zeros of det D(s) in omega_min < Im s < omega_top, |Re s| < sigma,
    by the argument principle: the winding of det D along the rectangle's
    edges, sampled until no step turns its phase by more than π/4.  D is
    analytic there (the cut of s^α is the negative real axis, below).
    ``hints``: poles known to lie near the edges; the edge is sampled at
    their feet and one distance either side, so that two close poles
    cannot hide their turn between two samples."""
    corners = [complex(-sigma, omega_min), complex(sigma, omega_min), complex(sigma, omega_top),
               complex(-sigma, omega_top)]
    total = 0.0
    for a, b in zip(corners, corners[1:] + corners[:1]):
        ts = set(np.linspace(0.0, 1.0, 33))
        e = b - a
        for p in hints:                 # the foot of p on the edge, and one distance either side
            t = ((p - a) * e.conjugate()).real / abs(e) ** 2
            d = abs(((p - a) / e).imag)              # its distance, in edge lengths
            if -0.5 <= t <= 1.5 and d < 0.25:
                ts.update(x for x in (t - d, t, t + d, t - 3 * d, t + 3 * d) if 0.0 < x < 1.0)
        ts = sorted(ts)
        ph = list(sys.phase(a + np.array(ts) * e))
        i = 0
        while i < len(ts) - 1:
            d = np.angle(ph[i + 1] / ph[i]) if np.isfinite(ph[i] * ph[i + 1]) else math.pi
            if abs(d) > math.pi / 4 and ts[i + 1] - ts[i] > 1e-13:
                tm = 0.5 * (ts[i] + ts[i + 1])
                ts.insert(i + 1, tm)
                ph.insert(i + 1, sys.phase(a + tm * e)[0])
                continue
            total += d
            i += 1
    return int(round(total / (2 * math.pi)))


def rational_orders(alphas, q_max: int = Q_EXACT):
    """(q, [p_j], exact): every α_j = p_j/q for the smallest q <= q_max when
    one exists (exact), else the q <= q_max whose p_j/q are nearest."""
    if not alphas:
        return 1, [], True
    for q in range(1, q_max + 1):
        ps = [round(a * q) for a in alphas]
        if all(abs(a * q - p) <= 1e-12 * q for a, p in zip(alphas, ps)):
            return q, ps, True
    best = min(range(2, q_max + 1), key=lambda q: (max(abs(a - round(a * q) / q) for a in alphas), q))
    ps = [min(max(round(a * best), 1), best - 1) for a in alphas]     # keep 0 < α' < 1
    return best, ps, False


class ModalBasis:
    """The lowest undamped modes of (K_s, M) (K_s: K's symmetric part), M
    normalised, then the residual flexibility of the damped DOFs (what the
    modes left out of their static response), M-orthonormalised: the basis
    in which the companion's candidates are formed.  All N modes: the
    identity, up to a change of basis."""

    def __init__(self, sys: FractionalSystem):
        Ks = 0.5 * (sys.K + sys.K.T)
        lam, Phi = linalg.eigh(Ks, sys.M)
        self.lam, self.Phi = lam, Phi
        self.dofs = sorted({d for d, _c, _a in sys.frac})
        self.M = sys.M
        self._cache = {}

    def __call__(self, n_modes: int) -> np.ndarray:
        N = len(self.lam)
        n_modes = min(int(n_modes), N)
        if n_modes not in self._cache:
            T = self.Phi[:, :n_modes]
            if n_modes < N and self.dofs:
                hi = self.Phi[:, n_modes:]
                lam_hi = np.where(np.abs(self.lam[n_modes:]) > 0, self.lam[n_modes:], 1.0)
                R = hi @ (hi[self.dofs].T / lam_hi[:, None])       # Σ_{k > n} φ_k φ_kᵀ e_d / λ_k
                R -= T @ (T.T @ (self.M @ R))
                w, U = linalg.eigh(R.T @ self.M @ R)
                keep = w > 1e-12 * max(w.max(), 1e-300)
                if keep.any():
                    T = np.hstack([T, R @ (U[:, keep] / np.sqrt(w[keep]))])
            self._cache[n_modes] = T
        return self._cache[n_modes]


class _Reduced:
    """The polynomial in r = s^{1/q} in the basis T: P(r) = Σ_k A_k r^k."""

    def __init__(self, sys: FractionalSystem, T: np.ndarray, q: int, ps):
        n = T.shape[1]
        self.T, self.q = T, q
        self.cut = bool(sys.frac)       # no fractional damper: D is a polynomial, no branch cut
        A = [np.zeros((n, n)) for _ in range(2 * q + 1)]
        A[0] += T.T @ sys.K @ T
        A[q] += T.T @ sys.C @ T
        A[2 * q] += T.T @ sys.M @ T
        for (d, c, _a), p in zip(sys.frac, ps):
            A[p] += c * np.outer(T[d], T[d])
        self.A = A

    def roots(self):
        """Every root s = r^q with |arg r| < π/q (the principal sheet), from the companion."""
        A, q = self.A, self.q
        n = A[0].shape[0]
        Minv = np.linalg.inv(A[2 * q])
        L = np.zeros((2 * q * n, 2 * q * n))
        L[: (2 * q - 1) * n, n:] = np.eye((2 * q - 1) * n)
        for k in range(2 * q):
            L[(2 * q - 1) * n:, k * n:(k + 1) * n] = -Minv @ A[k]
        r = np.linalg.eigvals(L)
        if self.cut:            # s^α: only the principal sheet's roots
            r = r[np.abs(np.angle(r)) < math.pi / q * (1 - 1e-9)]
        return r

    def vector(self, r: complex, k: int = 0) -> np.ndarray:
        """The (full) vector T ṽ of the root r: P(r)'s null direction (the
        k-th, for the k-th copy of a repeated root)."""
        P = sum(Ak * r ** j for j, Ak in enumerate(self.A))
        _u, _sv, wh = np.linalg.svd(P)
        return self.T @ wh[-1 - min(k, len(wh) - 1)].conj()


def newton(sys: FractionalSystem, s: complex, v: np.ndarray, iters: int = 30):
    """Newton on the bordered system [[D, D'v], [uᴴ, 0]] (u = the start
    vector): the pole s and its vector, or None if it does not converge or
    leaves the upper half plane.  Its arrays are made once (fresh pages of
    a large temporary cost more than its arithmetic)."""
    v = np.array(v, complex)
    u = v / np.vdot(v, v)
    N = sys.N
    A = np.zeros((N + 1, N + 1), complex, order="F")
    D = np.empty((N, N), complex)
    dD = np.empty((N, N), complex)
    rhs = np.empty(N + 1, complex)
    last = math.inf
    for _ in range(iters):
        sys.D(s, out=D)
        sys.dD(s, out=dD)
        A[:N, :N] = D
        A[:N, N] = dD @ v
        A[N, :N] = u.conj()
        A[N, N] = 0.0
        rhs[:N] = D @ v
        rhs[N] = np.vdot(u, v) - 1
        np.negative(rhs, out=rhs)
        _lu, _piv, step, info = lapack.zgesv(A, rhs, overwrite_a=1, overwrite_b=0)
        if info != 0 or not np.all(np.isfinite(step)):
            return None
        v = v + step[:N]
        s = s + step[N]
        if not np.isfinite(s) or s.imag <= 0:
            return None
        ds = abs(step[N])
        # converged: at rounding level, or no longer shrinking once at the
        # noise that D's own rounding sets (a stiff FE model's low modes:
        # ε ‖K‖ against s² M, ~1e-8 relative for a 60-element shaft)
        if ds <= 4e-15 * abs(s) or (ds <= 1e-6 * abs(s) and ds >= 0.5 * last):
            return s, v
        last = ds
    return (s, v) if last <= 1e-6 * abs(s) else None


@dataclass
class PoleSet:
    """The poles found (s with Im s > 0, sorted by Im s; vectors unit-norm)
    and the region in which they are all the poles there are."""

    poles: list                 # complex
    vectors: list               # complex N-vectors
    omega_top: float            # the region: omega_min < Im s < omega_top, |Re s| < sigma
    sigma: float
    omega_min: float
    count: int                  # zeros of det D in the region (argument principle)
    found: int                  # poles found in the region
    basis_size: int             # the companion's basis (N: the whole model)
    rational: tuple             # (q, [p_j], exact)
    real_poles: list = field(default_factory=list)   # s > 0 (non-oscillatory, unstable)
    above: list = field(default_factory=list)        # the poles found above the region: (s, v), lowest first

    @property
    def complete(self) -> bool:
        return self.count == self.found


def all_poles(sys: FractionalSystem, n: int | None = None, omega_max: float | None = None, *,
              basis: ModalBasis | None = None, omega_min: float | None = None) -> PoleSet:
    """Every pole with Im s > 0: the ``n`` lowest (by Im s; the region's top
    between the n-th and the next) or every one with Im s < ``omega_max``.
    ``basis``: a :class:`ModalBasis` of ``sys`` (or of a system with the same
    M, K and dampers, e.g. the rotor at another speed) to reuse."""
    if (n is None) == (omega_max is None):
        raise ValueError("give n or omega_max")
    basis = basis or ModalBasis(sys)
    q, ps, exact = rational_orders(sys.alphas)
    N = sys.N
    wk = np.sqrt(np.abs(basis.lam))
    if n is not None:
        n_modes = min(N, 2 * int(n) + 8)
    else:
        n_modes = min(N, max(8, int(np.searchsorted(wk, 3.0 * omega_max)) + 4))
    while True:
        ps_set = _search(sys, basis(n_modes), q, ps, exact, n, omega_max, omega_min)
        ps_set.basis_size = n_modes
        if ps_set.complete or n_modes >= N:
            return ps_set
        n_modes = min(N, 2 * n_modes)


def _search(sys, T, q, ps, exact, n, omega_max, omega_min):
    start = sys if exact else sys.with_alphas([p / q for p in ps])
    red = _Reduced(start, T, q, ps)
    r0 = red.roots()
    s0 = r0 ** q
    real = sorted(float(x.real) for x in s0 if abs(x.imag) <= 1e-9 * abs(x) and x.real > 0)
    low = [complex(x) for x in s0 if abs(x.imag) < 0.05 * abs(x)]     # near the real axis: hints for the count
    up = s0.imag > 0
    r0, s0 = r0[up], s0[up]
    order = np.argsort(s0.imag)
    r0, s0 = r0[order], s0[order]
    cut = 1.3 * omega_max if n is None else math.inf
    a0, a1 = np.array(start.alphas), np.array(sys.alphas)
    path = [] if exact else [a0 + (a1 - a0) * (j / CONTINUATION_STEPS) for j in range(1, CONTINUATION_STEPS)]
    poles, vecs, tried = [], [], []
    for r, s in zip(r0, s0):
        if s.imag > cut:
            break
        if n is not None and len(poles) > n and s.imag > 1.05 * sorted(p.imag for p in poles)[n]:
            break                       # the n lowest and the next one: the gap above them is known
        v = red.vector(r, k=sum(abs(r - r1) <= 1e-6 * abs(r) for r1 in tried))
        tried.append(r)
        got = (s, v)
        for a in path:                  # continued in alpha from the rational start
            got = newton(sys.with_alphas(a), *got)
            if got is None:
                break
        if got is not None:
            got = newton(sys, *got)
        if got is None:
            continue
        s1, v1 = got
        v1 = v1 / np.linalg.norm(v1)
        if any(abs(s1 - s2) <= 1e-8 * abs(s1) and abs(np.vdot(v2, v1)) > 0.99 for s2, v2 in zip(poles, vecs)):
            continue
        poles.append(complex(s1))
        vecs.append(v1)
    idx = np.argsort([p.imag for p in poles]) if poles else []
    poles, vecs = [poles[i] for i in idx], [vecs[i] for i in idx]
    ims = np.array([p.imag for p in poles])
    if n is not None:
        top = _gap_above(ims, n)
    else:
        top = _gap_at(ims, omega_max)
    wmin = omega_min if omega_min is not None else 1e-6 * top
    inside = [p for p in poles if wmin < p.imag < top]
    sigma = max(2.0 * top, 1.5 * max((abs(p.real) for p in inside), default=0.0))
    count = count_zeros(sys, top, sigma, wmin, hints=poles + low)
    keep = [i for i, p in enumerate(poles) if p.imag < top]
    above = [(poles[i], vecs[i]) for i in range(len(poles)) if poles[i].imag >= top]
    return PoleSet([poles[i] for i in keep], [vecs[i] for i in keep], top, sigma, wmin, count, len(inside),
                   T.shape[1], (q, list(ps), exact), real, above)


def follow_poles(sys: FractionalSystem, n: int, starts) -> PoleSet | None:
    """The ``n`` lowest poles of ``sys`` continued by Newton from ``starts``
    ((s, v) of a nearby system: the same rotor at a nearby speed, at least
    n + 1 of them), proven complete by the same count as :func:`all_poles`;
    None when the count disagrees or Newton loses one (then search afresh)."""
    poles, vecs = [], []
    for s0, v0 in starts:
        got = newton(sys, s0, v0)
        if got is None:
            return None
        s1, v1 = got
        v1 = v1 / np.linalg.norm(v1)
        if any(abs(s1 - s2) <= 1e-8 * abs(s1) and abs(np.vdot(v2, v1)) > 0.99 for s2, v2 in zip(poles, vecs)):
            return None                      # two starts, one pole: the set is not what it was
        poles.append(complex(s1))
        vecs.append(v1)
    order = np.argsort([p.imag for p in poles])
    poles, vecs = [poles[i] for i in order], [vecs[i] for i in order]
    ims = np.array([p.imag for p in poles])
    if len(ims) <= n:
        return None
    top = _gap_above(ims, n)
    wmin = 1e-6 * top
    inside = [p for p in poles if wmin < p.imag < top]
    sigma = max(2.0 * top, 1.5 * max((abs(p.real) for p in inside), default=0.0))
    count = count_zeros(sys, top, sigma, wmin, hints=poles)
    if count != len(inside):
        return None
    keep = [i for i, p in enumerate(poles) if p.imag < top]
    above = [(poles[i], vecs[i]) for i in range(len(poles)) if poles[i].imag >= top]
    return PoleSet([poles[i] for i in keep], [vecs[i] for i in keep], top, sigma, wmin, count, len(inside),
                   0, rational_orders(sys.alphas), [], above)


def _gap_above(ims: np.ndarray, n: int) -> float:
    """A top between the n-th lowest Im s and the next distinct one."""
    if len(ims) == 0:
        return 1.0
    if len(ims) <= n:
        return 1.05 * ims[-1]
    k = n - 1
    while k + 1 < len(ims) and ims[k + 1] - ims[k] <= 1e-6 * ims[k]:
        k += 1                      # a repeated pole stays whole
    if k + 1 >= len(ims):
        return 1.05 * ims[-1]
    return 0.5 * (ims[k] + ims[k + 1])


def _gap_at(ims: np.ndarray, omega_max: float) -> float:
    """omega_max, moved into the gap it falls in when a pole is near it."""
    near = ims[np.abs(ims - omega_max) <= 1e-3 * omega_max]
    if not len(near):
        return float(omega_max)
    above = ims[ims > omega_max]
    below = ims[ims <= omega_max]
    lo = below.max() if len(below) else 0.0
    hi = above.min() if len(above) else 2 * omega_max
    return float(0.5 * (lo + hi))
