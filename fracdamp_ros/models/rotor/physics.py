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

from ...core.allpoles import FractionalSystem, ModalBasis, all_poles, count_zeros, follow_poles, newton
from ...core.choices import check_number
from ...core.fractional import check_alpha
from ...core.shaft import ShaftGeometry, beam_element
from .sections import SectionedShaft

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


_COEFFS = ("kxx", "kyy", "kxy", "kyx", "cxx", "cyy", "cxy", "cyx")


def _interpolant(speeds, values):
    """A coefficient against speed as ROSS 2.3.0 interpolates it: scipy's
    smoothing cubic spline (``UnivariateSpline``, its defaults) from four
    points, linear or quadratic through two or three, a constant from one;
    extrapolated beyond the table."""
    from scipy import interpolate
    if len(values) == 1:
        v = float(values[0])
        return lambda w: v
    if len(values) > 3:
        f = interpolate.UnivariateSpline(speeds, values)
    else:
        f = interpolate.interp1d(speeds, values, kind=len(values) - 1, fill_value="extrapolate")
    return lambda w: float(f(w))


@dataclass(frozen=True)
class TabulatedBearing:
    """A bearing or seal whose coefficients depend on the running speed:
    ``speeds`` (rad/s, increasing) and for each coefficient of
    :class:`RotorBearing` (kxx, kyy, kxy, kyx in N/m; cxx, cyy, cxy, cyx)
    one value per speed (or one value: constant), interpolated as ROSS does
    (:func:`_interpolant`).  The direct dampers are fractional of order
    ``alpha_x``, ``alpha_y`` (1: viscous, as a ROSS bearing).  ``at(Ω)`` is
    the bearing at one speed; the rotor evaluates it at each speed of a
    Campbell diagram or an unbalance response.  Values from a table are
    taken as given (a seal's direct stiffness or damping may be negative)."""

    speeds: tuple
    kxx: tuple
    kyy: tuple | None = None
    kxy: tuple = (0.0,)
    kyx: tuple = (0.0,)
    cxx: tuple = (0.0,)
    cyy: tuple | None = None
    cxy: tuple = (0.0,)
    cyx: tuple = (0.0,)
    alpha_x: float = 1.0
    alpha_y: float | None = None

    def __post_init__(self):
        sp = tuple(check_number("bearing speeds", w, nonnegative=True) for w in self.speeds)
        if not sp or any(b <= a for a, b in zip(sp, sp[1:])):
            raise ValueError(f"bearing speeds must be increasing, got {list(self.speeds)}")
        object.__setattr__(self, "speeds", sp)
        for y, x in (("kyy", "kxx"), ("cyy", "cxx"), ("alpha_y", "alpha_x")):
            if getattr(self, y) is None:
                object.__setattr__(self, y, getattr(self, x))
        fns = {}
        for name in _COEFFS:
            v = getattr(self, name)
            v = tuple(check_number(f"bearing {name}", x) for x in (v if isinstance(v, (list, tuple)) else [v]))
            if len(v) not in (1, len(sp)):
                raise ValueError(f"bearing {name}: {len(v)} values for {len(sp)} speeds")
            object.__setattr__(self, name, v)
            fns[name] = _interpolant(sp, v)
        for name in ("alpha_x", "alpha_y"):
            object.__setattr__(self, name, check_alpha(getattr(self, name)))
        object.__setattr__(self, "_fns", fns)

    def at(self, speed: float) -> RotorBearing:
        """The bearing at running speed ``speed`` (rad/s)."""
        b = object.__new__(RotorBearing)            # tabulated values as given (no sign checks)
        for name, f in self._fns.items():
            object.__setattr__(b, name, f(speed))
        object.__setattr__(b, "alpha_x", self.alpha_x)
        object.__setattr__(b, "alpha_y", self.alpha_y)
        return b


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
        N = self.N
        M, K, G = np.zeros((N, N)), np.zeros((N, N)), np.zeros((N, N))
        sy = np.array([1.0, -1.0, 1.0, -1.0])               # (y, −α) is the planar (w, θ)
        for e, (Ke, Me, Nr) in enumerate(self._elements()):
            if self.rotary_inertia:
                Me = Me + Nr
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
        tables = [b for _n, b in self.bearings if isinstance(b, TabulatedBearing)]
        self.speed_dependent = bool(tables)
        self._basis_speed = min(b.speeds[0] for b in tables) if tables else 0.0
        self._at = (None, None)

    def bearings_at(self, speed: float) -> list:
        """(node, RotorBearing) of each bearing at running speed ``speed``
        (a speed-dependent one evaluated there; the last speed's kept)."""
        if not self.speed_dependent:
            return self.bearings
        at = self._at              # one read: the modes thread and the stepping may ask at two speeds at once
        if at[0] != speed:
            at = (speed, [(n, b.at(speed) if isinstance(b, TabulatedBearing) else b) for n, b in self.bearings])
            self._at = at
        return at[1]

    def _elements(self):
        """Each element's planar (K, M, Nr): of the sections (``sections``),
        or of a uniform ``ShaftGeometry``'s Rayleigh element, made once."""
        if isinstance(self.geom, SectionedShaft):
            return [self.geom.element(e) for e in range(self.geom.elements)]
        Ke, Me = beam_element(self.geom)
        return [(Ke, Me, _rotary_inertia(self.geom))] * self.geom.elements

    def _element_rho_inertia(self):
        """(L, ρ I) of each element."""
        g = self.geom
        if isinstance(g, SectionedShaft):
            return [(g.element_length(e), g.rho_inertia(e)) for e in range(g.elements)]
        return [(g.length / g.elements, g.density * g.inertia)] * g.elements

    def _ksdt(self) -> np.ndarray:
        """The stiffness that multiplies the spin's acceleration Ω̇ in a
        run-up (M q̈ + (C + Ω G) q̇ + (K + Ω̇ K_sdt) q = F), as ROSS 2.3.0
        assembles it (its ``Ksdt``): per element ρ I/(15 L) times the
        matrix below, from (y, α) into the (x, β) equations; per disk I_p
        from α into β (the Lagrangian of small tilts, d/dt(I_p Ω θ) = I_p Ω θ̇ + I_p Ω̇ θ,
        keeps only one of the two tilt products)."""
        Ks = np.zeros((self.N, self.N))
        for e, (l, rI) in enumerate(self._element_rho_inertia()):
            block = np.array([[-36, 3 * l, 36, 3 * l], [-3 * l, 4 * l * l, 3 * l, -l * l],
                              [36, -3 * l, -36, -3 * l], [-3 * l, -l * l, 3 * l, 4 * l * l]]) * (rI / (15 * l))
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
        shaft = g.polar_inertia if isinstance(g, SectionedShaft) else g.density * 2 * g.inertia * g.length
        return shaft + sum(d.ip for _, d in self.disks)

    def dynamic_stiffness(self, s: complex, speed: float) -> np.ndarray:
        """D(s) at spin speed ``speed`` (rad/s)."""
        D = (s * s) * self.M + s * speed * self.G + self.K + 0j
        for idx, (_n, b) in zip(self._bearing_xy, self.bearings_at(speed)):
            D[idx] += b.stiffness(s)
        return D

    def dynamic_stiffness_derivative(self, s: complex, speed: float) -> np.ndarray:
        """dD/ds."""
        D = 2 * s * self.M + speed * self.G + 0j
        for idx, (_n, b) in zip(self._bearing_xy, self.bearings_at(speed)):
            D[idx] += b.stiffness_derivative(s)
        return D

    def system(self, speed: float) -> FractionalSystem:
        """D(s) at ``speed`` as a :class:`~.allpoles.FractionalSystem`: the
        springs and cross-coupling in K, the gyroscopics and viscous
        dampers in C, each direct fractional damper on its DOF."""
        C, K = float(speed) * self.G, self.K.copy()
        frac = []
        for n, b in self.bearings_at(speed):
            x, y, _a, _b = self.node_dofs(n)
            K[x, x] += b.kxx
            K[y, y] += b.kyy
            K[x, y] += b.kxy
            K[y, x] += b.kyx
            C[x, y] += b.cxy
            C[y, x] += b.cyx
            frac += [(x, b.cxx, b.alpha_x), (y, b.cyy, b.alpha_y)]
        return FractionalSystem(self.M, C, K, tuple(frac))

    @property
    def pole_basis(self) -> ModalBasis:
        """The complete search's basis (speed-independent: M, K and the dampers' DOFs), made once."""
        if getattr(self, "_pole_basis", None) is None:
            self._pole_basis = ModalBasis(self.system(self._basis_speed))
        return self._pole_basis

    def linearised(self, omega: float, speed: float | None = None):
        """(C, K) of the viscous system whose bearings have the fractional
        ones' dynamic stiffness at the frequency ``omega`` (rad/s): k + c
        (iω)^α = (k + c ω^α cos(απ/2)) + i ω (c ω^(α−1) sin(απ/2)); a
        speed-dependent bearing taken at ``speed`` (default ``omega``)."""
        C, K = np.zeros((self.N, self.N)), self.K.copy()
        w = max(float(omega), 1e-9)
        for idx, (_n, b) in zip(self._bearing_xy, self.bearings_at(omega if speed is None else speed)):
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
    whirl: str                 # "forward", "backward", "mixed" or (at rest, a line orbit) "planar"
    shape: np.ndarray | None = None   # complex, N (x, y, α, β per node), max |x, y| = 1
    forward: float = float("nan")     # forward content: Σ a² / Σ (a² + b²) over the nodes' orbits

    @property
    def omega(self) -> float:
        return self.pole.imag

    @property
    def log_dec(self) -> float:
        """δ = −2π Re s / Im s."""
        return -2 * math.pi * self.pole.real / self.pole.imag

    def as_dict(self) -> dict:
        d = {"omega": self.omega, "log_dec": self.log_dec, "whirl": self.whirl, "forward": self.forward,
             "pole": [self.pole.real, self.pole.imag], "residual": self.residual}
        if self.shape is not None:
            d["shape"] = {"re": self.shape.real.tolist(), "im": self.shape.imag.tolist()}
        return d


