"""A spinning rotor on fractional bearings: two bending planes, rotary
inertia, gyroscopics, rigid disks (docs/model.md, "The rotor").

Per node four DOFs in ROSS's order and signs, so that the matrices compare
entry by entry with ROSS's lateral ones: x, y (m), α = −dy/dz and
β = dx/dz (rad).  Per element (Rayleigh beam, uniform, Euler–Bernoulli
stiffness):

* the x–z plane is the planar shaft in (x, β), the y–z plane the planar
  shaft in (y, −α): the same consistent translational mass ρAL/420 [...],
  stiffness EI/L³ [...] and rotary inertia ρI/(30L) [...] (``Nr``);
* gyroscopics G (Ω G q̇ in the equation of motion): in those planar
  coordinates G couples the planes as [[0, 2 Nr], [−2 Nr, 0]] (I_p = 2 I);
  a disk's polar inertia enters as G[α, β] = I_p, G[β, α] = −I_p.

The equation of motion at spin speed Ω (rad/s), in the Laplace domain:

    D(s) q = f,   D(s) = s² M + s (C + Ω G) + K + Σ_b E_bᵀ B_b(s) E_b,

with a bearing's 2 × 2 dynamic stiffness on the x, y of its node

    B_b(s) = [[k_xx + c_xx s^α_x, k_xy + c_xy s], [k_yx + c_yx s, k_yy + c_yy s^α_y]]

(fractional direct damping, viscous cross-coupling).  The poles are the
roots of det D(s) = 0 on the principal sheet (s^α with its cut on the
negative real axis).
"""
from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
import math
from typing import NamedTuple

import numpy as np
from scipy import linalg

from .choices import check_number
from .fractional import check_alpha
from .shaft import ShaftGeometry, beam_element

DOFS = ("x", "y", "alpha", "beta")      # per node, ROSS's lateral order


@dataclass(frozen=True)
class Disk:
    """A rigid disk: mass m (kg), diametral and polar inertia I_d, I_p (kg m²)."""

    m: float
    id: float
    ip: float

    def __post_init__(self):
        for name in ("m", "id", "ip"):
            object.__setattr__(self, name, check_number(f"disk {name}", getattr(self, name), nonnegative=True))


@dataclass(frozen=True)
class RotorBearing:
    """A bearing's direct springs k (N/m) and fractional dampers c D^α
    (N s^α/m) in x and y, and viscous cross-coupling k_xy, k_yx (N/m),
    c_xy, c_yx (N s/m).  ``kyy``, ``cyy``, ``alpha_y`` default to x's
    (isotropic)."""

    kxx: float = 1e6
    cxx: float = 0.0
    alpha_x: float = 1.0
    kyy: float | None = None
    cyy: float | None = None
    alpha_y: float | None = None
    kxy: float = 0.0
    kyx: float = 0.0
    cxy: float = 0.0
    cyx: float = 0.0

    def __post_init__(self):
        for y, x in (("kyy", "kxx"), ("cyy", "cxx"), ("alpha_y", "alpha_x")):
            if getattr(self, y) is None:
                object.__setattr__(self, y, getattr(self, x))
        for name in ("kxx", "kyy", "cxx", "cyy"):
            object.__setattr__(self, name, check_number(f"bearing {name}", getattr(self, name), nonnegative=True))
        for name in ("kxy", "kyx", "cxy", "cyx"):
            object.__setattr__(self, name, check_number(f"bearing {name}", getattr(self, name)))
        for name in ("alpha_x", "alpha_y"):
            object.__setattr__(self, name, check_alpha(getattr(self, name)))

    @classmethod
    def isotropic(cls, k: float, c: float, alpha: float) -> RotorBearing:
        return cls(kxx=k, cxx=c, alpha_x=alpha)

    def stiffness(self, s: complex) -> np.ndarray:
        """B(s), the 2 × 2 dynamic stiffness on (x, y)."""
        return np.array([[self.kxx + self.cxx * s ** self.alpha_x, self.kxy + self.cxy * s],
                         [self.kyx + self.cyx * s, self.kyy + self.cyy * s ** self.alpha_y]], complex)

    def stiffness_derivative(self, s: complex) -> np.ndarray:
        """dB/ds."""
        d = lambda c, a: c * a * s ** (a - 1) if c and a else 0.0   # noqa: E731
        return np.array([[d(self.cxx, self.alpha_x), self.cxy], [self.cyx, d(self.cyy, self.alpha_y)]], complex)


