"""Every pole (core.allpoles, and the rotor's modes and Campbell diagram on
it) against an independent, complete reference.

With every α = p/q, det D(s) is a polynomial in r = s^{1/q}; the reference
here is the full model's companion pencil in r (every root, no basis, no
start values: scipy's generalised eig), its principal-sheet roots polished
by Newton on log det D (s ← s − 1/tr(D⁻¹ D')), a different iteration from
the library's bordered Newton.  For an α that no small q gives, the check
is the count by the argument principle, done here with dense slogdet (not
the library's banded LU), and each pole's σ_min against its neighbourhood.
"""
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import linalg

from fracdamp_ros.core.allpoles import FractionalSystem, all_poles, count_zeros
from fracdamp_ros.core.shaft import ShaftGeometry
from fracdamp_ros.models.rotor.physics import Disk, Rotor, RotorBearing, campbell, rotor_modes, unbalance_response


def _coefficients(rotor: Rotor, speed: float):
    """D(s) = s² M + s C + K + Σ c_d s^{α_d} E_d, from the rotor's own
    matrices and bearings (not through Rotor.system)."""
    N = rotor.N
    C, K = speed * rotor.G.copy(), rotor.K.copy()
    frac = []
    for n, b in rotor.bearings:
        x, y = 4 * n, 4 * n + 1
        K[np.ix_([x, y], [x, y])] += [[b.kxx, b.kxy], [b.kyx, b.kyy]]
        C[np.ix_([x, y], [x, y])] += [[0.0, b.cxy], [b.cyx, 0.0]]
        frac += [(x, b.cxx, b.alpha_x), (y, b.cyy, b.alpha_y)]
    assert C.shape == (N, N)
    return rotor.M, C, K, frac


def _D(rotor, speed, s, alpha_override=None):
    M, C, K, frac = _coefficients(rotor, speed)
    D = s * s * M + s * C + K + 0j
    dD = 2 * s * M + C + 0j
    for d, c, a in frac:
        D[d, d] += c * s ** a
        dD[d, d] += c * a * s ** (a - 1)
    return D, dD


def reference_poles(rotor: Rotor, speed: float, q: int, omega_top: float) -> np.ndarray:
    """Every pole with 0 < Im s < omega_top on the principal sheet: the roots
    of the full polynomial in r = s^{1/q} (a scaled companion pencil), then
    Newton on log det D, deflated so that two close poles stay two."""
    s_all = companion_poles(*_coefficients(rotor, speed), q)
    s_all = s_all[(s_all.imag > 0) & (s_all.imag < 1.2 * omega_top)]
    out = _polish(lambda s: _D(rotor, speed, s), s_all)
    return np.sort_complex(out[(out.imag > 0) & (out.imag < omega_top)])


def companion_poles(M, C, K, frac, q: int) -> np.ndarray:
    """Every root s on the principal sheet of s² M + s C + K + Σ c s^{p/q} E,
    from the scaled companion pencil in r = s^{1/q} (scipy's generalised
    eig: no basis, no start values), unpolished."""
    N = M.shape[0]
    w0 = math.sqrt(np.trace(K) / np.trace(M)) ** (1.0 / q)      # r = w0 ρ: the coefficients balanced
    A = [np.zeros((N, N)) for _ in range(2 * q + 1)]
    A[0] += K
    A[q] += C * w0 ** q
    A[2 * q] += M * w0 ** (2 * q)
    for d, c, a in frac:
        p = round(a * q)
        assert abs(a * q - p) < 1e-12
        A[p][d, d] += c * w0 ** p
    n = 2 * q * N
    L, B = np.zeros((n, n)), np.eye(n)
    L[:-N, N:] = np.eye(n - N)
    for k in range(2 * q):
        L[-N:, k * N:(k + 1) * N] = -A[k]
    B[-N:, -N:] = A[2 * q]
    rho = linalg.eigvals(L, B)
    rho = rho[np.isfinite(rho)]
    return (rho[np.abs(np.angle(rho)) < math.pi / q * (1 - 1e-9)] * w0) ** q