@dataclass
class RotorModes:
    """The lowest modes at ``speed``, and the region in which the search
    proved them complete: every pole with omega_min < Im s < omega_top and
    |Re s| < sigma is among them (``count`` zeros of det D there, by the
    argument principle, ``complete`` when they are all found)."""

    speed: float
    modes: list = field(default_factory=list)
    complete: bool = True
    count: int = 0
    omega_top: float = math.inf
    sigma: float = math.inf
    omega_min: float = 0.0
    real_poles: list = field(default_factory=list)    # s > 0: non-oscillatory, unstable
    vectors: list = field(default_factory=list, repr=False)   # unit vectors of the modes (tracking)
    above: list = field(default_factory=list, repr=False)     # (s, v) of the next poles up: a start nearby

    @property
    def omega(self) -> np.ndarray:
        return np.array([m.omega for m in self.modes])

    @property
    def log_dec(self) -> np.ndarray:
        return np.array([m.log_dec for m in self.modes])

    @property
    def whirl(self) -> list:
        return [m.whirl for m in self.modes]

    @property
    def stable(self) -> bool:
        """No pole in the right half plane among those found (complete ones: none at all in the region)."""
        return not self.real_poles and all(m.pole.real < 0 for m in self.modes)

    WHIRL = {"forward": 1.0, "backward": -1.0, "mixed": 0.0, "planar": 0.0}
    # the eigenmodes topic's columns (whirl: +1 forward, -1 backward, 0 mixed or planar)
    FIELDS = ("omega", "log_dec", "whirl", "pole_re", "pole_im", "residual", "speed")

    def columns(self) -> np.ndarray:
        """One row per mode, the columns of ``FIELDS``."""
        return np.array([[m.omega, m.log_dec, self.WHIRL[m.whirl], m.pole.real, m.pole.imag, m.residual,
                          self.speed] for m in self.modes], float).reshape(-1, len(self.FIELDS))

    def region(self) -> dict:
        return {"omega_min": self.omega_min, "omega_top": self.omega_top, "sigma": self.sigma,
                "count": self.count, "complete": self.complete}

    def as_dict(self, shapes: bool = True) -> dict:
        """The modes at ``speed`` (rad/s) as JSON, with their shapes (x, y,
        α, β per node, complex) when asked and solved."""
        out = []
        for i, m in enumerate(self.modes):
            d = {"mode": i + 1, **m.as_dict(), "frequency_hz": m.omega / (2 * math.pi)}
            if not shapes:
                d.pop("shape", None)
            out.append(d)
        return {"speed": self.speed, "modes": out, "search": self.region()}