def _rotary_inertia(geom: ShaftGeometry) -> np.ndarray:
    """The planar element's rotary inertia ρI/(30L) [...] in (w, θ)."""
    l = geom.length / geom.elements
    return geom.density * geom.inertia / (30 * l) * np.array(
        [[36, 3 * l, -36, 3 * l], [3 * l, 4 * l * l, -3 * l, -l * l],
         [-36, -3 * l, 36, -3 * l], [3 * l, -l * l, -3 * l, 4 * l * l]])


class Rotor:
    """Matrices and dynamic stiffness of a rotor.

    ``bearings``: (node, RotorBearing) pairs (any number, distinct nodes);
    ``disks``: (node, Disk) pairs; ``rotary_inertia`` and ``gyroscopic``
    switch those terms (both off and isotropic bearings: each plane is the
    planar ``Shaft``).
    """

    def __init__(self, geom: ShaftGeometry = ShaftGeometry(), bearings=(), disks=(), *,
                 rotary_inertia: bool = True, gyroscopic: bool = True):
        self.geom = geom
        n_nodes = geom.elements + 1
        self.n_nodes = n_nodes
        self.N = 4 * n_nodes
        self.bearings = sorted(((self.node_index(n), b) for n, b in bearings), key=lambda nb: nb[0])
        self.disks = sorted(((self.node_index(n), d) for n, d in disks), key=lambda nd: nd[0])
        if len({n for n, _ in self.bearings}) != len(self.bearings):
            raise ValueError("two bearings at one node")
        if not self.bearings:
            raise ValueError("a rotor needs at least one bearing")
        self.rotary_inertia, self.gyroscopic = bool(rotary_inertia), bool(gyroscopic)
        Ke, Me = beam_element(geom)
        Nr = _rotary_inertia(geom)
        if self.rotary_inertia:
            Me = Me + Nr
        N = self.N
        M, K, G = np.zeros((N, N)), np.zeros((N, N)), np.zeros((N, N))
        sy = np.array([1.0, -1.0, 1.0, -1.0])               # (y, −α) is the planar (w, θ)
        for e in range(geom.elements):
            ix = np.array([4 * e, 4 * e + 3, 4 * e + 4, 4 * e + 7])     # x_a, β_a, x_b, β_b
            iy = np.array([4 * e + 1, 4 * e + 2, 4 * e + 5, 4 * e + 6])  # y_a, α_a, y_b, α_b
            for idx, sgn in ((ix, np.ones(4)), (iy, sy)):
                S = np.outer(sgn, sgn)
                M[np.ix_(idx, idx)] += S * Me
                K[np.ix_(idx, idx)] += S * Ke
            if self.gyroscopic:
                Gxy = 2 * Nr * np.outer(np.ones(4), sy)
                G[np.ix_(ix, iy)] += Gxy
                G[np.ix_(iy, ix)] -= Gxy.T
        for n, d in self.disks:
            x, y, a, b = self.node_dofs(n)
            M[x, x] += d.m
            M[y, y] += d.m
            M[a, a] += d.id
            M[b, b] += d.id
            if self.gyroscopic:
                G[a, b] += d.ip
                G[b, a] -= d.ip
        self.M, self.K, self.G = M, K, G
        self.Ksdt = self._ksdt() if self.gyroscopic else np.zeros((N, N))
        self.M_inv = np.linalg.inv(M)       # the linearised systems' starts (M is positive definite)
        # each bearing's (x, y) block of D, indexed once (D is built twice per Newton step)
        self._bearing_xy = [np.ix_(*(2 * [np.array(self.node_dofs(n)[:2])])) for n, _ in self.bearings]

    def _ksdt(self) -> np.ndarray:
        """The stiffness that multiplies the spin's acceleration Ω̇ in a
        run-up (M q̈ + (C + Ω G) q̇ + (K + Ω̇ K_sdt) q = F), as ROSS 2.3.0
        assembles it (its ``Ksdt``): per element ρ I/(15 L) times the
        matrix below, from (y, α) into the (x, β) equations; per disk I_p
        from α into β (the Lagrangian of small tilts, d/dt(I_p Ω θ) = I_p Ω θ̇ + I_p Ω̇ θ,
        keeps only one of the two tilt products)."""
        g = self.geom
        l = g.length / g.elements
        block = np.array([[-36, 3 * l, 36, 3 * l], [-3 * l, 4 * l * l, 3 * l, -l * l],
                          [36, -3 * l, -36, -3 * l], [-3 * l, -l * l, 3 * l, 4 * l * l]]) * (
            g.density * g.inertia / (15 * l))
        Ks = np.zeros((self.N, self.N))
        for e in range(g.elements):
            rows = [4 * e, 4 * e + 3, 4 * e + 4, 4 * e + 7]        # x_a, β_a, x_b, β_b
            cols = [4 * e + 1, 4 * e + 2, 4 * e + 5, 4 * e + 6]    # y_a, α_a, y_b, α_b
            Ks[np.ix_(rows, cols)] += block
        for n, d in self.disks:
            _x, _y, a, b = self.node_dofs(n)
            Ks[b, a] += d.ip
        return Ks

    def node_index(self, n) -> int:
        """Node ``n`` (negative: from the end) as an index, or ValueError."""
        n = int(n)
        if n < 0:
            n += self.n_nodes
        if not 0 <= n < self.n_nodes:
            raise ValueError(f"node {n} is not on the rotor (0 .. {self.n_nodes - 1})")
        return n

    @staticmethod
    def node_dofs(n: int) -> tuple:
        """The DOF indices (x, y, α, β) of node n."""
        return 4 * n, 4 * n + 1, 4 * n + 2, 4 * n + 3

    @property
    def polar_inertia(self) -> float:
        """I_p of the whole rotor (kg m²): shaft and disks (the spin's inertia)."""
        g = self.geom
        return g.density * 2 * g.inertia * g.length + sum(d.ip for _, d in self.disks)

    def dynamic_stiffness(self, s: complex, speed: float) -> np.ndarray:
        """D(s) at spin speed ``speed`` (rad/s)."""
        D = (s * s) * self.M + s * speed * self.G + self.K + 0j
        for idx, (_n, b) in zip(self._bearing_xy, self.bearings):
            D[idx] += b.stiffness(s)
        return D

    def dynamic_stiffness_derivative(self, s: complex, speed: float) -> np.ndarray:
        """dD/ds."""
        D = 2 * s * self.M + speed * self.G + 0j
        for idx, (_n, b) in zip(self._bearing_xy, self.bearings):
            D[idx] += b.stiffness_derivative(s)
        return D

    def linearised(self, omega: float):
        """(C, K) of the viscous system whose bearings have the fractional
        ones' dynamic stiffness at the frequency ``omega`` (rad/s): k + c
        (iω)^α = (k + c ω^α cos(απ/2)) + i ω (c ω^(α−1) sin(απ/2))."""
        C, K = np.zeros((self.N, self.N)), self.K.copy()
        w = max(float(omega), 1e-9)
        for idx, (_n, b) in zip(self._bearing_xy, self.bearings):
            kc = []
            for k, c, a in ((b.kxx, b.cxx, b.alpha_x), (b.kyy, b.cyy, b.alpha_y)):
                kc.append((k + c * w ** a * math.cos(a * math.pi / 2), c * w ** (a - 1) * math.sin(a * math.pi / 2)))
            K[idx] += np.array([[kc[0][0], b.kxy], [b.kyx, kc[1][0]]])
            C[idx] += np.array([[kc[0][1], b.cxy], [b.cyx, kc[1][1]]])
        return C, K

    def modes(self, speed: float, n: int = 8, *, shapes: bool = False) -> RotorModes:
        """The ``n`` lowest poles with Im s > 0 at ``speed`` (rad/s); see :func:`rotor_modes`."""
        return rotor_modes(self, speed, n, shapes=shapes)