def _polish(DdD, starts) -> np.ndarray:
    """Newton on log det D (s ← s − 1/tr(D⁻¹ D')), deflated of the poles
    already polished (Maehly), so that two close poles stay two."""
    out = []
    for s in starts:
        for _ in range(50):
            D, dD = DdD(s)
            near = [p for p in out if abs(p - s) < 1e-2 * abs(s)]
            step = 1.0 / (np.trace(np.linalg.solve(D, dD)) - sum(1.0 / (s - p) for p in near))
            s = s - step
            if abs(step) <= 1e-14 * abs(s):
                break
        out.append(s)
    return np.array(out)


def _match(found, ref, rel):
    """Every reference pole is found (with its multiplicity), none spurious."""
    found = list(found)
    for s in ref:
        j = int(np.argmin([abs(f - s) for f in found]))
        assert abs(found[j] - s) <= rel * abs(s), (s, found[j])
        found.pop(j)
    assert not found, f"spurious: {found}"


GEOM = ShaftGeometry(length=0.95, diameter=0.05, elements=12)


def _rotors(alpha):
    """Four rotors of different kinds: uniform with heavy dampers (c three
    times the viscous-equivalent), anisotropic and cross-coupled, three
    bearings, and free on its dampers (k = 0)."""
    iso = RotorBearing.isotropic(1.5e6, 27000.0, alpha)
    aniso = RotorBearing(kxx=1e6, cxx=5000.0, alpha_x=alpha, kyy=3e6, cyy=12000.0, alpha_y=alpha,
                         kxy=2e5, kyx=-2e5, cxy=40.0, cyx=-40.0)
    disks = [(4, Disk(9.0, 0.03, 0.06)), (8, Disk(14.0, 0.05, 0.1))]
    return {
        "uniform_heavy": Rotor(GEOM, [(0, iso), (12, iso)], disks),
        "anisotropic_cross": Rotor(GEOM, [(0, aniso), (12, aniso)], disks),
        "three_bearings": Rotor(GEOM, [(0, iso), (6, RotorBearing.isotropic(5e5, 4000.0, alpha)), (12, iso)], disks),
        "free_on_dampers": Rotor(GEOM, [(0, RotorBearing.isotropic(0.0, 9000.0, alpha)),
                                        (12, RotorBearing.isotropic(0.0, 9000.0, alpha))], disks),
    }


@pytest.mark.parametrize("alpha,q", [(0.5, 2), (1 / 3, 3)])
@pytest.mark.parametrize("kind", ["uniform_heavy", "anisotropic_cross", "three_bearings", "free_on_dampers"])
def test_every_pole_of_the_companion_reference_is_reported(kind, alpha, q):
    rotor = _rotors(alpha)[kind]
    first = rotor_modes(rotor, 0.0, 1).modes[0].omega
    for speed in np.linspace(0.0, 3.0 * max(first, 100.0), 10):
        ms = rotor_modes(rotor, speed, 8)
        assert ms.complete and len(ms.modes) == 8
        ref = reference_poles(rotor, speed, q, ms.omega_top)
        assert len(ref) >= 8
        found = [m.pole for m in ms.modes]
        # the region holds at least the 8 asked for: compare the reference's lowest len(found)
        # and check that the next reference pole is not below the 8th reported one
        _match(found, ref[np.argsort(ref.imag)][:len(found)], 1e-8)
        if len(ref) > len(found):
            assert np.sort(ref.imag)[len(found)] >= found[-1].imag * (1 - 1e-9)


def test_the_issue_rotor_s_missing_bearing_modes_are_found_by_the_command_line():
    """The CLI's kind of rotor that lost two pairs of poles (log decrements
    0.26 and 0.07): `fracdamp campbell --json` at rest now reports every
    pole of the reference below its 12th."""
    g = ShaftGeometry(length=0.95, diameter=0.05, elements=19)
    b = RotorBearing.isotropic(1.5e6, 9000.0, 0.5)
    rotor = Rotor(g, [(0, b), (19, b)], [(6, Disk(9.0, 0.03, 0.06)), (13, Disk(14.0, 0.05, 0.1))])
    args = ["--length", "0.95", "--diameter", "0.05", "--elements", "19", "--bearing", "0:1.5e6:9000:0.5",
            "--bearing", "19:1.5e6:9000:0.5", "--disk", "6:9:0.03:0.06", "--disk", "13:14:0.05:0.1"]
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "campbell", *args, "--speed", "0:0:1",
                        "--modes", "12", "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    got = [complex(*m["pole"]) for m in doc["modes"][0]]
    assert doc["search"][0]["complete"] and len(got) == 12
    ref = reference_poles(rotor, 0.0, 2, doc["search"][0]["omega_top"])
    _match(got, ref[:12], 1e-8)
    dec = np.array([-2 * math.pi * s.real / s.imag for s in got])
    # the two pairs the search from viscous starts missed: log decrements ~0.26 and ~0.07
    assert np.sum((dec > 0.2) & (dec < 0.35)) == 2 and np.sum((dec > 0.05) & (dec < 0.1)) == 2