def _orbits(v: np.ndarray):
    """Each node's forward and backward orbit radii (x + iy = a e^{iωt} + b e^{−iωt})."""
    X, Y = v[0::4], v[1::4]
    return np.abs(X + 1j * Y) / 2, np.abs(X - 1j * Y) / 2


def forward_content(v: np.ndarray) -> float:
    """Σ a² / Σ (a² + b²): 1 a purely forward mode, 0 a purely backward one, ½ a line."""
    a, b = _orbits(v)
    tot = float(np.sum(a * a + b * b))
    return float(np.sum(a * a)) / tot if tot > 0 else 0.5


def whirl_direction(v: np.ndarray, speed: float = 1.0) -> str:
    """As ROSS says it: a node whirls forward when its orbit turns with the
    spin (from x towards y), else backward; the mode is forward when every
    node does, backward when every node does, mixed otherwise.  A node's
    orbit x + iy = a e^{iωt} + b e^{−iωt} has the forward radius
    a = |X + iY|/2 and the backward one b = |X − iY|/2 (forward: a > b).
    Nodes whose orbit vanishes (below 1e-9 of the largest: a node of the
    mode at a rigid support) say nothing.  At rest (``speed`` 0) a mode
    whose every orbit is a line (a = b to 1e-6) is "planar": it whirls
    neither way."""
    fwd, bwd = _orbits(v)
    size = np.maximum(fwd, bwd)
    seen = size > 1e-9 * size.max()
    if speed == 0 and np.all(np.abs(fwd - bwd)[seen] <= 1e-6 * size.max()):
        return "planar"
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