@dataclass
class RotorMode:
    pole: complex              # s (1/s): Im s the damped frequency (rad/s)
    residual: float            # σ_min / σ_max of D(s)
    whirl: str                 # "forward", "backward" or "mixed"
    shape: np.ndarray | None = None   # complex, N (x, y, α, β per node), max |x, y| = 1

    @property
    def omega(self) -> float:
        return self.pole.imag

    @property
    def log_dec(self) -> float:
        """δ = −2π Re s / Im s."""
        return -2 * math.pi * self.pole.real / self.pole.imag

    def as_dict(self) -> dict:
        d = {"omega": self.omega, "log_dec": self.log_dec, "whirl": self.whirl,
             "pole": [self.pole.real, self.pole.imag], "residual": self.residual}
        if self.shape is not None:
            d["shape"] = {"re": self.shape.real.tolist(), "im": self.shape.imag.tolist()}
        return d


@dataclass
class RotorModes:
    speed: float
    modes: list = field(default_factory=list)

    @property
    def omega(self) -> np.ndarray:
        return np.array([m.omega for m in self.modes])

    @property
    def log_dec(self) -> np.ndarray:
        return np.array([m.log_dec for m in self.modes])

    @property
    def whirl(self) -> list:
        return [m.whirl for m in self.modes]

    WHIRL = {"forward": 1.0, "backward": -1.0, "mixed": 0.0}
    # the eigenmodes topic's columns (whirl: +1 forward, -1 backward, 0 mixed)
    FIELDS = ("omega", "log_dec", "whirl", "pole_re", "pole_im", "residual", "speed")

    def columns(self) -> np.ndarray:
        """One row per mode, the columns of ``FIELDS``."""
        return np.array([[m.omega, m.log_dec, self.WHIRL[m.whirl], m.pole.real, m.pole.imag, m.residual,
                          self.speed] for m in self.modes], float).reshape(-1, len(self.FIELDS))

    def as_dict(self, shapes: bool = True) -> dict:
        """The modes at ``speed`` (rad/s) as JSON, with their shapes (x, y,
        α, β per node, complex) when asked and solved."""
        out = []
        for i, m in enumerate(self.modes):
            d = {"mode": i + 1, **m.as_dict(), "frequency_hz": m.omega / (2 * math.pi)}
            if not shapes:
                d.pop("shape", None)
            out.append(d)
        return {"speed": self.speed, "modes": out}


