"""A rotor's shaft as a user describes it: sections of their own length,
outer and inner diameter and material, each cut into elements, with
Timoshenko shear (Cowper's coefficient, ROSS's default) switchable.

Per element (cylindrical: the same diameters at both ends) the planar
matrices in (w, θ), with Φ = 12 E I / (κ G A L²) (0 without shear):

* stiffness  E I / ((1 + Φ) L³) [[12, 6L, −12, 6L], [6L, (4 + Φ)L², −6L, (2 − Φ)L²], ...];
* translational mass  ρ A L / (840 (1 + Φ)²) with the entries
  312 + 588Φ + 280Φ², (44 + 77Φ + 35Φ²) L, 108 + 252Φ + 140Φ²,
  −(26 + 63Φ + 35Φ²) L, (8 + 14Φ + 7Φ²) L², −(6 + 14Φ + 7Φ²) L²;
* rotary inertia  ρ I / (30 L (1 + Φ)²) with 36, (3 − 15Φ) L,
  (4 + 5Φ + 10Φ²) L², (−1 − 5Φ + 5Φ²) L²; the gyroscopic matrix is twice
  it (I_p = 2 I), coupling the planes as in ``physics``.

At Φ = 0 these are the Rayleigh element of ``core.shaft.beam_element``
(a uniform ``ShaftGeometry`` rotor keeps that code path, bit for bit).
Checked entry by entry against ROSS 2.3.0's ``ShaftElement``
(test_rotor_sections.py).  Conical sections are not handled yet: a section
has one outer and one inner diameter.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from ...core.choices import check_number


@dataclass(frozen=True)
class Material:
    """Young's modulus E (Pa), density ρ (kg/m³), Poisson's ratio ν; the
    shear modulus G = E / (2 (1 + ν))."""

    name: str
    E: float
    rho: float
    poisson: float = 0.3

    def __post_init__(self):
        for q in ("E", "rho"):
            object.__setattr__(self, q, check_number(f"material {self.name} {q}", getattr(self, q), positive=True))
        nu = check_number(f"material {self.name} poisson", self.poisson)
        if not -1.0 < nu < 0.5:
            raise ValueError(f"material {self.name}: Poisson's ratio must be in (-1, 0.5), got {nu!r}")
        object.__setattr__(self, "poisson", nu)

    @property
    def G(self) -> float:
        return self.E / (2 * (1 + self.poisson))

    @classmethod
    def from_shear_modulus(cls, name: str, E: float, rho: float, G: float) -> Material:
        """A material given E and G (ROSS's ``G_s``): ν = E/(2G) − 1."""
        G = check_number(f"material {name} G", G, positive=True)
        return cls(name, E, rho, E / (2 * G) - 1)


# A small library; a rotor file adds its own by name.
MATERIALS = {
    "steel": Material("steel", E=211e9, rho=7810.0, poisson=0.3),          # ROSS's examples' steel
    "stainless_steel": Material("stainless_steel", E=193e9, rho=8000.0, poisson=0.29),
    "aluminium": Material("aluminium", E=69e9, rho=2700.0, poisson=0.33),
    "titanium": Material("titanium", E=114e9, rho=4430.0, poisson=0.34),
}


@dataclass(frozen=True)
class Section:
    """``length`` (m) of shaft with outer and inner diameter ``od``, ``id``
    (m; 0: solid) of ``material``, cut into ``elements`` equal elements."""

    length: float
    od: float
    id: float = 0.0
    material: Material = MATERIALS["steel"]
    elements: int = 1

    def __post_init__(self):
        check_number("section length", self.length, positive=True)
        check_number("section od", self.od, positive=True)
        check_number("section id", self.id, nonnegative=True)
        if not self.id < self.od:
            raise ValueError(f"section: inner diameter {self.id:g} m must be smaller than the outer {self.od:g} m")
        if int(self.elements) != self.elements or not 1 <= int(self.elements) <= 400:
            raise ValueError(f"section elements must be an integer in [1, 400], got {self.elements!r}")
        object.__setattr__(self, "elements", int(self.elements))

    @property
    def area(self) -> float:
        return math.pi * (self.od ** 2 - self.id ** 2) / 4

    @property
    def inertia(self) -> float:
        return math.pi * (self.od ** 4 - self.id ** 4) / 64

    def kappa(self) -> float:
        """Cowper's shear coefficient of a hollow circle (ROSS's default)."""
        nu, r2 = self.material.poisson, (self.id / self.od) ** 2
        r12 = (1 + r2) ** 2
        return 6 * r12 * (1 + nu) / (r12 * (7 + 6 * nu) + r2 * (20 + 12 * nu))


def _planar(le, EI, rA, rI, phi):
    """(K, M, Nr) of one element, 4 × 4 in (w_a, θ_a, w_b, θ_b)."""
    l, l2, p = le, le * le, phi
    K = EI / ((1 + p) * l ** 3) * np.array([[12, 6 * l, -12, 6 * l],
                                            [6 * l, (4 + p) * l2, -6 * l, (2 - p) * l2],
                                            [-12, -6 * l, 12, -6 * l],
                                            [6 * l, (2 - p) * l2, -6 * l, (4 + p) * l2]])
    m1, m2, m3 = 312 + 588 * p + 280 * p * p, (44 + 77 * p + 35 * p * p) * l, 108 + 252 * p + 140 * p * p
    m4, m5, m6 = (26 + 63 * p + 35 * p * p) * l, (8 + 14 * p + 7 * p * p) * l2, (6 + 14 * p + 7 * p * p) * l2
    M = rA * l / (840 * (1 + p) ** 2) * np.array([[m1, m2, m3, -m4], [m2, m5, m4, -m6],
                                                  [m3, m4, m1, -m2], [-m4, -m6, -m2, m5]])
    r2, r4, r6 = (3 - 15 * p) * l, (4 + 5 * p + 10 * p * p) * l2, (-1 - 5 * p + 5 * p * p) * l2
    Nr = rI / (30 * l * (1 + p) ** 2) * np.array([[36, r2, -36, r2], [r2, r4, -r2, r6],
                                                  [-36, -r2, 36, -r2], [r2, r6, -r2, r4]])
    return K, M, Nr


class SectionedShaft:
    """A shaft of :class:`Section` s, left to right, as the rotor assembles
    it: its nodes, and each element's matrices (``shear``: Timoshenko).  An
    item may be a tuple of sections of one length and element count: coaxial
    layers (a sleeve on a shaft, as ROSS's elements on one node), whose
    matrices add."""

    def __init__(self, sections, shear: bool = True):
        self.sections = tuple(tuple(s) if isinstance(s, (tuple, list)) else (s,) for s in sections)
        if not self.sections:
            raise ValueError("a shaft needs at least one section")
        for layers in self.sections:
            if not layers or len({(s.length, s.elements) for s in layers}) != 1:
                raise ValueError("coaxial layers need one length and one element count")
        self.shear = bool(shear)
        self.per_element = [layers for layers in self.sections for _ in range(layers[0].elements)]
        self.elements = len(self.per_element)
        lengths = np.array([layers[0].length / layers[0].elements for layers in self.per_element])
        self.nodes_x = np.concatenate(([0.0], np.cumsum(lengths)))
        self.length = float(self.nodes_x[-1])
        self.diameter = max(s.od for layers in self.sections for s in layers)          # for drawing

    def element_length(self, e: int) -> float:
        s = self.per_element[e][0]
        return s.length / s.elements

    def element(self, e: int):
        """(K, M, Nr) of element ``e`` (its layers' summed)."""
        le = self.element_length(e)
        out = None
        for s in self.per_element[e]:
            E, rho = s.material.E, s.material.rho
            phi = 12 * E * s.inertia / (s.material.G * s.kappa() * s.area * le * le) if self.shear else 0.0
            mats = _planar(le, E * s.inertia, rho * s.area, rho * s.inertia, phi)
            out = mats if out is None else tuple(a + b for a, b in zip(out, mats))
        return out

    def rho_inertia(self, e: int) -> float:
        """ρ I of element ``e`` (kg m): its diametral inertia per length."""
        return sum(s.material.rho * s.inertia for s in self.per_element[e])

    @property
    def polar_inertia(self) -> float:
        """The shaft's polar inertia (kg m²): Σ ρ 2 I L."""
        return sum(2 * self.rho_inertia(e) * self.element_length(e) for e in range(self.elements))

    @property
    def mass(self) -> float:
        return sum(s.material.rho * s.area * s.length for layers in self.sections for s in layers)