def _residual(D: np.ndarray) -> float:
    """σ_min/σ_max of D, from above (a conservative residual): σ_min by
    inverse iteration with D's LU (D is near singular at a pole: a few steps
    converge), σ_max from below by ‖D‖_F/√N.  A full SVD cost 9 ms per pole
    at N = 100, most of a Campbell diagram."""
    lu = linalg.lu_factor(D, check_finite=False)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(D.shape[0]) + 1j * rng.standard_normal(D.shape[0])
    for _ in range(3):
        x = linalg.lu_solve(lu, x, trans=2, check_finite=False)      # (DᴴD)⁻¹ x: D⁻ᴴ, then D⁻¹
        x = linalg.lu_solve(lu, x, check_finite=False)
        x /= np.linalg.norm(x)
    smin = np.linalg.norm(D @ x)
    # σ_max from below, at no cost: ‖D‖_F / √N ≤ σ_max (the residual then errs high by at most √N)
    smax = np.linalg.norm(D) / math.sqrt(D.shape[0])
    return float(smin / smax)


def _planes(vecs: list, poles: list) -> list:
    """At rest, a repeated pole (the two planes of an isotropic rotor) has
    a plane of vectors: take its two planar ones (x–z alone, y–z alone)
    where they exist, instead of whatever mix Newton returned."""
    out = list(vecs)
    xdofs = np.sort(np.r_[np.arange(0, len(vecs[0]), 4), np.arange(3, len(vecs[0]), 4)]) if vecs else []
    ydofs = np.sort(np.r_[np.arange(1, len(vecs[0]), 4), np.arange(2, len(vecs[0]), 4)]) if vecs else []
    i = 0
    while i + 1 < len(poles):
        if abs(poles[i + 1] - poles[i]) <= 1e-8 * abs(poles[i]):
            V = np.column_stack([out[i], out[i + 1]])
            planar = []
            for other in (ydofs, xdofs):           # the x-plane mode has no y part, and the other way
                _u, sv, wh = np.linalg.svd(V[other])
                if sv[-1] <= 1e-6 * sv[0]:
                    w = V @ wh[-1].conj()
                    planar.append(w / np.linalg.norm(w))
            if len(planar) == 2:
                out[i], out[i + 1] = planar
            i += 2
        else:
            i += 1
    return out


