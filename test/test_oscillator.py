"""The 1-DOF fractional oscillator against independent references."""
import math

import numpy as np
import pytest
from scipy import optimize

from fracdamp_ros.core.oscillator import (
    OscillatorParams,
    _impulse_changes_sign,
    critical_damping,
    exact_response,
    poles,
    response,
    viscous_response,
)


def test_poles_closed_forms_at_alpha_0_and_1():
    p0 = poles(OscillatorParams(1, 1, 1, 0.0))
    assert p0.omega_d == pytest.approx(math.sqrt(2), rel=1e-14)
    p1 = poles(OscillatorParams(1, 1, 1, 1.0))
    assert p1.omega_d == pytest.approx(math.sqrt(3) / 2, rel=1e-14)
    assert p1.decay_rate == pytest.approx(0.5, rel=1e-14)
    # general m, c, k at α = 1: ω0 √(1-ξ²)
    m, c, k = 2.0, 0.7, 5.0
    w0, xi = math.sqrt(k / m), c / (2 * math.sqrt(k * m))
    assert poles(OscillatorParams(m, c, k, 1.0)).omega_d == pytest.approx(w0 * math.sqrt(1 - xi**2), rel=1e-13)


@pytest.mark.parametrize("alpha", [1 / math.sqrt(2), math.pi / 4, 0.123456789, 0.97])
def test_poles_at_irrational_alpha_match_direct_root_finding(alpha):
    p = OscillatorParams(1.3, 0.8, 2.1, alpha)
    pr = poles(p)
    assert pr.residual < 1e-13

    def f(v):
        s = complex(v[0], v[1])
        r = p.m * s * s + p.c * s ** alpha + p.k
        return [r.real, r.imag]
    # independent: 2-D root finder on (5) from the undamped pole
    sol = optimize.root(f, [0.0, math.sqrt(p.k / p.m)], tol=1e-13)
    assert np.max(np.abs(f(sol.x))) < 1e-12
    assert pr.poles[0].real == pytest.approx(sol.x[0], abs=1e-10)
    assert pr.poles[0].imag == pytest.approx(sol.x[1], abs=1e-10)


@pytest.mark.parametrize("alpha", np.linspace(0.05, 0.95, 10))
def test_exactly_one_conjugate_pair_for_fractional_alpha(alpha):
    pr = poles(OscillatorParams(1, 1, 1, alpha), max_denominator=12)
    assert int(pr.r_true.sum()) == 2
    assert pr.poles[0] == pytest.approx(np.conj(pr.poles[1]))
    assert pr.omega_d > 0 and pr.decay_rate > 0


def test_damped_frequency_falls_from_sqrt2_to_0866_with_alpha():
    w = [poles(OscillatorParams(1, 1, 1, a)).omega_d for a in np.linspace(0, 1, 21)]
    assert w[0] == pytest.approx(math.sqrt(2)) and w[-1] == pytest.approx(0.8660254, rel=1e-7)
    # (not monotone: ω_d first rises slightly, peaks near α ≈ 0.15, then falls)
    assert max(w) < 1.43 and np.all(np.diff(w[5:]) < 0)


@pytest.mark.parametrize("exc,x0", [("ic", 1.0), ("impulse", 0.0), ("step", 0.0)])
def test_viscous_limit_matches_closed_form_second_order(exc, x0):
    p = OscillatorParams(1.0, 0.4, 4.0, 1.0)
    errs = []
    for dt in (4e-3, 2e-3):
        r = response(p, exc, x0=x0, dt=dt, t_end=10.0)
        errs.append(np.max(np.abs(r.x - viscous_response(p, r.t, exc, x0=x0))))
    assert errs[1] < 2e-5
    assert 3.5 < errs[0] / errs[1] < 4.5   # Newmark: second order at α = 1


