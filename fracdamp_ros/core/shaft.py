"""Euler–Bernoulli shaft on fractional bearings (paper section 3).

Two DOFs per node (w, θ), consistent mass, ``elements`` elements,
N = 2 (elements + 1) DOFs.  The bearings are a list of (node, Bearing);
each acts on the w of its node (DOF 2·node, 0-based).  The paper's two are
at the first node (DOF 0) and the last (DOF N - 2), the default.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
import math

import numpy as np
from scipy import linalg

from .choices import check_number
from .fractional import check_alpha


@dataclass(frozen=True)
class ShaftGeometry:
    """Paper values by default; d = 0.04 m matches the paper's frequencies."""

    length: float = 1.0          # m
    diameter: float = 0.04       # m
    youngs_modulus: float = 210e9  # Pa
    density: float = 7900.0      # kg/m³
    elements: int = 60

    def __post_init__(self):
        for name in ("length", "diameter", "youngs_modulus", "density"):
            object.__setattr__(self, name, check_number(f"shaft.{name}", getattr(self, name), positive=True))
        if int(self.elements) != self.elements or not 1 <= int(self.elements) <= 2000:
            raise ValueError(f"shaft.elements must be an integer in [1, 2000], got {self.elements!r}")
        object.__setattr__(self, "elements", int(self.elements))

    @property
    def area(self) -> float:
        return math.pi * self.diameter ** 2 / 4

    @property
    def inertia(self) -> float:
        return math.pi * self.diameter ** 4 / 64

    @property
    def n_dofs(self) -> int:
        return 2 * (self.elements + 1)

    @property
    def nodes_x(self) -> np.ndarray:
        return np.linspace(0.0, self.length, self.elements + 1)


@dataclass(frozen=True)
class Bearing:
    """Spring k (N/m) in parallel with a fractional damper c D^α (N s^α/m)."""

    k: float = 1e4
    c: float = 50.0
    alpha: float = 1.0

    def __post_init__(self):
        for name in ("k", "c"):
            object.__setattr__(self, name, check_number(f"bearing {name}", getattr(self, name), nonnegative=True))
        object.__setattr__(self, "alpha", check_alpha(self.alpha))

    def support_stiffness(self, omega: float) -> complex:
        """Complex dynamic stiffness k + c (iω)^α (eq. 18)."""
        return self.k + self.c * (1j * omega) ** self.alpha


# π to extended precision, for the extended-precision assembly below
_PI_LD = np.longdouble("3.14159265358979323846264338327950288")


def beam_element(geom: ShaftGeometry, dtype=float):
    """Element stiffness and consistent mass (4×4) of one beam element,
    computed in ``dtype`` (np.longdouble for the refinement of the modes)."""
    one = dtype(1)
    pi = _PI_LD if dtype is np.longdouble else math.pi
    le = one * geom.length / geom.elements
    d = one * geom.diameter
    EI = one * geom.youngs_modulus * (pi * d**4 / 64)
    rA = one * geom.density * (pi * d**2 / 4)
    l, l2 = le, le * le
    Ke = EI / le**3 * np.array([[12, 6 * l, -12, 6 * l],
                                [6 * l, 4 * l2, -6 * l, 2 * l2],
                                [-12, -6 * l, 12, -6 * l],
                                [6 * l, 2 * l2, -6 * l, 4 * l2]], dtype=dtype)
    Me = rA * le / 420 * np.array([[156, 22 * l, 54, -13 * l],
                                   [22 * l, 4 * l2, 13 * l, -3 * l2],
                                   [54, 13 * l, 156, -22 * l],
                                   [-13 * l, -3 * l2, -22 * l, 4 * l2]], dtype=dtype)
    return Ke, Me


def assemble(geom: ShaftGeometry, dtype=float):
    """Global shaft mass and stiffness (dense N×N; bandwidth 4)."""
    Ke, Me = beam_element(geom, dtype)
    N = geom.n_dofs
    K = np.zeros((N, N), dtype)
    M = np.zeros((N, N), dtype)
    for e in range(geom.elements):
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += Ke
        M[s, s] += Me
    return M, K


def _banded_product(A, P, half_bandwidth: int = 3):
    """A @ P for a banded A (the FE matrices: two DOFs per node, so 3 off
    the diagonal), diagonal by diagonal: O(N²) instead of O(N³), which
    matters in np.longdouble (no BLAS)."""
    n = A.shape[0]
    out = np.zeros_like(P)
    for o in range(-half_bandwidth, half_bandwidth + 1):
        d = np.diagonal(A, o)[:, None]
        if o >= 0:
            out[:n - o] += d * P[o:]
        else:
            out[-o:] += d * P[:n + o]
    return out