def rotor_modes(rotor: Rotor, speed: float, n: int = 8, *, shapes: bool = False,
                start: RotorModes | None = None) -> RotorModes:
    """The ``n`` lowest-frequency poles of D(s) with Im s > 0 at spin
    speed ``speed`` (rad/s), every one of them (:func:`.allpoles.all_poles`:
    the companion linearisation in r = s^{1/q}, Newton on D(s) itself, the
    count by the argument principle as the check; a repeated pole, as the
    two planes give at Ω = 0, counts as many times as it is repeated), each
    with its residual σ_min/σ_max, log decrement, whirl and forward
    content.  ``start``: the modes at a nearby speed (a run-up): each
    continued by Newton from there, the count by the argument principle
    the same proof; the full search when that does not hold."""
    with _serial():
        return _rotor_modes(rotor, speed, n, shapes, start)


def _rotor_modes(rotor: Rotor, speed: float, n: int, shapes: bool, start: RotorModes | None = None) -> RotorModes:
    system = rotor.system(speed)
    found = None
    if start is not None and len(start.vectors) >= n and start.speed != speed:
        # a nearby speed: Newton from its poles (and the next one above), the
        # same count as the proof; the full search only if that fails
        seeds = [(m.pole, v) for m, v in zip(start.modes[:n], start.vectors[:n])] + list(start.above[:2])
        found = follow_poles(system, n, seeds)
    if found is None:
        found = all_poles(system, n=n, basis=rotor.pole_basis)
    poles, vecs = found.poles, found.vectors
    if speed == 0:
        vecs = _planes(vecs, poles)
    out = []
    for s, v in zip(poles[:n], vecs[:n]):
        out.append(RotorMode(s, _residual(rotor.dynamic_stiffness(s, speed)), whirl_direction(v, speed),
                             _normalised(v) if shapes else None, forward_content(v)))
    if not found.complete:
        import warnings
        warnings.warn(f"rotor modes at {speed:g} rad/s: the argument principle counts {found.count} poles with "
                      f"Im s < {found.omega_top:.6g} and {found.found} were found", RuntimeWarning, stacklevel=3)
    above = [(s, v) for s, v in zip(poles[n:], vecs[n:])] + list(found.above)
    return RotorModes(float(speed), out, found.complete, found.count, found.omega_top, found.sigma,
                      found.omega_min, list(found.real_poles), list(vecs[:n]), above[:2])


def count_poles(rotor: Rotor, speed: float, omega_max: float, sigma: float | None = None,
                omega_min: float = 1e-3) -> int:
    """The number of zeros of det D(s) in the rectangle omega_min < Im s <
    omega_max, |Re s| < sigma (sigma defaults to 2 omega_max), by the
    argument principle (:func:`.allpoles.count_zeros`)."""
    sigma = float(2 * omega_max if sigma is None else sigma)
    return count_zeros(rotor.system(speed), float(omega_max), sigma, float(omega_min))


class Critical(NamedTuple):
    """A critical speed: where a mode's damped frequency meets the
    excitation's (``order`` × the speed), whatever its whirl."""

    speed: float          # rad/s
    mode: int             # its rank (1 = lowest) among the modes at that speed
    whirl: str
    forward: float        # forward content
    log_dec: float
    pole: complex

    def as_dict(self) -> dict:
        return {"speed": self.speed, "mode": self.mode, "whirl": self.whirl, "forward": self.forward,
                "log_dec": self.log_dec, "pole": [self.pole.real, self.pole.imag]}


class Campbell(NamedTuple):
    speeds: np.ndarray                 # rad/s
    modes: list                        # RotorModes per speed (every pole below each one's omega_top)
    critical_speeds: list              # rad/s: any mode crossing ω = order × Ω, refined
    instability_speed: float | None    # rad/s: the first speed with a pole in the right half plane
    criticals: list = []               # Critical per critical speed
    tracks: np.ndarray | None = None   # (speeds, n): tracks[i, j] = the index in modes[i] of line j
    complete: bool = True              # every speed's search was proven complete


def _crossings(x: np.ndarray, f: np.ndarray) -> list:
    """Where f (sampled at x) changes sign, linearly interpolated."""
    out = []
    for i in range(len(x) - 1):
        if f[i] == 0:
            out.append(float(x[i]))
        elif f[i] * f[i + 1] < 0:
            out.append(float(x[i] - f[i] * (x[i + 1] - x[i]) / (f[i + 1] - f[i])))
    return out


