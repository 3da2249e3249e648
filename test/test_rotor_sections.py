"""A rotor of sections (stepped, hollow, Timoshenko or Rayleigh):
converged to the closed-form frequencies of a pinned–pinned Timoshenko and
Rayleigh beam at the orders of the elements, equal to the uniform rotor
where it is one, and equal to ROSS 2.3.0 entry by entry (M, K, G, K_sdt)
and in its modes on a stepped hollow rotor with shear."""
import math

import numpy as np
import pytest
from rossutil import assert_modes_equal_ross

from fracdamp_ros.core.shaft import ShaftGeometry
from fracdamp_ros.models.rotor.physics import Disk, Rotor, RotorBearing
from fracdamp_ros.models.rotor.sections import MATERIALS, Material, Section, SectionedShaft

STEEL = MATERIALS["steel"]


def _pinned_beam(section, n, shear):
    """The n-th bending frequency (rad/s) of a pinned–pinned beam of one
    uniform section: the root of E I k⁴ − (ρA + ρI k² + ρ E I k²/(κG)) ω²
    + ρ² I ω⁴/(κG) = 0 with k = nπ/L (Timoshenko; without shear the
    Rayleigh beam's ω² = E I k⁴ / (ρA + ρI k²))."""
    m = section.material
    E, rho, A, I = m.E, m.rho, section.area, section.inertia
    k = n * math.pi / section.length
    b, c = rho * A + rho * I * k * k, E * I * k ** 4
    if not shear:
        return math.sqrt(c / b)
    kG = section.kappa() * m.G
    a, b = rho * rho * I / kG, b + rho * E * I * k * k / kG
    return math.sqrt((b - math.sqrt(b * b - 4 * a * c)) / (2 * a))


@pytest.mark.parametrize("shear, order", [(True, 1.9), (False, 3.5)])
def test_a_pinned_beam_converges_to_its_closed_form(shear, order):
    """A short thick hollow shaft (L/D = 5, where shear lowers the third
    frequency by ~20 %) on rigid supports, not spinning: the first three
    bending frequencies converge to the closed form as the elements
    double, at the element's order."""
    errs = []
    for ne in (10, 20, 40):
        s = Section(0.6, 0.12, 0.04, STEEL, ne)
        rotor = Rotor(SectionedShaft([s], shear=shear), [(0, RotorBearing(1e16)), (ne, RotorBearing(1e16))],
                      gyroscopic=False)
        w = np.array(rotor.modes(0.0, 6).omega)[::2][:3]          # each frequency twice: x and y
        ref = np.array([_pinned_beam(s, n, shear) for n in (1, 2, 3)])
        errs.append(np.abs(w / ref - 1))
    errs = np.array(errs)
    assert np.all(errs[-1] < 1e-3), errs
    assert np.all(np.log2(errs[0] / errs[1]) > order) and np.all(np.log2(errs[1] / errs[2]) > order), errs
    if shear:    # shear matters here: the Rayleigh beam's third frequency is far above
        s = Section(0.6, 0.12, 0.04, STEEL, 1)
        assert _pinned_beam(s, 3, False) > 1.2 * _pinned_beam(s, 3, True)


def test_one_uniform_section_without_shear_is_the_uniform_rotor():
    m = Material("m", E=205e9, rho=7850.0, poisson=0.29)
    sec = SectionedShaft([Section(1.2, 0.05, 0.0, m, 12)], shear=False)
    uni = ShaftGeometry(length=1.2, diameter=0.05, youngs_modulus=205e9, density=7850.0, elements=12)
    bearings = [(0, RotorBearing(1e6, 300.0, 0.5)), (12, RotorBearing(2e6, 100.0, 0.5))]
    disks = [(5, Disk(9.0, 0.04, 0.07))]
    a, b = Rotor(sec, bearings, disks), Rotor(uni, bearings, disks)
    for A, B in ((a.M, b.M), (a.K, b.K), (a.G, b.G), (a.Ksdt, b.Ksdt)):
        np.testing.assert_allclose(A, B, rtol=0, atol=1e-14 * np.abs(B).max())
    assert a.polar_inertia == pytest.approx(b.polar_inertia, rel=1e-14)
    np.testing.assert_array_equal(a.geom.nodes_x[[0, -1]], [0.0, 1.2])


def test_bad_sections_and_materials_are_refused():
    with pytest.raises(ValueError, match="inner diameter"):
        Section(0.1, 0.05, 0.05)
    with pytest.raises(ValueError, match="Poisson"):
        Material("rubberish", E=1e6, rho=1000.0, poisson=0.5)
    with pytest.raises(ValueError, match="elements"):
        Section(0.1, 0.05, elements=0)
    with pytest.raises(ValueError, match="at least one section"):
        SectionedShaft([])


# a stepped, hollow rotor: journal, a bored body, an overhung seat
SECTIONS = [(0.2, 0.05, 0.0, 2), (0.5, 0.08, 0.03, 4), (0.3, 0.05, 0.01, 3)]


@pytest.fixture(scope="module")
def rs():
    return pytest.importorskip("ross")


def _pair(rs, shear):
    mat = Material("steel_test", E=211e9, rho=7810.0, poisson=0.3)
    rmat = rs.Material(name="steel_test", rho=7810.0, E=211e9, Poisson=0.3)
    els = [rs.ShaftElement(length / n, idl=i_d, odl=o_d, material=rmat, shear_effects=shear, rotary_inertia=True,
                           gyroscopic=True) for length, o_d, i_d, n in SECTIONS for _ in range(n)]
    ne = len(els)
    ross_rotor = rs.Rotor(els, [rs.DiskElement(n=4, m=10.0, Id=0.05, Ip=0.1)],
                          [rs.BearingElement(n=0, kxx=1e6, cxx=300.0, kyy=1.4e6, cyy=400.0),
                           rs.BearingElement(n=7, kxx=2e6, cxx=500.0)])
    ours = Rotor(SectionedShaft([Section(length, o_d, i_d, mat, n) for length, o_d, i_d, n in SECTIONS], shear=shear),
                 [(0, RotorBearing(kxx=1e6, cxx=300.0, kyy=1.4e6, cyy=400.0)), (7, RotorBearing(2e6, 500.0))],
                 [(4, Disk(10.0, 0.05, 0.1))])
    lateral = np.array([6 * n + q for n in range(ne + 1) for q in (0, 1, 3, 4)])
    return ross_rotor, ours, lateral


@pytest.mark.xdist_group("ross")
@pytest.mark.parametrize("shear", [True, False])
def test_stepped_hollow_rotor_equals_ross(rs, shear):
    ross_rotor, ours, lat = _pair(rs, shear)
    sub = lambda A: A[np.ix_(lat, lat)]  # noqa: E731
    C_b, K_b = ours.linearised(1.0)            # α = 1: the bearings' k and c exactly
    for name, a, b in (("M", ours.M, sub(ross_rotor.M())), ("G", ours.G, sub(ross_rotor.G())),
                       ("Ksdt", ours.Ksdt, sub(ross_rotor.Ksdt())), ("K", K_b, sub(ross_rotor.K(0.0))),
                       ("C", C_b, sub(ross_rotor.C(0.0)))):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.abs(b).max(), err_msg=name)
    assert len(list(assert_modes_equal_ross(ours, ross_rotor, (0.0, 1500.0), 8))) == 2
