"""Parity with ROSS 2.3.0 (petrobras/ross, a test dependency only): on
rotors with disks and viscous bearings (α = 1; ROSS shaft elements with
shear_effects=False, rotary_inertia=True, gyroscopic=True) the lateral
M, K, G equal ROSS's entry by entry, the first 8 lateral modes at three
speeds agree (damped frequency 1e-6 relative, log decrement 1e-4, whirl),
and so does the unbalance response across the first critical speed; the
Ω̇ stiffness K_sdt equals ROSS's Ksdt, and our Newmark–GL time response
equals ROSS's Newmark one step by step."""
import numpy as np
import pytest

from fracdamp_ros.core.shaft import ShaftGeometry
from fracdamp_ros.models.rotor.physics import Disk, Rotor, RotorBearing, campbell, unbalance_response

pytestmark = pytest.mark.xdist_group("ross")      # `import ross` takes ~16 s: once, on one worker

# name: (length, diameter, elements, disks [(node, m, Id, Ip)], bearings [(node, kxx, cxx, kyy, cyy, kxy, cxy)])
ROTORS = {
    "two_disks_anisotropic": (1.5, 0.05, 12, [(4, 10.0, 0.05, 0.1), (8, 15.0, 0.08, 0.16)],
                              [(0, 1e6, 500.0, 1.5e6, 700.0, 0.0, 0.0), (12, 1e6, 500.0, 1.5e6, 700.0, 0.0, 0.0)]),
    "one_disk_stiff_short": (0.8, 0.04, 10, [(3, 20.0, 0.12, 0.22)],
                             [(0, 5e7, 2000.0, 5e7, 2000.0, 0.0, 0.0), (10, 5e7, 2000.0, 5e7, 2000.0, 0.0, 0.0)]),
    "three_disks_cross_coupled_overhung": (2.0, 0.06, 16, [(3, 8.0, 0.03, 0.05), (9, 12.0, 0.06, 0.11),
                                                           (16, 25.0, 0.2, 0.38)],
                                           [(0, 2e6, 800.0, 3e6, 900.0, 2e5, 20.0),
                                            (12, 4e6, 1200.0, 4e6, 1000.0, -1e5, 0.0)]),
}
E, RHO = 211e9, 7810.0


@pytest.fixture(scope="module")
def rs():
    return pytest.importorskip("ross")


def _pair(rs, name):
    L, d, ne, disks, bearings = ROTORS[name]
    mat = rs.Material(name="steel_test", rho=RHO, E=E, Poisson=0.3)
    ross_rotor = rs.Rotor(
        [rs.ShaftElement(L / ne, idl=0.0, odl=d, material=mat, shear_effects=False, rotary_inertia=True,
                         gyroscopic=True) for _ in range(ne)],
        [rs.DiskElement(n=n, m=m, Id=i_d, Ip=i_p) for n, m, i_d, i_p in disks],
        [rs.BearingElement(n=n, kxx=kxx, cxx=cxx, kyy=kyy, cyy=cyy, kxy=kxy, kyx=-kxy, cxy=cxy, cyx=-cxy)
         for n, kxx, cxx, kyy, cyy, kxy, cxy in bearings])
    ours = Rotor(ShaftGeometry(length=L, diameter=d, youngs_modulus=E, density=RHO, elements=ne),
                 [(n, RotorBearing(kxx=kxx, cxx=cxx, alpha_x=1.0, kyy=kyy, cyy=cyy, alpha_y=1.0, kxy=kxy, kyx=-kxy,
                                   cxy=cxy, cyx=-cxy)) for n, kxx, cxx, kyy, cyy, kxy, cxy in bearings],
                 [(n, Disk(m, i_d, i_p)) for n, m, i_d, i_p in disks])
    lateral = np.array([6 * n + q for n in range(ne + 1) for q in (0, 1, 3, 4)])   # ROSS: x y z α β θ per node
    return ross_rotor, ours, lateral


