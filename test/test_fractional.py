"""GL operators against closed forms, Mittag-Leffler and convergence order."""

import numpy as np
import pytest
from scipy import special

from fracdamp_ros.core.fractional import (
    FullGLHistory,
    SOEHistory,
    gl_coefficients,
    gl_derivative,
    gl_weight,
    mittag_leffler_relaxation,
    soe_kernel,
)


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.5, 0.9, 1.0])
def test_gl_coefficients_match_gamma_closed_form(alpha):
    g = gl_coefficients(alpha, 50)
    j = np.arange(50)
    # A_{j+1} = Γ(j-α) / (Γ(-α) Γ(j+1)) = (-1)^j binom(α, j)
    ref = (-1.0) ** j * special.binom(alpha, j)
    np.testing.assert_allclose(g, ref, rtol=1e-12, atol=1e-15)
    if 0 < alpha < 1:
        np.testing.assert_allclose(g[1:], gl_weight(alpha, j[1:]), rtol=1e-12)


@pytest.mark.parametrize("alpha", [0.25, 0.5, 0.75])
def test_caputo_of_manufactured_solution_is_first_order(alpha):
    # x = 1 + t has Caputo D^α x = t^(1-α) / Γ(2-α)
    errs = []
    for n in (200, 400, 800):
        t = np.linspace(0, 1, n + 1)
        d = gl_derivative(1 + t, t[1], alpha, "caputo")
        errs.append(abs(d[-1] - 1 / special.gamma(2 - alpha)))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(np.abs(ratios - 2.0) < 0.15), ratios


def test_riemann_liouville_differs_from_caputo_by_initial_value_term():
    alpha, x0 = 0.4, 2.0
    t = np.linspace(0, 1, 4001)
    f = x0 + np.sin(t)
    diff = gl_derivative(f, t[1], alpha, "riemann_liouville") - gl_derivative(f, t[1], alpha, "caputo")
    ref = x0 * t[1:] ** (-alpha) / special.gamma(1 - alpha)
    # compare away from t = 0 where the term is singular
    np.testing.assert_allclose(diff[2000:], ref[1999:], rtol=2e-3)


def _relaxation(alpha, lam, dt, n, history):
    """Implicit GL for D^α y = -λ y (Caputo, y0 = 1), history on y - 1."""
    hist = history([alpha], [0.0])
    y = np.empty(n + 1)
    y[0] = 1.0
    dta = dt ** (-alpha)
    for i in range(1, n + 1):
        # dta (ỹ_i + lagged) = -λ (ỹ_i + 1)
        lag = hist.lagged()[0]
        yt = (-lam - dta * lag) / (dta + lam)
        hist.push([yt])
        y[i] = yt + 1.0
    return y


@pytest.mark.parametrize("history", [FullGLHistory, SOEHistory])
def test_relaxation_matches_mittag_leffler(history):
    alpha, lam = 0.6, 1.0
    t_check = np.array([0.5, 1.0, 2.0, 4.0])
    ref = mittag_leffler_relaxation(alpha, t_check, lam)
    errs = []
    for dt in (2e-3, 1e-3):
        y = _relaxation(alpha, lam, dt, int(4 / dt), history)
        errs.append(np.max(np.abs(y[np.round(t_check / dt).astype(int)] - ref)))
    assert errs[1] < 2e-3
    assert 1.7 < errs[0] / errs[1] < 2.3   # first order


def test_mittag_leffler_reference_at_alpha_half_closed_form():
    # E_1/2(-√t) = e^t erfc(√t)
    t = np.array([0.1, 1.0, 3.0])
    np.testing.assert_allclose(mittag_leffler_relaxation(0.5, t, 1.0),
                               special.erfcx(np.sqrt(t)), rtol=1e-8)


@pytest.mark.parametrize("alpha", [0.05, 0.5, 0.95])
def test_soe_kernel_relative_error_is_small(alpha):
    k = soe_kernel(alpha)
    assert k.rel_error < 1e-7
    lags = np.array([17, 100, 12345, 10**7])
    approx = np.exp(-np.outer(lags, k.rates)) @ k.weights
    np.testing.assert_allclose(approx, gl_weight(alpha, lags), rtol=1e-7)


def test_soe_history_tracks_full_history_within_bound_over_long_run():
    rng = np.random.default_rng(1)
    z = np.cumsum(rng.standard_normal(30000)) * 1e-3
    full, soe = FullGLHistory([0.3, 0.8], [0.0, 0.0]), SOEHistory([0.3, 0.8], [0.0, 0.0])
    worst = 0.0
    for i, zi in enumerate(z):
        full.push([zi, -zi])
        soe.push([zi, -zi])
        if i % 997 == 0:
            worst = max(worst, float(np.max(np.abs(full.lagged() - soe.lagged()) / soe.error_bound())))
    assert worst <= 1.0
    assert soe.size == 16 + soe.S.shape[1]  # bounded storage


def test_bad_alpha_is_rejected_naming_the_argument():
    with pytest.raises(ValueError, match="alpha"):
        gl_coefficients(1.5, 3)
    with pytest.raises(ValueError, match="alpha"):
        gl_coefficients(float("nan"), 3)