def mac(u: np.ndarray, v: np.ndarray) -> float:
    """The modal assurance criterion |uᴴv|² / (|u|² |v|²)."""
    return float(abs(np.vdot(u, v)) ** 2 / (np.vdot(u, u).real * np.vdot(v, v).real))


def track(prev: RotorModes, cur: RotorModes) -> np.ndarray:
    """perm[j] = the index in ``cur`` of ``prev``'s mode j: matched by shape
    (MAC) and by pole, so that modes that cross or veer keep their lines."""
    from scipy.optimize import linear_sum_assignment
    n = min(len(prev.modes), len(cur.modes))
    cost = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            a, b = prev.modes[i].pole, cur.modes[j].pole
            cost[i, j] = (1 - mac(prev.vectors[i], cur.vectors[j])) + abs(a - b) / max(abs(a), abs(b))
    rows, cols = linear_sum_assignment(cost)
    perm = np.empty(n, int)
    perm[rows] = cols
    return perm


def _refine_critical(rotor: Rotor, lo: float, hi: float, a: RotorMode, b: RotorMode, va, vb, order: float):
    """The speed where one mode's damped frequency equals order × speed,
    between speeds lo and hi where it is ``a`` (vector va) and ``b`` (vb),
    on opposite sides of the line: secant (Illinois) steps on the speed,
    the mode followed by Newton on D(s) from the nearer end's pole and
    vector.  Returns (speed, RotorMode there) or None if Newton loses it."""
    f_lo, f_hi = a.omega - order * lo, b.omega - order * hi
    x = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    got = None
    for _ in range(30):
        t = (x - lo) / (hi - lo)
        s0 = a.pole + t * (b.pole - a.pole)
        got = newton(rotor.system(x), s0, va if t < 0.5 else vb)
        if got is None:
            return None
        fx = got[0].imag - order * x
        if abs(fx) <= 1e-11 * max(abs(x), 1.0) or hi - lo <= 1e-13 * hi:
            break
        if fx * f_lo < 0:
            hi, f_hi, vb = x, fx, got[1]
            f_lo *= 0.5
        else:
            lo, f_lo, va = x, fx, got[1]
            f_hi *= 0.5
        x = lo - f_lo * (hi - lo) / (f_hi - f_lo)
    s1, v1 = got
    v1 = v1 / np.linalg.norm(v1)
    return x, RotorMode(s1, _residual(rotor.dynamic_stiffness(s1, x)), whirl_direction(v1, x), None,
                        forward_content(v1))


def campbell(rotor: Rotor, speeds, n: int = 8, *, order: float = 1.0) -> Campbell:
    """Every pole below the ``n``-th at every speed (rad/s), the critical
    speeds (where any mode's damped frequency meets order × Ω, whatever its
    whirl: found between speeds by the sorted frequencies, which a complete
    search makes continuous, and refined by secant steps) with each one's
    mode, whirl and forward content, the onset of instability (the first
    speed where the largest Re s crosses zero, interpolated) and the mode
    lines (tracked by MAC and pole)."""
    speeds = np.asarray(speeds, float)
    with _serial():
        modes = []
        for w in speeds:              # each speed continued from the one before, the count its proof
            modes.append(_rotor_modes(rotor, w, n, False, modes[-1] if modes else None))
        m = min((len(ms.modes) for ms in modes), default=0)
        om = np.array([[ms.modes[j].omega for j in range(m)] for ms in modes]).reshape(len(speeds), m)
        crit = []
        for j in range(m):
            f = om[:, j] - order * speeds
            for i in range(len(speeds) - 1):
                if f[i] == 0 and speeds[i] > 0:
                    crit.append((float(speeds[i]), j, modes[i].modes[j]))
                elif f[i] * f[i + 1] < 0:
                    a, b = modes[i], modes[i + 1]
                    got = _refine_critical(rotor, speeds[i], speeds[i + 1], a.modes[j], b.modes[j],
                                           a.vectors[j], b.vectors[j], order)
                    if got is None:          # lost by Newton: the grid's interpolation, said as such
                        x = float(speeds[i] - f[i] * (speeds[i + 1] - speeds[i]) / (f[i + 1] - f[i]))
                        got = (x, a.modes[j] if x - speeds[i] < speeds[i + 1] - x else b.modes[j])
                    crit.append((float(got[0]), j, got[1]))
        criticals = [Critical(x, j + 1, md.whirl, md.forward, md.log_dec, md.pole)
                     for x, j, md in sorted(crit, key=lambda c: c[0])]
    # Re s beyond the roundoff of the poles (1e-10 |s|): an undamped rotor's
    # poles come out at ±1e-33 s, which is no instability
    growth = np.array([max([mm.pole.real - 1e-10 * abs(mm.pole) for mm in ms.modes]
                           + [p - 1e-10 * abs(p) for p in ms.real_poles]) for ms in modes])
    unstable = None
    if len(growth):
        if growth[0] >= 0:
            unstable = float(speeds[0])
        else:
            on = _crossings(speeds, growth)
            unstable = on[0] if on else None
    tracks = np.zeros((len(speeds), m), int)
    if len(speeds):
        tracks[0] = np.arange(m)
        for i in range(1, len(speeds)):
            perm = track(modes[i - 1], modes[i])[:m]
            tracks[i] = perm[tracks[i - 1]]
    return Campbell(speeds, modes, [c.speed for c in criticals], unstable, criticals, tracks,
                    all(ms.complete for ms in modes))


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