@pytest.mark.parametrize("name", list(ROTORS))
def test_matrices_equal_ross(rs, name):
    ross_rotor, ours, lat = _pair(rs, name)
    sub = lambda A: A[np.ix_(lat, lat)]  # noqa: E731
    np.testing.assert_allclose(ours.M, sub(ross_rotor.M()), rtol=0, atol=1e-13 * np.abs(ours.M).max())
    np.testing.assert_allclose(ours.G, sub(ross_rotor.G()), rtol=0, atol=1e-13 * np.abs(ours.G).max())
    np.testing.assert_allclose(ours.Ksdt, sub(ross_rotor.Ksdt()), rtol=0, atol=1e-13 * np.abs(ours.G).max())
    C_b, K_b = ours.linearised(1.0)            # α = 1: the bearings' k and c exactly
    np.testing.assert_allclose(K_b, sub(ross_rotor.K(0.0)), rtol=0, atol=1e-13 * np.abs(K_b).max())
    np.testing.assert_allclose(C_b, sub(ross_rotor.C(0.0)), rtol=0, atol=1e-13 * np.abs(C_b).max())


@pytest.mark.parametrize("name", list(ROTORS))
def test_modes_equal_ross_at_three_speeds(rs, name):
    ross_rotor, ours, _lat = _pair(rs, name)
    for speed in (200.0, 900.0, 2500.0):
        modal = ross_rotor.run_modal(speed, num_modes=60, sparse=False)
        whirl = np.asarray(modal.whirl_direction())
        lateral = [i for i, w in enumerate(whirl) if w != "None"][:8]      # ROSS's axial/torsional: "None"
        ms = ours.modes(speed, 8)
        np.testing.assert_allclose(ms.omega, modal.wd[lateral], rtol=1e-6)
        np.testing.assert_allclose(ms.log_dec, modal.log_dec[lateral], rtol=0, atol=1e-4)
        assert ms.whirl == [str(w).lower() for w in whirl[lateral]], (speed, ms.whirl, whirl[lateral])


@pytest.mark.parametrize("name", list(ROTORS))
def test_unbalance_response_equals_ross_across_the_first_critical_speed(rs, name):
    ross_rotor, ours, _lat = _pair(rs, name)
    L, d, ne, disks, _b = ROTORS[name]
    node = disks[0][0]
    wc = campbell(ours, np.linspace(1.0, 3000.0, 31), 4).critical_speeds[0]
    speeds = np.linspace(0.5 * wc, 1.5 * wc, 41)
    got = unbalance_response(ours, [(node, 2e-4, 0.7)], speeds).response
    ref = ross_rotor.run_unbalance_response(node, 2e-4, 0.7, frequency=speeds).forced_resp
    for n in {node, ne // 2, 0}:
        for q, q_ross in ((0, 0), (1, 1)):
            a, b = got[:, 4 * n + q], ref[6 * n + q_ross]
            np.testing.assert_allclose(np.abs(a), np.abs(b), rtol=1e-6)
            np.testing.assert_allclose(np.angle(a / b), 0.0, atol=1e-6)


@pytest.mark.parametrize("name", ["two_disks_anisotropic", "three_disks_cross_coupled_overhung"])
def test_time_response_equals_ross_newmark(rs, name):
    """ROSS's Newmark time response at 300 rad/s to an unbalance force
    ramped in over 50 ms (from rest: ROSS starts with zero acceleration, so
    the force starts at zero) and ours, one internal step per step (the
    same average-acceleration scheme; an α = 1 bearing's GL damper is then
    ROSS's viscous one), agree to 1e-9 of the orbit at every step."""
    from fracdamp_ros.models.rotor.stepping import RotorPlant
    ross_rotor, ours, _lat = _pair(rs, name)
    W, me, phase, node, dt = 300.0, 1e-4, 0.3, 8, 1e-4
    t = np.arange(0.0, 0.12 + dt / 2, dt)          # the ramp and 70 ms (≥ 3 revolutions) at full force
    ramp = np.where(t < 0.05, 0.5 * (1 - np.cos(np.pi * t / 0.05)), 1.0)
    F = np.zeros((t.size, ross_rotor.ndof))
    F[:, 6 * node] = ramp * me * W ** 2 * np.cos(W * t + phase)
    F[:, 6 * node + 1] = ramp * me * W ** 2 * np.sin(W * t + phase)
    ref = ross_rotor.run_time_response(W, F, t, method="newmark").yout
    plant = RotorPlant(ours, [], W, dt=dt, substeps=1)
    f = np.zeros(ours.N)
    got = [np.zeros(2)]
    for k in range(1, t.size):
        f[4 * node], f[4 * node + 1] = F[k, 6 * node], F[k, 6 * node + 1]
        plant.ig.advance(1, F=f)
        got.append(plant.ig.u[[4 * node, 4 * node + 1]])
    got = np.array(got)
    want = ref[:, [6 * node, 6 * node + 1]]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())