def _dense_count(rotor, speed, top, sigma, wmin):
    """The argument principle with dense slogdet (independent of the banded LU)."""
    total = 0.0
    corners = [complex(-sigma, wmin), complex(sigma, wmin), complex(sigma, top), complex(-sigma, top)]
    for a, b in zip(corners, corners[1:] + corners[:1]):
        ts = list(np.linspace(0, 1, 201))
        ph = [np.linalg.slogdet(_D(rotor, speed, a + t * (b - a))[0])[0] for t in ts]
        i = 0
        while i < len(ts) - 1:
            d = np.angle(ph[i + 1] / ph[i])
            if abs(d) > math.pi / 8:
                tm = 0.5 * (ts[i] + ts[i + 1])
                ts.insert(i + 1, tm)
                ph.insert(i + 1, np.linalg.slogdet(_D(rotor, speed, a + tm * (b - a))[0])[0])
                continue
            total += d
            i += 1
    return round(total / (2 * math.pi))


def _sigma_min(D):
    return np.linalg.svd(D, compute_uv=False)[-1]


@pytest.mark.parametrize("alpha", [0.63, 0.3])
def test_an_alpha_no_small_q_gives_is_counted_and_every_pole_is_a_root(alpha):
    """α = 0.63 (q = 100) and 0.3 (q = 10): continued in α from a nearby p/q;
    the count (dense, independent) over the band equals the number
    reported, and each pole is a root: σ_min(D(s)) far below σ_min at
    s (1 + 1e-6)."""
    rotor = _rotors(alpha)["anisotropic_cross"]
    for speed in (0.0, 400.0):
        ms = rotor_modes(rotor, speed, 8)
        assert ms.complete
        n_in = sum(ms.omega_min < m.omega < ms.omega_top for m in ms.modes)
        assert _dense_count(rotor, speed, ms.omega_top, ms.sigma, ms.omega_min) == n_in == 8
        for m in ms.modes:
            D0 = _D(rotor, speed, m.pole)[0]
            D1 = _D(rotor, speed, m.pole * (1 + 1e-6))[0]
            assert _sigma_min(D0) <= 1e-2 * _sigma_min(D1)
            assert m.residual <= 1e-10


@pytest.mark.parametrize("kxy", [0.0, 1000.0])
def test_an_unstable_pole_is_found_and_the_stability_verdict_follows_it(kxy):
    """α = 0.3 (q = 10, beyond the companion's own q: continued in α), light
    dampers, and cross-coupled stiffness (a seal's follower k_xy = −k_yx)
    just below and just above the threshold that destabilises the forward
    mode: the largest Re s reported is the reference's, to 1e-8 of |s|, and
    so is the verdict (the onset the Campbell diagram reports is its first
    speed when the rotor is unstable there)."""
    b = RotorBearing(kxx=1e6, cxx=400.0, alpha_x=0.3, kyy=1e6, cyy=400.0, alpha_y=0.3, kxy=kxy, kyx=-kxy)
    g = ShaftGeometry(length=0.95, diameter=0.05, elements=6)
    rotor = Rotor(g, [(0, b), (6, b)], [(3, Disk(20.0, 0.1, 0.4))])
    speeds = np.array([0.0, 400.0, 800.0])
    res = campbell(rotor, speeds, 6)
    assert res.complete
    for w, ms in zip(speeds, res.modes):
        ref = reference_poles(rotor, w, 10, ms.omega_top)
        worst = ref[np.argmax(ref.real)]
        got = max((m.pole for m in ms.modes), key=lambda p: p.real)
        assert abs(got - worst) <= 1e-8 * abs(worst)
        assert ms.stable == (worst.real < 0)
    unstable_ref = reference_poles(rotor, 0.0, 10, res.modes[0].omega_top).real.max() > 0
    assert (res.instability_speed == 0.0) if unstable_ref else (res.instability_speed is None)
    assert unstable_ref == (kxy > 0)          # the two cases do straddle the threshold


