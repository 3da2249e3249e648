"""The shaft against an exact solution of its semi-discrete model (Laplace
domain, inverted on two Bromwich lines), and the substeps that make the
real-time step accurate."""
import numpy as np
import pytest

from fracdamp_ros.core.exact import shaft_exact_response, viscous_exact_response
from fracdamp_ros.core.newmark import DEFAULT_SUBSTEPS, NewmarkGL
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry
from fracdamp_ros.models.shaft import SEISMIC_CASES, ShaftPlant, run_seismic_case

RELEASE = 3e-3
pytestmark = pytest.mark.xdist_group("exact")   # one worker: the module's exact responses computed once


def _case_shaft(case):
    cfg = SEISMIC_CASES[case]
    b = Bearing(cfg["k"], cfg["c"], cfg["alpha"])
    return Shaft(ShaftGeometry(), b, b)


@pytest.fixture(scope="module")
def exact():
    """Exact right-end response of the four seismic cases, T = 1 s, 1 ms."""
    out = {}
    for case in SEISMIC_CASES:
        sh = _case_shaft(case)
        out[case] = shaft_exact_response(sh, 1.0, 1e-3, x0=sh.static_deflection(RELEASE))
    return out


def test_two_bromwich_lines_agree_and_truncation_is_small(exact):
    for case in (3, 4):
        sh = _case_shaft(case)
        other = shaft_exact_response(sh, 1.0, 1e-3, x0=sh.static_deflection(RELEASE), sigma_T=16.0, T=2.7)
        assert np.max(np.abs(other.x - exact[case].x)) < 1e-7 * RELEASE
        assert exact[case].modal_truncation < 3e-6 * RELEASE


def test_viscous_reference_equals_the_matrix_exponential(exact):
    for case in (1, 2):                             # alpha = 1: no fractional operator at all
        sh = _case_shaft(case)
        ref = viscous_exact_response(sh, 1.0, 1e-3, x0=sh.static_deflection(RELEASE))
        assert np.max(np.abs(exact[case].x - ref)) < 2e-5 * RELEASE


@pytest.mark.parametrize("case", [1, 2, 3, 4])
def test_default_substeps_put_every_seismic_case_within_one_percent(exact, case):
    w1 = run_seismic_case(case, history="soe", substeps=1)[1][1:]
    w = run_seismic_case(case, history="soe", substeps=DEFAULT_SUBSTEPS)[1][1:]
    err1 = np.max(np.abs(w1 - exact[case].x)) / RELEASE
    err = np.max(np.abs(w - exact[case].x)) / RELEASE
    assert err < 0.01, f"case {case}: {100 * err:.3f} % of the release"
    assert err < err1 or err1 < 1e-4       # and better than the single step
    if case == 4:
        assert err1 > 0.2                   # the failure substeps fix: 24 % at the paper's step


def test_first_order_in_the_substep(exact):
    errs = [np.max(np.abs(run_seismic_case(4, history="soe", substeps=s)[1][1:] - exact[4].x))
            for s in (8, 16, 32, 64)]
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.4)), ratios


def test_step_force_at_mid_span_against_exact():
    b = Bearing(1e4, 1000.0, 0.5)
    sh = Shaft(ShaftGeometry(), b, b)
    F = np.zeros(sh.N)
    F[sh.node_dof(30)] = 20.0
    ref = shaft_exact_response(sh, 0.5, 1e-3, force=F, out_dof=sh.node_dof(30))
    errs = []
    for s in (1, 4, 16):
        p = ShaftPlant(ShaftGeometry(), b, b, dt=1e-3, substeps=s, history="soe")
        p.set_force(30, 20.0)
        w = p.integrator.advance(500, p.force, p.base, record_dofs=[sh.node_dof(30)]).u[:, 0]
        errs.append(np.max(np.abs(w - ref.x)))
    peak = np.max(np.abs(ref.x))
    assert errs[-1] < 2e-3 * peak
    assert errs[0] / errs[1] > 3.0 and errs[1] / errs[2] > 3.0      # first order: ×4 per ×4


def test_composed_map_equals_the_fine_steps_and_full_history():
    """T(Δt) = T(h)^s is the explicit fine stepping, and SOE matches full GL."""
    sh = Shaft(ShaftGeometry(elements=8), Bearing(1e4, 300.0, 0.4), Bearing(2e4, 50.0, 0.7))
    u0 = sh.static_deflection(1e-3)
    F = np.zeros(sh.N)
    F[sh.node_dof(4)] = 5.0
    runs = {}
    for hist in ("soe", "full"):
        ig = NewmarkGL(sh.M, sh.K_shaft, sh.bearing_dofs, sh.k, sh.c, sh.alpha, 1e-3,
                       u0=u0, history=hist, substeps=8)
        runs[hist] = ig.advance(300, F, None, record_dofs=[sh.end_dof]).u[:, 0]
        bound = ig.history_error_bound()
    loop = NewmarkGL(sh.M, sh.K_shaft, sh.bearing_dofs, sh.k, sh.c, sh.alpha, 1e-3,
                     u0=u0, history="soe", substeps=8)
    stepped = []
    for _ in range(300):
        loop._step(F, loop.yprev.copy())
        stepped.append(loop.u[sh.end_dof])
    scale = np.max(np.abs(runs["soe"]))
    np.testing.assert_allclose(runs["soe"], stepped, rtol=0, atol=1e-11 * scale)
    np.testing.assert_allclose(runs["soe"], runs["full"], rtol=0, atol=1e-6 * scale)
    assert bound == 0.0                      # full history: exact