def _major_axis(rotor: Rotor, unbalances, node: int, speed: float) -> float:
    q = np.linalg.solve(rotor.dynamic_stiffness(1j * speed, speed), unbalance_force(rotor, unbalances, speed))
    X, Y = q[4 * node], q[4 * node + 1]
    return 0.5 * (abs(X + 1j * Y) + abs(X - 1j * Y))


def amplification_from_model(rotor: Rotor, unbalances, node: int, critical: float, *, window: float = 0.15) -> dict:
    """API 684's amplification factor at a critical speed from the model
    itself, whatever grid draws the curve: the peak of the probe's major
    axis within ``window`` (relative) of ``critical`` located to 1e-10 by a
    bounded maximisation of the exact steady response, then the half-power
    speeds N1 < Nc < N2 (major axis = peak/√2) by root finding on each side;
    AF = Nc / (N2 − N1), and the separation margin API 684 then requires
    (AF < 2.5: none; else 17 (1 − 1/(AF − 1.5)) %)."""
    from scipy.optimize import brentq, minimize_scalar
    node = rotor.node_index(node)
    with _serial():
        f = lambda w: _major_axis(rotor, unbalances, node, w)      # noqa: E731
        lo, hi = critical * (1 - window), critical * (1 + window)
        grid = np.linspace(lo, hi, 61)
        vals = np.array([f(w) for w in grid])
        k = int(np.argmax(vals))
        if k in (0, len(grid) - 1):      # rising or falling through the window: no peak of this mode
            return {"critical_speed": float(critical), "peak_speed": None, "peak_amplitude": None,
                    "half_power_speeds": [None, None], "amplification_factor": None,
                    "separation_margin_required_percent": None}
        a, b = grid[k - 1], grid[k + 1]
        opt = minimize_scalar(lambda w: -f(w), bounds=(a, b), method="bounded",
                              options={"xatol": 1e-10 * critical})
        nc, peak = float(opt.x), float(-opt.fun)
        half = peak / math.sqrt(2)

        def side(direction):
            step = 1e-3 * nc
            w = nc
            for _ in range(200):
                w2 = w + direction * step
                if w2 <= 0:
                    return None
                if f(w2) < half:
                    return float(brentq(lambda x: f(x) - half, min(w, w2), max(w, w2), xtol=1e-12 * nc))
                w, step = w2, step * 1.5
            return None

        n1, n2 = side(-1), side(+1)
    af = nc / (n2 - n1) if n1 is not None and n2 is not None and n2 > n1 else None
    sm = None if af is None else (0.0 if af < 2.5 else 17.0 * (1 - 1 / (af - 1.5)))
    return {"critical_speed": float(critical), "peak_speed": nc, "peak_amplitude": peak,
            "half_power_speeds": [n1, n2], "amplification_factor": af, "separation_margin_required_percent": sm}