def test_with_every_bearing_at_k_zero_as_many_modes_come_back_as_asked():
    rotor = _rotors(0.5)["free_on_dampers"]
    ms = rotor_modes(rotor, 0.0, 8)
    assert len(ms.modes) == 8 and ms.complete
    assert count_zeros(rotor.system(0.0), ms.omega_top, ms.sigma, ms.omega_min) == 8


def test_critical_speeds_of_mixed_whirl_modes_are_the_unbalance_response_peaks():
    """Anisotropic, cross-coupled bearings: the modes whirl elliptically
    (mixed) and a forward-only rule found no critical speed.  Every peak of
    the unbalance response's major axis (a fine grid) is within 1 % of a
    reported critical speed, each of which states its whirl."""
    b = RotorBearing(kxx=4e5, cxx=300.0, alpha_x=0.5, kyy=2.5e6, cyy=900.0, alpha_y=0.5,
                     kxy=1e5, kyx=-5e4, cxy=5.0, cyx=-5.0)
    g = ShaftGeometry(length=1.2, diameter=0.05, elements=12)
    rotor = Rotor(g, [(0, b), (12, b)], [(4, Disk(12.0, 0.06, 0.12)), (9, Disk(8.0, 0.04, 0.08))])
    res = campbell(rotor, np.linspace(0.0, 900.0, 31), 8)
    assert res.criticals and all(c.whirl in ("forward", "backward", "mixed") for c in res.criticals)
    speeds = np.linspace(20.0, 880.0, 8601)
    resp = unbalance_response(rotor, [(4, 1e-4, 0.0), (9, 1e-4, 1.0)], speeds)
    for node in (4, 9):
        a = resp.probe(node)["major_axis"]
        peaks = [speeds[i] for i in range(1, len(a) - 1) if a[i] > a[i - 1] and a[i] >= a[i + 1]]
        assert peaks
        for p in peaks:
            assert min(abs(c - p) for c in res.critical_speeds) <= 0.01 * p, (p, res.critical_speeds)


def test_mode_lines_keep_their_whirl_through_a_crossing():
    """Two disks with polar inertia: backward modes fall through forward
    ones of lower pairs as the speed rises.  The lines tracked by MAC and
    pole keep each mode's whirl while the ranks by frequency swap (the top
    line excepted: there modes enter the six lowest from above)."""
    b = RotorBearing.isotropic(2e6, 2000.0, 0.5)
    g = ShaftGeometry(length=1.2, diameter=0.05, elements=12)
    rotor = Rotor(g, [(0, b), (12, b)], [(3, Disk(10.0, 0.2, 0.4)), (9, Disk(10.0, 0.2, 0.4))])
    res = campbell(rotor, np.linspace(10.0, 4000.0, 40), 6)
    whirls = [{res.modes[i].modes[res.tracks[i, j]].whirl for i in range(len(res.speeds))} for j in range(5)]
    assert all(len(w) == 1 for w in whirls), whirls
    by_rank = [{res.modes[i].modes[j].whirl for i in range(len(res.speeds))} for j in range(5)]
    assert any(len(w) > 1 for w in by_rank)          # ranks alone would have mixed them


def test_the_planar_system_is_a_fractional_system_too():
    """One DOF, m s² + c s^α + k: the complete search gives the oscillator's
    two conjugate poles (one with Im s > 0) from the roots of the
    polynomial in r, as its closed form at α = 1/2."""
    sys1 = FractionalSystem(np.array([[1.0]]), np.zeros((1, 1)), np.array([[1.0]]), ((0, 1.0, 0.5),))
    ps = all_poles(sys1, omega_max=10.0)
    r = np.roots([1, 0, 0, 1, 1])                      # r⁴ + r + 1 = 0, r = s^½
    s = [x ** 2 for x in r if abs(np.angle(x)) < math.pi / 2 and (x ** 2).imag > 0]
    assert ps.complete and len(ps.poles) == 1 and ps.poles[0] == pytest.approx(s[0], rel=1e-12)