def whirl_direction(v: np.ndarray) -> str:
    """As ROSS says it: a node whirls forward when its orbit turns with the
    spin (from x towards y), else backward; the mode is forward when every
    node does, backward when every node does, mixed otherwise.  A node's
    orbit x + iy = a e^{iωt} + b e^{−iωt} has the forward radius
    a = |X + iY|/2 and the backward one b = |X − iY|/2 (forward: a > b).
    Nodes whose orbit vanishes (below 1e-9 of the largest: a node of the
    mode at a rigid support) say nothing."""
    X, Y = v[0::4], v[1::4]
    fwd, bwd = np.abs(X + 1j * Y), np.abs(X - 1j * Y)
    size = np.maximum(fwd, bwd)
    seen = size > 1e-9 * size.max()
    forward = fwd[seen] > bwd[seen]
    if forward.all():
        return "forward"
    if not forward.any():
        return "backward"
    return "mixed"


def _serial():
    """One BLAS thread for the rotor's many small (N ~ 100-250) dense
    solves: two threads made a 50-speed Campbell diagram 4.7x slower here
    (12.3 s against 2.6 s).  threadpoolctl when it is installed."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _normalised(v: np.ndarray) -> np.ndarray:
    """A mode shape scaled so that its largest translation is 1 (real)."""
    size = np.maximum(np.abs(v[0::4]), np.abs(v[1::4]))
    k = int(np.argmax(size))
    ref = v[4 * k] if abs(v[4 * k]) >= abs(v[4 * k + 1]) else v[4 * k + 1]
    return v / ref * (abs(ref) / size[k])


def _residual(D: np.ndarray, iters: int = 40) -> float:
    """σ_min/σ_max of D, from above (a conservative residual): σ_min by
    inverse iteration with D's LU (D is near singular at a pole: a few steps
    converge), σ_max by power iteration on DᴴD (from below).  A full SVD
    cost 9 ms per pole at N = 100, most of a Campbell diagram."""
    lu = linalg.lu_factor(D, check_finite=False)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(D.shape[0]) + 1j * rng.standard_normal(D.shape[0])
    for _ in range(3):
        x = linalg.lu_solve(lu, x, trans=2, check_finite=False)      # (DᴴD)⁻¹ x: D⁻ᴴ, then D⁻¹
        x = linalg.lu_solve(lu, x, check_finite=False)
        x /= np.linalg.norm(x)
    smin = np.linalg.norm(D @ x)
    y = rng.standard_normal(D.shape[0]) + 0j
    smax = 0.0
    for _ in range(iters):
        y = D.conj().T @ (D @ y)
        nrm = np.linalg.norm(y)
        y /= nrm
        if abs(math.sqrt(nrm) - smax) <= 1e-3 * smax:
            smax = math.sqrt(nrm)
            break
        smax = math.sqrt(nrm)
    return float(smin / smax)


def _newton(rotor: Rotor, speed: float, s: complex, v: np.ndarray, iters: int = 30):
    """Newton on the bordered system [[D, D'v], [uᴴ, 0]] (u = the start
    vector): the pole s and its vector, or None if it does not converge."""
    u = v / np.vdot(v, v)
    N = rotor.N
    A = np.zeros((N + 1, N + 1), complex)
    last = math.inf
    for _ in range(iters):
        D = rotor.dynamic_stiffness(s, speed)
        A[:N, :N] = D
        A[:N, N] = rotor.dynamic_stiffness_derivative(s, speed) @ v
        A[N, :N] = u.conj()
        rhs = -np.concatenate([D @ v, [np.vdot(u, v) - 1]])
        try:
            step = np.linalg.solve(A, rhs)
        except np.linalg.LinAlgError:
            return None
        v = v + step[:N]
        s = s + step[N]
        if not np.isfinite(s) or s.imag <= 0:
            return None
        ds = abs(step[N])
        # converged: at rounding level, or no longer shrinking once below 1e-11
        if ds <= 4e-15 * abs(s) or (ds <= 1e-11 * abs(s) and ds >= 0.5 * last):
            return s, v
        last = ds
    return (s, v) if last <= 1e-10 * abs(s) else None


def _qep(rotor: Rotor, speed: float, omega_ref: float):
    """Eigenpairs (s, q) with Im s > 0 of the viscous system linearised at omega_ref."""
    C, K = rotor.linearised(omega_ref)
    N = rotor.N
    Minv = rotor.M_inv
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-Minv @ K, -Minv @ (C + speed * rotor.G)]])
    lam, V = np.linalg.eig(A)
    keep = lam.imag > 1e-9 * np.abs(lam)
    order = np.argsort(lam[keep].imag)
    return lam[keep][order], V[:N, keep][:, order]


def rotor_modes(rotor: Rotor, speed: float, n: int = 8, *, shapes: bool = False,
                start: RotorModes | None = None) -> RotorModes:
    """The ``n`` lowest-frequency poles of D(s) with Im s > 0 at spin
    speed ``speed`` (rad/s), each converged by Newton on the fractional
    D(s) itself from the viscous system linearised at its frequency, with
    its residual σ_min/σ_max, log decrement and whirl (a repeated pole, as
    the two planes give at Ω = 0, counts as many times as it is repeated).
    Use :func:`count_poles` to check that none in the band was missed.
    ``start``: the modes (with shapes) at a nearby speed, continued by
    Newton from their poles and shapes (a speed that changes as a rotor
    runs); the viscous starts below are used only when that does not give
    ``n`` distinct poles."""
    with _serial():
        return _rotor_modes(rotor, speed, n, shapes, start)


def _rotor_modes(rotor: Rotor, speed: float, n: int, shapes: bool, start: RotorModes | None = None) -> RotorModes:
    found = []      # (s, v)

    def absorb(s0, v0) -> bool:
        got = _newton(rotor, speed, complex(s0), v0.astype(complex))
        if got is None:
            return False
        s, v = got
        v = v / np.linalg.norm(v)
        for s1, v1 in found:
            if abs(s - s1) <= 1e-8 * abs(s) and abs(np.vdot(v1, v)) > 0.99:
                return False           # the same pole and vector: another start found it
        found.append((s, v))
        return True

    if start is not None and len(start.modes) >= n and all(m.shape is not None for m in start.modes[:n]):
        for m in start.modes[:n]:              # continued from a nearby speed
            absorb(m.pole, m.shape)
        if len(found) < n:
            found.clear()                      # not all of them: from the viscous starts instead
    if len(found) < n:
        # starts: the viscous system with the bearings linearised near ω = 0
        # (exact for viscous bearings); a start that does not bring a new pole is
        # linearised again at its own frequency and tried once more
        lam, V = _qep(rotor, speed, 1.0)
        missed = [s0 for s0, v0 in zip(lam[: n + 2], V.T[: n + 2]) if not absorb(s0, v0)]
        for s0 in missed:
            if len(found) >= n and s0.imag > max(s.imag for s, _v in found):
                break
            lam1, V1 = _qep(rotor, speed, s0.imag)
            j = int(np.argmin(np.abs(lam1 - s0)))
            absorb(lam1[j], V1[:, j])
    found.sort(key=lambda sv: sv[0].imag)
    out = []
    for s, v in found[:n]:
        out.append(RotorMode(s, _residual(rotor.dynamic_stiffness(s, speed)), whirl_direction(v),
                             _normalised(v) if shapes else None))
    return RotorModes(float(speed), out)


def count_poles(rotor: Rotor, speed: float, omega_max: float, sigma: float | None = None,
                omega_min: float = 1e-3) -> int:
    """The number of zeros of det D(s) in the rectangle omega_min < Im s <
    omega_max, −sigma < Re s < sigma/10 (sigma defaults to omega_max), by
    the argument principle: the winding of det D along its edges, sampled
    until no step turns its phase by more than π/4 (D is analytic there:
    the branch cut of s^α lies on the negative real axis, outside)."""
    sigma = float(omega_max if sigma is None else sigma)
    corners = [complex(-sigma, omega_min), complex(sigma / 10, omega_min),
               complex(sigma / 10, omega_max), complex(-sigma, omega_max)]

    def phase(s):
        sign, _ = np.linalg.slogdet(rotor.dynamic_stiffness(s, speed))
        return np.angle(sign)

    total = 0.0
    for a, b in zip(corners, corners[1:] + corners[:1]):
        ts = list(np.linspace(0.0, 1.0, 65))
        ph = [phase(a + t * (b - a)) for t in ts]
        i = 0
        while i < len(ts) - 1:
            d = (ph[i + 1] - ph[i] + math.pi) % (2 * math.pi) - math.pi
            if abs(d) > math.pi / 4 and ts[i + 1] - ts[i] > 1e-12:
                tm = 0.5 * (ts[i] + ts[i + 1])
                ts.insert(i + 1, tm)
                ph.insert(i + 1, phase(a + tm * (b - a)))
                continue
            total += d
            i += 1
    return int(round(total / (2 * math.pi)))


class Campbell(NamedTuple):
    speeds: np.ndarray                 # rad/s
    modes: list                        # RotorModes per speed
    critical_speeds: list              # rad/s: forward modes crossing ω = Ω
    instability_speed: float | None    # rad/s: the first log decrement crossing zero


def _crossings(x: np.ndarray, f: np.ndarray) -> list:
    """Where f (sampled at x) changes sign, linearly interpolated."""
    out = []
    for i in range(len(x) - 1):
        if f[i] == 0:
            out.append(float(x[i]))
        elif f[i] * f[i + 1] < 0:
            out.append(float(x[i] - f[i] * (x[i + 1] - x[i]) / (f[i + 1] - f[i])))
    return out


def campbell(rotor: Rotor, speeds, n: int = 8) -> Campbell:
    """The ``n`` lowest poles at every speed (rad/s), the critical speeds
    (a forward mode, followed by its rank among the forward modes, crossing
    the synchronous line ω = Ω, interpolated between speeds) and the onset
    speed of instability (the first log decrement crossing zero)."""
    speeds = np.asarray(speeds, float)
    with _serial():
        modes = [_rotor_modes(rotor, w, n, False) for w in speeds]
    crit = []
    spin = [i for i, w in enumerate(speeds) if w > 0]     # at Ω = 0 a mode does not whirl either way
    n_fwd = min((sum(m.whirl == "forward" for m in modes[i].modes) for i in spin), default=0)
    for j in range(n_fwd):
        om = np.array([[m.omega for m in modes[i].modes if m.whirl == "forward"][j] for i in spin])
        crit += _crossings(speeds[spin], om - speeds[spin])
    onsets = []
    for j in range(min(len(ms.modes) for ms in modes) if modes else 0):   # each mode, by its rank
        ld = np.array([ms.modes[j].log_dec for ms in modes])
        onsets += [float(speeds[0])] if ld[0] <= 0 else _crossings(speeds, ld)[:1]
    unstable = min(onsets) if onsets else None
    return Campbell(speeds, modes, sorted(crit), unstable)


class UnbalanceResponse(NamedTuple):
    speeds: np.ndarray      # rad/s
    response: np.ndarray    # complex, (speeds, N): q = Re(response e^{iΩt})

    def probe(self, node: int) -> dict:
        """Amplitude (zero to peak, m) and phase (rad; x = A cos(Ωt + phase))
        in x and y at ``node``, and the orbit's semi-major axis (m)."""
        X, Y = self.response[:, 4 * node], self.response[:, 4 * node + 1]
        major = 0.5 * (np.abs(X + 1j * Y) + np.abs(X - 1j * Y))
        return {"node": int(node), "x": {"amplitude": np.abs(X), "phase": np.angle(X)},
                "y": {"amplitude": np.abs(Y), "phase": np.angle(Y)}, "major_axis": major}


def unbalance_force(rotor: Rotor, unbalances, speed: float) -> np.ndarray:
    """The complex force amplitudes of unbalances (node, m·e (kg m), phase
    (rad)) at ``speed``: F_x = m e Ω² e^{iφ}, F_y = −i m e Ω² e^{iφ} (the
    force turns with the rotor, from x towards y)."""
    F = np.zeros(rotor.N, complex)
    for node, me, phase in unbalances:
        x, y, _a, _b = rotor.node_dofs(rotor.node_index(node))
        F[x] += me * speed ** 2 * np.exp(1j * phase)
        F[y] += -1j * me * speed ** 2 * np.exp(1j * phase)
    return F


def unbalance_response(rotor: Rotor, unbalances, speeds) -> UnbalanceResponse:
    """The steady response to ``unbalances`` [(node, m·e, phase), ...] at
    each speed Ω (rad/s), exact in the frequency domain: D(iΩ, Ω) q = F,
    the fractional bearings evaluated at the whirl frequency Ω."""
    speeds = np.asarray(speeds, float)
    with _serial():
        out = np.array([np.linalg.solve(rotor.dynamic_stiffness(1j * w, w), unbalance_force(rotor, unbalances, w))
                        for w in speeds])
    return UnbalanceResponse(speeds, out)


def amplification(speeds: np.ndarray, amplitude: np.ndarray, critical: float) -> dict:
    """API 684's amplification factor at a critical speed from a response
    curve: the peak nearest ``critical``, its half-power points (amplitude
    peak/√2, interpolated) N1 < Nc < N2, AF = Nc / (N2 − N1); and the
    separation margin API 684 then requires (AF < 2.5: none; else
    17 (1 − 1/(AF − 1.5)) %)."""
    i = int(np.argmin(np.abs(speeds - critical)))
    k = i                                   # climb to the peak nearest the critical speed
    while True:
        up = [j for j in (k - 1, k + 1) if 0 <= j < len(speeds) and amplitude[j] > amplitude[k]]
        if not up:
            break
        k = max(up, key=lambda j: amplitude[j])
    peak, nc = float(amplitude[k]), float(speeds[k])
    half = peak / math.sqrt(2)
    n1 = n2 = None
    for j in range(k, 0, -1):
        if amplitude[j - 1] <= half < amplitude[j] or amplitude[j - 1] < half <= amplitude[j]:
            n1 = float(np.interp(half, [amplitude[j - 1], amplitude[j]], [speeds[j - 1], speeds[j]]))
            break
    for j in range(k, len(speeds) - 1):
        if amplitude[j + 1] <= half < amplitude[j] or amplitude[j + 1] < half <= amplitude[j]:
            n2 = float(np.interp(half, [amplitude[j + 1], amplitude[j]], [speeds[j + 1], speeds[j]]))
            break
    af = nc / (n2 - n1) if n1 is not None and n2 is not None and n2 > n1 else None
    sm = None if af is None else (0.0 if af < 2.5 else 17.0 * (1 - 1 / (af - 1.5)))
    return {"critical_speed": float(critical), "peak_speed": nc, "peak_amplitude": peak,
            "half_power_speeds": [n1, n2], "amplification_factor": af, "separation_margin_required_percent": sm}