class Shaft:
    """A shaft and its two bearings: matrices, static deflection, modal basis."""

    def __init__(self, geom: ShaftGeometry = ShaftGeometry(),
                 left: Bearing = Bearing(), right: Bearing | None = None, *,
                 bearings=None):
        """The bearings: ``bearings``, a list of (node, Bearing) (any number,
        at distinct nodes, sorted by node), or the paper's two end bearings
        ``left`` and ``right`` (``right`` defaults to ``left``)."""
        self.geom = geom
        if bearings is None:
            bearings = [(0, left), (geom.elements, left if right is None else right)]
        bearings = sorted(((int(n), b) for n, b in bearings), key=lambda nb: nb[0])
        nodes = [n for n, _ in bearings]
        if not bearings:
            raise ValueError("a shaft needs at least one bearing")
        if len(set(nodes)) != len(nodes):
            raise ValueError(f"two bearings on one node {nodes}: combine them into one")
        for n, b in bearings:
            if not 0 <= n <= geom.elements:
                raise ValueError(f"bearing node must be in [0, {geom.elements}], got {n}")
            if not isinstance(b, Bearing):
                raise TypeError(f"bearing at node {n} must be a Bearing, got {b!r}")
        self.bearing_nodes = np.array(nodes)
        self.bearings = [b for _, b in bearings]
        self.M, self.K_shaft = assemble(geom)
        N = geom.n_dofs
        self.N = N
        self.bearing_dofs = 2 * self.bearing_nodes        # w of each bearing's node
        self.end_dof = N - 2
        self._modal = None

    def with_bearing(self, j: int, **changes) -> "Shaft":
        b = list(self.bearings)
        b[j] = replace(b[j], **changes)
        s = Shaft.__new__(Shaft)
        s.__dict__.update(self.__dict__)
        s.bearings = b
        if "k" in changes:
            s._modal = None
        return s

    @property
    def k(self):
        return np.array([b.k for b in self.bearings])

    @property
    def c(self):
        return np.array([b.c for b in self.bearings])

    @property
    def alpha(self):
        return np.array([b.alpha for b in self.bearings])

    def stiffness(self) -> np.ndarray:
        """K = K_shaft + Σ k_j e_j e_jᵀ (eqs. 23-24)."""
        K = self.K_shaft.copy()
        K[self.bearing_dofs, self.bearing_dofs] += self.k
        return K

    def system(self):
        """D(s) = M s² + K + Σ c_j s^α_j e_j e_jᵀ as an :class:`~.allpoles.FractionalSystem`
        (its every pole in a band: :func:`~.allpoles.all_poles`)."""
        from .allpoles import FractionalSystem
        return FractionalSystem(self.M, np.zeros((self.N, self.N)), self.stiffness(),
                                tuple((int(d), b.c, b.alpha) for d, b in zip(self.bearing_dofs, self.bearings)))

    def viscous_state_matrix(self) -> np.ndarray:
        """A of ẋ = A x, x = (u, u̇), for viscous dampers (the c_j as
        dashpots): the linearised quadratic eigenproblem of the poles, and
        the matrix exponential of the exact viscous response."""
        N = self.N
        C = np.zeros((N, N))
        C[self.bearing_dofs, self.bearing_dofs] = self.c
        Minv = np.linalg.inv(self.M)
        return np.block([[np.zeros((N, N)), np.eye(N)], [-Minv @ self.stiffness(), -Minv @ C]])

    def node_dof(self, node: int, rotation: bool = False) -> int:
        if not 0 <= node <= self.geom.elements:
            raise ValueError(f"node must be in [0, {self.geom.elements}], got {node}")
        return 2 * node + (1 if rotation else 0)

    def static_deflection(self, end_displacement: float = 3e-3, dof: int | None = None) -> np.ndarray:
        """Static shape with ``end_displacement`` imposed at ``dof`` (default:
        w of the right end) and no other load: the paper's seismic start."""
        dof = self.end_dof if dof is None else dof
        K = self.stiffness()
        free = np.setdiff1d(np.arange(self.N), [dof])
        u = np.zeros(self.N)
        u[dof] = end_displacement
        u[free] = linalg.solve(K[np.ix_(free, free)], -K[free, dof] * end_displacement,
                               assume_a="sym")
        return u

    def undamped_modes(self):
        """(ω0², Φ0): eigenpairs of (K, M) with K_supp = k, mass-normalised
        (Φ0ᵀ M Φ0 = I), ascending.

        The eigenvalues spread over 10 decades, and in double precision the
        low ones carry an error of about ε λ_max/λ (1e-8 relative for mode 1).
        They are therefore refined by the Rayleigh quotient of each computed
        vector with K and M assembled and multiplied in extended precision
        (np.longdouble): the vectors' error enters squared, leaving ~1e-14.
        """
        if self._modal is None:       # also sets self.vector_error (relative error of each Φ0 column)
            lam, phi = linalg.eigh(self.stiffness(), self.M)
            lam = self._rayleigh_refined(phi, lam)
            self._modal = (np.clip(lam, 0.0, None), phi)
        return self._modal

    def _rayleigh_refined(self, phi, lam):
        """Rayleigh quotients φᵀKφ / φᵀMφ in extended precision, and one
        first-order correction of the vectors from the extended-precision
        residual, e_i = Σ_j φ_j φ_jᵀ r_i / (λ_i - λ_j).  Sets
        ``self.vector_error``: the size of the correction a second pass
        would still make (M-norm), an a-posteriori estimate of how well the
        columns of Φ0 (and the bearing rows u_i) are known."""
        ld = np.longdouble
        M, K = assemble(self.geom, ld)
        K[self.bearing_dofs, self.bearing_dofs] += self.k.astype(ld)

        def quotient_and_correction(phi):
            P = phi.astype(ld)
            KP, MP = _banded_product(K, P), _banded_product(M, P)
            rq = np.einsum("ij,ij->j", P, KP) / np.einsum("ij,ij->j", P, MP)
            lamf = rq.astype(float)
            R = (KP - rq * MP).astype(float)             # residuals, one column per mode
            with np.errstate(divide="ignore", invalid="ignore"):
                C = (phi.T @ R) / (lamf[None, :] - lamf[:, None])
            C[~np.isfinite(C)] = 0.0
            np.fill_diagonal(C, 0.0)
            return lamf, C

        lamf, C = quotient_and_correction(phi)
        phi[:] = phi + phi @ C                           # (K - λ_i M)(φ_i + e_i) ≈ 0
        phi /= np.sqrt(np.einsum("ij,ij->j", phi, self.M @ phi))
        lamf, C = quotient_and_correction(phi)
        self.vector_error = np.linalg.norm(C, axis=0)
        return lamf