def test_alpha_zero_is_undamped_with_stiffness_k_plus_c():
    p = OscillatorParams(1.0, 3.0, 1.0, 0.0)
    w = 2.0
    errs = []
    for dt in (2e-3, 1e-3):
        r = response(p, "ic", x0=0.0, v0=1.0, dt=dt, t_end=5.0, form="riemann_liouville")
        errs.append(np.max(np.abs(r.x - np.sin(w * r.t) / w)))
    assert errs[1] < 1e-5
    assert 3.5 < errs[0] / errs[1] < 4.5


@pytest.mark.parametrize("scheme", ["newmark", "euler"])
@pytest.mark.parametrize("exc,x0", [("ic", 1.0), ("impulse", 0.0), ("step", 0.0)])
def test_fractional_response_converges_first_order_to_inverse_laplace(scheme, exc, x0):
    p = OscillatorParams(1.0, 1.0, 1.0, 0.5)
    t = np.array([0.5, 1.0, 2.0, 5.0, 10.0])
    ref = exact_response(p, t, exc, x0=x0)
    errs = []
    for dt in (1e-2, 5e-3, 2.5e-3):
        r = response(p, exc, x0=x0, dt=dt, t_end=10.0, scheme=scheme)
        errs.append(np.max(np.abs(r.x[np.round(t / dt).astype(int)] - ref)))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 1.8) & (ratios < 2.2)), ratios
    assert errs[-1] < (3e-4 if scheme == "newmark" else 3e-3)


def test_exact_reference_reduces_to_mittag_leffler_without_mass_term_limit():
    # with m → 0 the IC response of c D^α x + k x = 0 is E_α(-(k/c) t^α)
    from fracdamp_ros.core.fractional import mittag_leffler_relaxation
    p = OscillatorParams(1e-8, 1.0, 1.0, 0.5)
    t = np.array([1.0, 3.0])
    np.testing.assert_allclose(exact_response(p, t, "ic", x0=1.0),
                               mittag_leffler_relaxation(0.5, t, 1.0), rtol=1e-3)


def test_history_bounded_matches_full():
    p = OscillatorParams(1.0, 1.0, 1.0, 0.3)
    a = response(p, "step", dt=1e-3, t_end=30.0, history="full")
    b = response(p, "step", dt=1e-3, t_end=30.0, history="soe")
    assert np.max(np.abs(a.x - b.x)) < 1e-8


def test_critical_damping_numerical_criterion_brackets_viscous_value():
    # α = 1: sign change below 2√(km) = 2, none above
    assert _impulse_changes_sign(1.0, 1.9)
    assert not _impulse_changes_sign(1.0, 2.05)


def test_critical_damping_fractional_and_its_absence():
    cd = critical_damping(1.0, 1.0, 0.9)
    assert cd.exists
    c = cd.c_critical
    # independent check with the exact (inverse Laplace) impulse response
    t = np.linspace(0.2, 30, 300)
    below = exact_response(OscillatorParams(1, 0.97 * c, 1, 0.9), t, "impulse")
    above = exact_response(OscillatorParams(1, 1.03 * c, 1, 0.9), t, "impulse")
    assert below.min() < 0 < above.min()
    none = critical_damping(1.0, 1.0, 0.3)
    assert not none.exists and none.c_critical is None and "every c" in none.reason


def test_critical_damping_scales_with_m_and_k():
    a = critical_damping(1.0, 1.0, 0.8).c_critical
    b = critical_damping(2.0, 8.0, 0.8).c_critical   # ω0 = 2
    assert b == pytest.approx(a * 8.0 * 2.0 ** -0.8, rel=1e-3)


@pytest.mark.parametrize("kw,name", [(dict(m=-1), "m"), (dict(alpha=1.2), "alpha"),
                                     (dict(c=float("nan")), "c"), (dict(k=float("inf")), "k")])
def test_bad_parameters_name_the_argument(kw, name):
    with pytest.raises(ValueError, match=rf"^{name} "):
        OscillatorParams(**{**dict(m=1, c=1, k=1, alpha=0.5), **kw})
