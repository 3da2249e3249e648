"""FE shaft, complex eigenmodes and Newmark–GL against independent references."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import linalg

from fracdamp_ros.core.eigen import complex_modes
from fracdamp_ros.core.newmark import NewmarkGL, NumericalDivergence
from fracdamp_ros.core.oscillator import OscillatorParams, exact_response
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry
from fracdamp_ros.models.shaft import ShaftPlant, run_seismic_case

FREE_FREE = np.array([4.730040745, 7.853204624, 10.99560784, 14.13716549])
GEOM = ShaftGeometry()


def _beam_omega(beta_l, g=GEOM):
    return beta_l ** 2 * math.sqrt(g.youngs_modulus * g.inertia / (g.density * g.area * g.length ** 4))


def test_soft_bearings_give_free_free_frequencies():
    lam, _ = Shaft(GEOM, Bearing(1e-6, 0, 1)).undamped_modes()
    w = np.sqrt(lam)
    assert w[0] < 1e-2 and w[1] < 1e-2            # two rigid-body modes
    np.testing.assert_allclose(w[2:6], _beam_omega(FREE_FREE), rtol=5e-6)  # 60-element mesh error


@pytest.mark.parametrize("left,right,rigid", [
    (Bearing(0, 0, 1.0), Bearing(0, 0, 1.0), 2),        # free-free
    (Bearing(0, 50, 0.5), Bearing(0, 50, 1.0), 2),      # dampers only: nothing holds it at ω = 0
    (Bearing(0, 50, 1.0), Bearing(1e4, 50, 1.0), 1),    # one spring: rocking about it is free
    (Bearing(0, 50, 0.0), Bearing(0, 50, 0.0), 0),      # α = 0: the dampers are springs c
])
def test_rigid_body_modes_are_finite_and_flagged(left, right, rigid):
    import json
    shaft = Shaft(GEOM, left, right)
    res = complex_modes(shaft, 6)
    json.dumps(res.as_dict(), allow_nan=False)           # raises on NaN/Inf
    assert [m.rigid_body for m in res.modes] == [True] * rigid + [False] * (6 - rigid)
    assert all(m.omega == 0.0 and m.loss_factor == 0.0 and m.residual < 1e-13 for m in res.modes[:rigid])
    if left.k == right.k == 0 and left.alpha > 0:
        np.testing.assert_allclose(res.omega[2:6], _beam_omega(FREE_FREE), rtol=2e-3)  # dampers ~ 1e-3 shift
    if left.alpha == right.alpha == 0:                  # equals the springs-only shaft with k = c
        ref = complex_modes(Shaft(GEOM, Bearing(50, 0, 1.0)), 6)
        np.testing.assert_allclose(res.omega, ref.omega, rtol=1e-10)


def test_stiff_bearings_give_pinned_pinned_frequencies():
    lam, _ = Shaft(GEOM, Bearing(1e13, 0, 1)).undamped_modes()
    np.testing.assert_allclose(np.sqrt(lam[:4]), _beam_omega(np.pi * np.arange(1, 5)), rtol=1e-5)


def test_mesh_convergence_is_fourth_order():
    errs = []
    for ne in (4, 8, 16):
        lam, _ = Shaft(ShaftGeometry(elements=ne), Bearing(1e13, 0, 1)).undamped_modes()
        errs.append(abs(math.sqrt(lam[2]) / _beam_omega(3 * np.pi) - 1))
    assert errs[0] / errs[1] > 12 and errs[1] / errs[2] > 12


@pytest.mark.parametrize("c,alpha", [(50, 1.0), (1000, 1.0), (5000, 0.6), (50, 0.6), (1000, 0.3)])
def test_complex_modes_satisfy_the_nonlinear_eigenproblem(c, alpha):
    shaft = Shaft(GEOM, Bearing(1e4, c, alpha))
    res = complex_modes(shaft, 10)
    for m in res.modes:
        assert m.residual < 1e-12
        # ω_r really is Re √λ_r of the problem evaluated at ω_r (fixed point)
        assert m.omega == pytest.approx(np.sqrt(m.lam).real, rel=1e-10)
        Kstar = shaft.K_shaft.astype(complex)
        Kstar[shaft.bearing_dofs, shaft.bearing_dofs] += [b.support_stiffness(m.omega) for b in shaft.bearings]
        smin = linalg.svdvals(Kstar - m.lam * shaft.M)[-1]
        assert smin < 1e-9 * np.linalg.norm(Kstar, 2)
    assert len(set(np.round(res.omega, 6))) == 10   # ten distinct modes


def test_light_viscous_damping_matches_quadratic_eigenproblem():
    shaft = Shaft(GEOM, Bearing(1e4, 2.0, 1.0))
    res = complex_modes(shaft, 6)
    N = shaft.N
    C = np.zeros((N, N))
    C[shaft.bearing_dofs, shaft.bearing_dofs] = 2.0
    K = shaft.stiffness()
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-K, -C]])
    Bm = np.block([[np.eye(N), np.zeros((N, N))], [np.zeros((N, N)), shaft.M]])
    s = linalg.eig(A, Bm, right=False)
    s = s[s.imag > 0]
    s = s[np.argsort(s.imag)][:6]
    np.testing.assert_allclose(res.omega, s.imag, rtol=5e-4)
    zeta = -s.real / np.abs(s)
    np.testing.assert_allclose(res.loss_factor, 2 * zeta, rtol=1e-2)


def test_mode_tracking_keeps_identity_under_small_changes():
    a = complex_modes(Shaft(GEOM, Bearing(1e4, 1000, 0.8)), 8)
    b = complex_modes(Shaft(GEOM, Bearing(1e4, 1020, 0.81)), 8, start=a)
    np.testing.assert_allclose(b.omega, a.omega, rtol=0.05)


def test_complex_mode_shape_phase_is_not_0_or_pi():
    def off_axis(c):
        m = complex_modes(Shaft(GEOM, Bearing(1e4, c, 1.0), Bearing(2e4, 0.2 * c, 0.5)), 5).modes[3]
        ph = np.mod(m.w_phase, np.pi)
        return np.sum(np.minimum(ph, np.pi - ph) > 0.05)
    # a normal (undamped) mode has phases 0 or π, jumping at its nodes; a
    # complex mode has a travelling phase that takes the values in between
    assert off_axis(0.0) == 0
    assert off_axis(1000.0) >= 3


def test_rigid_shaft_translation_matches_1dof_oscillator_exactly_inverted():
    g = ShaftGeometry(youngs_modulus=210e9 * 1e4, elements=4)
    k, c, alpha = 1e4, 200.0, 0.5
    shaft = Shaft(g, Bearing(k, c, alpha))
    u0 = np.zeros(shaft.N)
    u0[0::2] = 1e-3                                    # uniform translation
    nm = NewmarkGL(shaft.M, shaft.K_shaft, shaft.bearing_dofs, shaft.k, shaft.c, shaft.alpha,
                   5e-5, u0=u0, history="soe")
    rec = nm.advance(6000, record_dofs=[shaft.end_dof])
    m_tot = g.density * g.area * g.length
    osc = OscillatorParams(m_tot, 2 * c, 2 * k, alpha)
    t = rec.t[999::1000]
    ref = exact_response(osc, t, "ic", x0=1e-3)
    np.testing.assert_allclose(rec.u[999::1000, 0], ref, atol=5e-3 * 1e-3)


def test_newmark_gl_is_first_order_in_dt_for_fractional_bearings():
    # rigid translation on fractional bearings against the exact inverse Laplace
    g = ShaftGeometry(youngs_modulus=210e9 * 1e4, elements=2)
    k, c, alpha = 1e4, 500.0, 0.6
    shaft = Shaft(g, Bearing(k, c, alpha))
    u0 = np.zeros(shaft.N)
    u0[0::2] = 1e-3
    osc = OscillatorParams(g.density * g.area * g.length, 2 * c, 2 * k, alpha)
    t = np.array([0.05, 0.1, 0.2, 0.3])
    ref = exact_response(osc, t, "ic", x0=1e-3)
    errs = []
    for dt in (4e-4, 2e-4, 1e-4):
        nm = NewmarkGL(shaft.M, shaft.K_shaft, shaft.bearing_dofs, shaft.k, shaft.c, shaft.alpha,
                       dt, u0=u0, history="full")
        rec = nm.advance(int(round(0.3 / dt)), record_dofs=[0])
        errs.append(np.max(np.abs(rec.u[np.round(t / dt).astype(int) - 1, 0] - ref)))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), ratios


def test_bounded_history_matches_full_gl_over_a_long_run():
    b = Bearing(1e4, 2000.0, 0.6)
    runs = {}
    for h in ("full", "soe"):
        p = ShaftPlant(ShaftGeometry(elements=10), b, Bearing(2e4, 500.0, 0.35), history=h, substeps=1)
        p.seismic_start(3e-3)
        p.set_force(5, 10.0)
        runs[h] = (p.advance(20000), p)
    full, soe = runs["full"][0], runs["soe"][0]
    bound_N = runs["soe"][1].integrator.history_error_bound()
    assert bound_N < 1e-3
    assert np.max(np.abs(full.bearing_forces - soe.bearing_forces)) < max(bound_N, 1e-9)
    assert np.max(np.abs(full.end_displacement - soe.end_displacement)) < 1e-9


def test_propagator_equals_explicit_step():
    b = Bearing(1e4, 800.0, 0.7)
    a, e = ShaftPlant(left=b, substeps=1), ShaftPlant(left=b, substeps=1)
    for p in (a, e):
        p.seismic_start(2e-3)
        p.set_force(30, 50.0, 1.0)
        p.set_base(1e-4, -2e-4)
    rec = a.advance(537)
    for _ in range(537):
        e.integrator.step(e.force, e.base)
    np.testing.assert_allclose(a.u, e.u, atol=1e-15, rtol=1e-10)
    np.testing.assert_allclose(rec.bearing_forces[-1], e.bearing_forces(), rtol=1e-9)


def test_deferred_blocks_equal_explicit_steps_with_inputs_changing_every_step():
    """One output step at a time with a new input at every step (a
    controller in the loop), as deferred blocks: outputs at every step and
    the state wherever it is read (mid-block, at ``at`` steps, at a bearing
    change) equal the explicit step, substeps included."""
    b = Bearing(1e4, 800.0, 0.7)
    a, e = ShaftPlant(left=b, substeps=4), ShaftPlant(left=b, substeps=4)
    rng = np.random.default_rng(7)
    for p in (a, e):
        p.seismic_start(2e-3)
    ends, ref = [], []
    for i in range(230):
        node, f = int(rng.integers(0, 61)), float(rng.normal(0, 50))
        y = rng.normal(0, 1e-4, 2) if i % 17 == 0 else None
        for p in (a, e):
            p.set_force(node, f, 0.3 * f if i % 5 == 0 else 0.0)
            if y is not None:
                p.set_base(*y)
        if i == 150:                                  # the system changes mid-block
            for p in (a, e):
                p.set_bearing(1, alpha=0.4, c=300.0)
        n = 1 if i % 23 else 3
        out = a.advance(n, at=[n] if i % 40 == 39 else ())
        for _ in range(n):
            e.integrator.step(e.force, e.base)
            ref.append((e.end_displacement, *e.bearing_forces()))
        ends += [(w, *fb) for w, fb in zip(out.end_displacement, out.bearing_forces)]
        if i % 40 == 39:
            np.testing.assert_allclose(out.u_at[-1], e.u, atol=1e-15, rtol=1e-10)
        if i % 31 == 30:       # a read mid-block forms the state (v: the composed map's rounding, ~1e-9)
            np.testing.assert_allclose(a.v, e.v, atol=1e-7 * np.abs(e.v).max())
    ends, ref = np.array(ends), np.array(ref)
    err = np.abs(ends - ref).max(axis=0) / np.abs(ref).max(axis=0)
    assert np.all(err < 1e-9), err
    np.testing.assert_allclose(a.u, e.u, atol=1e-15, rtol=1e-10)
    assert a.integrator.n == e.integrator.n


def test_divergence_inside_a_deferred_block_rolls_back_to_it():
    p, q = ShaftPlant(ShaftGeometry(elements=6), substeps=1), ShaftPlant(ShaftGeometry(elements=6), substeps=1)
    for x in (p, q):
        x.seismic_start(1e-3)
        x.advance(5)                                  # 5 steps into a deferred block
    p.integrator.max_energy = 1e-2
    p.set_force(3, 1e5)
    with pytest.raises(NumericalDivergence):
        p.advance(200)
    p.integrator.max_energy = 1e12
    p.set_force(3, 0.0)
    a, b = p.advance(60).end_displacement, q.advance(60).end_displacement
    np.testing.assert_array_equal(a, b)               # exactly where it was


def test_parameter_change_keeps_history_and_matches_full():
    res = []
    for h in ("full", "soe"):
        p = ShaftPlant(ShaftGeometry(elements=10), Bearing(1e4, 1000, 0.5), history=h, substeps=1)
        p.seismic_start(3e-3)
        p.advance(300)
        p.set_bearing(0, alpha=0.7, c=1500.0)
        res.append(p.advance(300).end_displacement)
    np.testing.assert_allclose(res[0], res[1], atol=1e-10)


def test_base_excitation_acts_on_relative_displacement():
    # moving both bases by y with a rigid shaft: the shaft follows, forces vanish at rest
    p = ShaftPlant(ShaftGeometry(youngs_modulus=2.1e15, elements=4), Bearing(1e4, 100, 0.5), substeps=1)
    p.set_base(1e-3, 1e-3)
    p.advance(20000)
    assert p.end_displacement == pytest.approx(1e-3, rel=1e-2)


def test_divergence_is_detected_and_state_rolled_back():
    p = ShaftPlant(ShaftGeometry(elements=6), substeps=1)
    p.integrator.max_energy = 1e-3
    p.set_force(3, 1e4)
    n0 = p.integrator.n
    with pytest.raises(NumericalDivergence):
        p.advance(100)
    assert p.integrator.n == n0 and np.all(p.u == 0)


def test_seismic_case_1_decays_with_oscillation():
    t, w = run_seismic_case(1)
    assert np.sum(np.diff(np.sign(w)) != 0) >= 6
    assert np.max(np.abs(w[t > 0.8])) < 0.05 * w[0]


def test_seismic_case_2_returns_without_oscillating_and_literal_form_overshoots():
    t, w = run_seismic_case(2)
    assert w.min() > -1e-4 * w[0]              # no overshoot beyond numerical noise
    assert w[np.searchsorted(t, 0.3)] < 0.02 * w[0]
    _, wl = run_seismic_case(2, form="paper_literal")
    assert wl.min() < -0.05 * w[0]             # the spurious first-step impulse


def test_seismic_case_3_returns_slowly_without_sign_change():
    t, w = run_seismic_case(3)
    assert w.min() > 0
    assert 0.1 * w[0] < w[-1] < 0.5 * w[0]     # still drifting back at T = 1 s
    _, wl = run_seismic_case(3, form="paper_literal")
    assert wl.min() < 0


def test_seismic_case_4_rigid_body_plus_first_modes():
    t, w = run_seismic_case(4)
    b = Bearing(1e5, 50.0, 0.6)
    modes = complex_modes(Shaft(GEOM, b, b), 4)
    spec = np.abs(np.fft.rfft(w - w.mean()))
    f = np.fft.rfftfreq(w.size, t[1] - t[0])
    peak = f[np.argmax(spec[1:]) + 1]
    fm = modes.omega[:3] / (2 * np.pi)
    assert np.min(np.abs(fm - peak) / fm) < 0.15
    assert np.sum(np.diff(np.sign(w)) != 0) > 20


def _support_matrix(shaft, s):
    A = shaft.M * s * s + shaft.stiffness().astype(complex)
    A[shaft.bearing_dofs, shaft.bearing_dofs] += shaft.c * complex(s) ** shaft.alpha
    return A


@pytest.mark.parametrize("left,right", [(Bearing(1e4, 1000, 0.5), None), (Bearing(1e4, 50, 1.0), None),
                                        (Bearing(1e4, 500, 1.0), None),          # overdamped modes
                                        (Bearing(1e4, 300, 0.3), Bearing(3e4, 2000, 0.8))])
def test_true_poles_are_roots_of_the_determinant(left, right):
    shaft = Shaft(GEOM, left, right)
    res = complex_modes(shaft, 6)
    seen = []
    for m in res.modes:
        for s in ([m.pole] if m.pole is not None else list(m.real_poles)):
            sv = np.linalg.svd(_support_matrix(shaft, s), compute_uv=False)
            assert sv[-1] / sv[0] < 1e-13, (m.omega, s)
            assert not any(abs(s - t) < 1e-9 * abs(s) for t in seen)   # no pole given to two modes
            seen.append(s)
        if m.pole is not None:
            assert m.pole.imag > 0 and m.pole.real < 0
    if np.all(shaft.alpha == 1.0):           # viscous: every pole is an eigenvalue of the QEP
        N = shaft.N
        C = np.zeros((N, N))
        C[shaft.bearing_dofs, shaft.bearing_dofs] = shaft.c
        Mi = np.linalg.inv(shaft.M)
        ev = np.linalg.eigvals(np.block([[np.zeros((N, N)), np.eye(N)], [-Mi @ shaft.stiffness(), -Mi @ C]]))
        for s in seen:      # the unscaled linearisation's eigenvalues are the less accurate ones
            assert np.min(np.abs(ev - s)) < 1e-5 * abs(s)
        if left.c == 500:
            assert any(m.pole is None and len(m.real_poles) == 2 for m in res.modes)


def test_rigid_shaft_bounce_pole_is_the_oscillator_pole():
    from fracdamp_ros.core.oscillator import OscillatorParams, poles
    b = Bearing(1e4, 300.0, 0.6)
    errs = []
    for E in (2.1e14, 2.1e15):          # a stiffer shaft: closer to the rigid 1-DOF limit, as 1/E
        g = ShaftGeometry(youngs_modulus=E, elements=4)
        mass = g.density * g.area * g.length
        bounce = min(complex_modes(Shaft(g, b), 2).modes, key=lambda m: abs(m.shape[0] - m.shape[-2]))
        ref = poles(OscillatorParams(mass, 2 * b.c, 2 * b.k, b.alpha)).poles[0]
        errs.append(abs(bounce.pole - complex(ref.real, abs(ref.imag))) / abs(ref))
    assert errs[1] < 2e-6 and errs[0] / errs[1] > 4
    # the paper's ω_r, evaluated at the real frequency, is not the pole's frequency
    assert abs(bounce.omega / bounce.pole.imag - 1) > 1e-3


def _mp_matrices(geom, mp):
    """The FE matrices of ``geom`` assembled in mpmath (40 digits)."""
    le = mp.mpf(geom.length) / geom.elements
    d = mp.mpf(geom.diameter)
    EI = mp.mpf(geom.youngs_modulus) * mp.pi * d**4 / 64
    rA = mp.mpf(geom.density) * mp.pi * d**2 / 4
    l2 = le * le
    Ke = EI / le**3 * mp.matrix([[12, 6 * le, -12, 6 * le], [6 * le, 4 * l2, -6 * le, 2 * l2],
                                 [-12, -6 * le, 12, -6 * le], [6 * le, 2 * l2, -6 * le, 4 * l2]])
    Me = rA * le / 420 * mp.matrix([[156, 22 * le, 54, -13 * le], [22 * le, 4 * l2, 13 * le, -3 * l2],
                                    [54, 13 * le, 156, -22 * le], [-13 * le, -3 * l2, -22 * le, 4 * l2]])
    N = geom.n_dofs
    K, M = mp.zeros(N, N), mp.zeros(N, N)
    for e in range(geom.elements):
        for i in range(4):
            for j in range(4):
                K[2 * e + i, 2 * e + j] += Ke[i, j]
                M[2 * e + i, 2 * e + j] += Me[i, j]
    return K, M


def test_undamped_basis_and_omega_r_to_1e9_against_40_digits():
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 40
    g = ShaftGeometry(elements=20)
    b = Bearing(1e4, 1000.0, 0.5)
    K, M = _mp_matrices(g, mp)
    N = g.n_dofs
    for j in (0, N - 2):
        K[j, j] += b.k
    L = mp.cholesky(M)
    Li = L**-1
    S = Li * K * Li.T
    ref = sorted(float(x) for x in mp.eigsy((S + S.T) / 2, eigvals_only=True))
    shaft = Shaft(g, b)
    lam, _ = shaft.undamped_modes()
    np.testing.assert_allclose(lam[:8], ref[:8], rtol=1e-13)      # double eigh alone: 2e-8 on mode 1
    # ω_r of mode 1 by inverse iteration on (17) and a secant on ω, all in 40 digits
    m1 = complex_modes(shaft, 2).modes[0]

    def lam_of(w, lam0):
        Ks = K.copy()
        for j in (0, N - 2):
            Ks[j, j] += b.c * (1j * w) ** mp.mpf(b.alpha)
        x, lam_ = mp.matrix([1] * N), mp.mpc(lam0)
        for _ in range(5):
            x = mp.lu_solve(Ks - lam_ * M, M * x)
            lam_ = (x.T * Ks * x)[0] / (x.T * M * x)[0]
        return lam_

    w0, w1 = mp.mpf(m1.omega) * (1 + mp.mpf(1e-6)), mp.mpf(m1.omega)
    g0 = mp.re(mp.sqrt(lam_of(w0, m1.lam))) - w0
    for _ in range(6):
        g1 = mp.re(mp.sqrt(lam_of(w1, m1.lam))) - w1
        if abs(g1) < mp.mpf(10) ** -30 * w1:
            break
        w0, w1, g0 = w1, w1 - g1 * (w1 - w0) / (g1 - g0), g1
    err = abs(m1.omega / float(w1) - 1)
    assert err < 1e-9, err
    assert m1.omega_error / m1.omega < 1e-9 and err < 10 * m1.omega_error / m1.omega + 1e-15


THREE = [(0, Bearing(1e4, 50.0, 0.5)), (30, Bearing(2e4, 300.0, 0.8)), (60, Bearing(1e4, 50.0, 0.5))]


def test_three_bearings_modes_satisfy_the_eigenproblem_and_poles_the_determinant():
    shaft = Shaft(GEOM, bearings=THREE)
    assert list(shaft.bearing_dofs) == [0, 60, 120]
    res = complex_modes(shaft, 6)
    for m in res.modes:
        assert m.residual < 1e-13                   # normwise backward error of (17)
        sv = np.linalg.svd(_support_matrix(shaft, m.pole), compute_uv=False)
        assert sv[-1] / sv[0] < 1e-13
    # the mid-span bearing matters: the first bending mode moves against two bearings
    two = complex_modes(Shaft(GEOM, bearings=[THREE[0], THREE[2]]), 6)
    assert abs(res.omega[2] / two.omega[2] - 1) > 1e-3


def test_three_bearings_propagator_against_full_history_and_exact():
    from fracdamp_ros.core.exact import shaft_exact_response
    shaft = Shaft(GEOM, bearings=THREE)
    u0 = shaft.static_deflection(1e-3)
    ref = shaft_exact_response(shaft, 0.3, 1e-3, x0=u0).x
    runs = {}
    for hist, s in (("soe", 32), ("full", 4), ("soe", 4)):
        p = ShaftPlant(GEOM, dt=1e-3, history=hist, substeps=s, bearings=THREE)
        p.reset(u0)
        p.set_base(0.0, 0.0, 0.0)
        runs[hist, s] = p.advance(300).end_displacement
    np.testing.assert_allclose(runs["soe", 4], runs["full", 4], rtol=0, atol=1e-9 * 1e-3)
    assert np.max(np.abs(runs["soe", 32] - ref)) < 0.01 * 1e-3
    assert np.max(np.abs(runs["soe", 32] - ref)) < np.max(np.abs(runs["soe", 4] - ref))


@pytest.mark.parametrize("history", ["soe", "full"])
def test_bearing_swap_with_a_prepared_system_equals_the_change_in_place(history):
    """The node builds the new system off its simulation thread and swaps it
    in (NewmarkGL.take_system): the state and history carry over exactly as
    with set_bearing, bit for bit, for a change of every quantity of one
    bearing and then of α alone on the other."""
    old, new = Bearing(1e4, 50.0, 0.6), Bearing(2e4, 300.0, 0.4)
    then = Bearing(1e4, 50.0, 0.8)
    runs = []
    for swap in (False, True):
        p = ShaftPlant(GEOM, old, old, dt=1e-3, substeps=8, history=history)
        p.seismic_start(3e-3)
        a = p.advance(150).end_displacement
        if swap:
            prepared = p.prepare_change(SimpleNamespace(bearings=[(0, new), (GEOM.elements, old)]))
            assert prepared[2]._modal is not None             # on another thread, in the node
            p.apply_change(prepared)
            assert p.integrator._prop is prepared[1]._prop    # taken, not rebuilt
            assert p.shaft is prepared[2]                     # with its modal basis
        else:
            p.set_bearing(0, k=new.k, c=new.c, alpha=new.alpha)
        b = p.advance(150).end_displacement
        if swap:
            p.set_bearings([new, then], p.integrator_with([new, then]))
        else:
            p.set_bearing(1, alpha=then.alpha)
        runs.append(np.concatenate((a, b, p.advance(150).end_displacement, *p.modal())))
    assert np.array_equal(runs[0], runs[1])
    with pytest.raises(ValueError, match="other bearings"):
        p.set_bearings([old, old], p.integrator_with([new, old]))


def test_reading_the_state_never_changes_the_run():
    """Stepped one step at a time (deferred blocks), a plant whose state is
    read after every step (u, v, a, the damper forces, the bearing forces,
    the energy) runs bit for bit as one never read; an explicit settle()
    forms the block and changes the rounding (~1e-11 of the peak here)."""
    from fracdamp_ros.models.shaft import ShaftPlant
    a, b, c = (ShaftPlant(ShaftGeometry(), Bearing(1e4, 50.0, 0.6), dt=1e-3) for _ in range(3))
    ya, yb, yc = [], [], []
    for k in range(300):
        for p in (a, b, c):
            p.set_force(30, 10.0 * np.sin(0.05 * k))
        ya.append(a.advance(1).end_displacement[0])
        yb.append(b.advance(1).end_displacement[0])
        yc.append(c.advance(1).end_displacement[0])
        ig = b.integrator
        _ = (ig.u.sum(), ig.v.sum(), ig.a.sum(), ig.fd.sum(), b.bearing_forces(), ig.energy(), b.end_displacement)
        if k % 7 == 0:
            c.integrator.settle()
    assert ya == yb
    np.testing.assert_allclose(yc, ya, rtol=0, atol=1e-10 * np.max(np.abs(ya)))
    assert b.integrator._deferred is not None          # still deferred: nothing formed it