class Static(NamedTuple):
    """The rotor's static deflection under its weight on rigid supports."""

    nodes_x: np.ndarray          # m
    displacement_y: np.ndarray   # m, per node (gravity along −y)
    loads: dict                  # support node -> vertical reaction (N, upwards positive)
    weight: float                # N, the rotor's (shaft and disks)


def static_deflection(rotor: Rotor, supports=None, g: float = 9.8065) -> Static:
    """The static deflection under gravity (g along −y, the consistent
    masses' weight M g) with x and y held at ``supports`` (nodes; default
    every bearing's), rotations free, as ROSS 2.3.0's ``run_static`` takes
    it (its supports rigid, its seals left out), and each support's
    reaction."""
    nodes = [rotor.node_index(n) for n in (supports if supports is not None else [n for n, _ in rotor.bearings])]
    if not nodes:
        raise ValueError("a static deflection needs at least one support")
    gravity = np.zeros(rotor.N)
    gravity[1::4] = -float(g)
    W = rotor.M @ gravity
    held = sorted({d for n in nodes for d in rotor.node_dofs(n)[:2]})
    free = np.setdiff1d(np.arange(rotor.N), held)
    q = np.zeros(rotor.N)
    q[free] = linalg.solve(rotor.K[np.ix_(free, free)], W[free], assume_a="sym")
    R = rotor.K @ q - W
    x = getattr(rotor.geom, "nodes_x", None)
    return Static(np.asarray(x, float), q[1::4].copy(), {n: float(R[4 * n + 1]) for n in nodes},
                  float(-W[1::4].sum()))


class CriticalMap(NamedTuple):
    """The undamped critical speed map: the natural frequencies against the
    supports' stiffness, and where each line meets each bearing's own."""

    stiffness: np.ndarray        # N/m
    omega: np.ndarray            # rad/s, (modes, stiffnesses): each x-y pair once
    crossings: list              # (bearing node, mode, k (N/m), ω (rad/s)) where ω_mode(k) meets the bearing's k


def undamped_critical_map(rotor: Rotor, stiffness, n: int = 4, supports=None) -> CriticalMap:
    """Each support (``supports``: bearing nodes, default every bearing's)
    made a spring k in x and y with no damper, the rotor at rest: its first
    ``n`` natural frequencies at each k of ``stiffness`` (as ROSS 2.3.0's
    ``run_ucs``: seals left out, gyroscopics off at rest), and where each
    line crosses each bearing's stiffness (a table over speed: kxx at the
    frequency the line has; interpolated in log k)."""
    k_all = np.asarray(stiffness, float)
    if k_all.ndim != 1 or k_all.size < 2 or np.any(k_all <= 0) or np.any(np.diff(k_all) <= 0):
        raise ValueError("stiffness: at least two increasing positive values (N/m)")
    nodes = [n_ for n_, _ in rotor.bearings] if supports is None else [rotor.node_index(s) for s in supports]
    if not nodes:
        raise ValueError("an undamped critical speed map needs at least one support")
    omega = np.zeros((n, k_all.size))
    with _serial():
        for i, k in enumerate(k_all):
            r = Rotor(rotor.geom, [(node, RotorBearing(float(k))) for node in nodes], rotor.disks,
                      rotary_inertia=rotor.rotary_inertia, gyroscopic=rotor.gyroscopic)
            w = np.array(r.modes(0.0, 2 * n).omega)
            omega[:, i] = w[::2][:n]
    crossings = []
    logk = np.log(k_all)
    for node, b in rotor.bearings:
        if node not in nodes:
            continue
        for j in range(n):
            kb = np.array([(b.at(w) if isinstance(b, TabulatedBearing) else b).kxx for w in omega[j]])
            f = np.log(np.maximum(kb, 1e-300)) - logk
            for i in np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)[0]:
                t = f[i] / (f[i] - f[i + 1])
                crossings.append((int(node), j + 1, float(np.exp(logk[i] + t * (logk[i + 1] - logk[i]))),
                                  float(omega[j, i] + t * (omega[j, i + 1] - omega[j, i]))))
    return CriticalMap(k_all, omega, crossings)