def test_the_planar_shaft_reports_every_true_pole_with_its_modes():
    """The planar shaft (core.eigen): besides each complex mode's own true
    pole, ``poles`` holds every pole below the band, checked by the count;
    against the shaft's companion reference (α = 1/2), all of them, and each
    mode's true pole among them."""
    from fracdamp_ros.core.eigen import complex_modes
    from fracdamp_ros.core.shaft import Bearing, Shaft
    geom = ShaftGeometry(length=1.0, diameter=0.04, elements=12)
    sh = Shaft(geom, bearings=[(0, Bearing(1e4, 3000.0, 0.5)), (6, Bearing(5e3, 800.0, 0.5)),
                               (12, Bearing(1e4, 3000.0, 0.5))])
    res = complex_modes(sh, 4)
    assert res.poles_search["complete"] and res.poles_search["count"] == len(res.poles)
    sysm = sh.system()
    s_ref = companion_poles(sysm.M, np.zeros_like(sysm.M), sysm.K, sysm.frac, 2)
    s_ref = s_ref[(s_ref.imag > res.poles_search["omega_min"]) & (s_ref.imag < res.poles_search["omega_top"])]
    s_ref = _polish(lambda s: (sysm.D(s), sysm.dD(s)), s_ref)
    _match(res.poles, s_ref, 1e-8)
    for m in res.modes:
        assert m.pole is not None and min(abs(p - m.pole) for p in res.poles) <= 1e-12 * abs(m.pole)


def test_the_amplification_factor_is_the_model_s_whatever_the_grid(tmp_path):
    """API 684's AF of a lightly damped peak (log dec ~0.004) from `fracdamp
    unbalance` on a 10 rad/s grid and on a 0.1 rad/s one: the same AF (the
    model's, 1e-6), equal to the half-power band of a 1e-4 rad/s scan of the
    exact response (1e-3); the backward crossing beside it shares the peak."""
    flags = ["--length", "1.5", "--diameter", "0.05", "--elements", "12", "--bearing", "0:1e6:150:0.5",
             "--bearing", "12:1e6:150:0.5", "--disk", "4:10:0.05:0.1", "--node", "4", "--magnitude", "1e-4"]
    docs = []
    for grid in ("20:400:39", "20:400:3801"):
        r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "unbalance", *flags, "--speed", grid,
                            "--probe", "4", "--json"], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        docs.append(json.loads(r.stdout)["probes"][0]["amplification"])
    coarse, fine = docs[0][0], docs[1][0]
    assert coarse["amplification_factor"] == pytest.approx(fine["amplification_factor"], rel=1e-6)
    assert len(coarse["critical_speeds"]) == 2            # backward and forward crossings, one peak
    g = ShaftGeometry(length=1.5, diameter=0.05, elements=12)
    b = RotorBearing.isotropic(1e6, 150.0, 0.5)
    rotor = Rotor(g, [(0, b), (12, b)], [(4, Disk(10.0, 0.05, 0.1))])
    pk = coarse["peak_speed"]
    w = np.arange(pk * 0.97, pk * 1.03, 1e-4)
    amp = unbalance_response(rotor, [(4, 1e-4, 0.0)], w).probe(4)["major_axis"]
    half = amp.max() / math.sqrt(2)
    i0, i1 = np.nonzero(amp >= half)[0][[0, -1]]          # the half-power points, interpolated in the scan
    n1 = np.interp(half, [amp[i0 - 1], amp[i0]], [w[i0 - 1], w[i0]])
    n2 = np.interp(half, [amp[i1 + 1], amp[i1]], [w[i1 + 1], w[i1]])
    af_scan = w[np.argmax(amp)] / (n2 - n1)
    assert coarse["amplification_factor"] == pytest.approx(af_scan, rel=1e-3)
    assert coarse["amplification_factor"] > 100
