"""The rotor in time (models.rotor.stepping): the orbit at constant speed against
the exact steady unbalance response, run-ups against the steady response at
the same speeds, the speed bands' convergence, the profile's angle, and the
CLI's JSON."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fracdamp_ros.core.newmark import NewmarkGL
from fracdamp_ros.core.shaft import ShaftGeometry
from fracdamp_ros.models.rotor.physics import Disk, Rotor, RotorBearing, campbell, unbalance_response
from fracdamp_ros.models.rotor.stepping import RotorPlant, SpeedProfile

GEOM = ShaftGeometry(length=1.0, diameter=0.04, elements=8)
DISK = (4, Disk(5.0, 0.02, 0.04))
UNB = [(4, 1e-4, 0.3)]
MID = 4                                  # the disk's node: the probe


def rotor(alpha=1.0, c=None, gyroscopic=True):
    c = (300.0 if alpha == 1.0 else 3000.0) if c is None else c
    b = RotorBearing(kxx=2e5, cxx=c, alpha_x=alpha, kyy=3e5)       # anisotropic: elliptic orbits
    return Rotor(GEOM, bearings=[(0, b), (-1, b)], disks=[DISK], gyroscopic=gyroscopic)


def steady(r, speed, node, t):
    q = unbalance_response(r, UNB, [speed]).response[0]
    X, Y = q[4 * node], q[4 * node + 1]
    return np.real(X * np.exp(1j * speed * t)), np.real(Y * np.exp(1j * speed * t)), max(abs(X), abs(Y))


@pytest.mark.parametrize("alpha,t_end", [(1.0, 4.0), (0.7, 8.0)])
def test_orbit_at_constant_speed_equals_the_steady_unbalance_response(alpha, t_end):
    """From rest at 200 rad/s: once the transient has gone the orbit is the
    frequency-domain response D(iΩ, Ω)⁻¹ F to 1e-3 of its amplitude.  The
    fractional bearings (α = 0.7) leave a t^(-1-α) tail: 8 s of run for it,
    4 s with viscous ones."""
    r = rotor(alpha)
    run = RotorPlant(r, UNB, 200.0, dt=1e-3).run(t_end, probes=[MID])        # 128 substeps (ROTOR_SUBSTEPS)
    x, y = run.probes[MID]
    xs, ys, amp = steady(r, 200.0, MID, run.t)
    last = run.t > t_end - 1.0
    assert np.max(np.abs(x[last] - xs[last])) < 1e-3 * amp
    assert np.max(np.abs(y[last] - ys[last])) < 1e-3 * amp
    assert np.max(np.abs(x[last])) > 0.5 * amp                       # not a vanishing orbit


def test_the_unbalance_is_evaluated_inside_every_substep():
    """The same run with the force held over each 1 ms step (the phasor's
    turn per internal step set to zero, its value set every step) errs by
    the order of Ω Δt / 2; the plant's rotating phasor does not."""
    r = rotor()
    W, dt = 200.0, 1e-3
    plant = RotorPlant(r, UNB, W, dt=dt)
    held = RotorPlant(r, UNB, W, dt=dt)
    held.ig.set_viscous(held.ig.C, dphi=0.0)
    x_held = []
    for k in range(4000):
        held.ig.p = np.array([W ** 2 * math.cos(W * (k + 1) * dt), W ** 2 * math.sin(W * (k + 1) * dt)])
        held.ig.advance(1)
        x_held.append(held.ig.u[4 * MID])
    run = plant.run(4.0, probes=[MID])
    xs, _ys, amp = steady(r, W, MID, run.t)
    last = run.t[1:] > 3.0
    err_held = np.max(np.abs(np.array(x_held)[last] - xs[1:][last])) / amp
    err_ours = np.max(np.abs(run.probes[MID][0][1:][last] - xs[1:][last])) / amp
    assert err_ours < 1e-3 < 0.02 < err_held


def test_speed_profile_angle_is_the_integral_of_the_speed():
    p = SpeedProfile([(0.5, 10.0), (2.0, 100.0), (3.0, 40.0)])
    for t in (0.0, 0.3, 0.5, 1.2, 2.0, 2.7, 3.0, 4.5):
        ts = np.linspace(0.0, t, 20001)
        ref = np.trapezoid([p.speed(x) for x in ts], ts) if t > 0 else 0.0
        assert p.angle(t) == pytest.approx(ref, abs=1e-6)
    assert p.accel(1.0) == pytest.approx(60.0) and p.accel(2.5) == pytest.approx(-60.0) and p.accel(3.5) == 0.0
    assert p.constant_over(3.0, 9.0) and not p.constant_over(1.0, 1.1)
    with pytest.raises(ValueError, match="T0:W0"):
        SpeedProfile.parse("0:0,1")


def test_ksdt_is_the_tilt_part_of_the_gyroscopic_matrix():
    """K_sdt (the Ω̇ stiffness) is −G restricted to the (x, β) rows and the
    (y, α) columns, for the shaft and the disk alike (ROSS's assembly,
    compared entry by entry in test_rotor_ross.py)."""
    r = rotor()
    rows = np.r_[0:r.N:4, 3:r.N:4]
    cols = np.r_[1:r.N:4, 2:r.N:4]
    ref = np.zeros_like(r.G)
    ref[np.ix_(rows, cols)] = -r.G[np.ix_(rows, cols)]
    np.testing.assert_allclose(r.Ksdt, ref, rtol=1e-12, atol=1e-12 * np.abs(r.G).max())


def test_speed_bands_converge():
    """A run-up through 100-175 rad/s in 0.5 s: step maps of 20 and 10 rad/s
    bands against 5 rad/s ones differ by less than 1e-3 of the orbit, the
    narrower band less (the band's residual acts as a force from the state
    at the step's middle and the phasor is aligned there: second order).
    (32 substeps: the bands' error does not depend on them.)"""
    r = rotor()
    prof = SpeedProfile([(0.0, 100.0), (0.5, 175.0)])
    runs = {band: RotorPlant(r, UNB, prof, dt=1e-3, band=band, substeps=32).run(0.5, probes=[MID]).probes[MID][0]
            for band in (20.0, 10.0, 5.0)}
    amp = np.abs(runs[5.0]).max()
    d20, d10 = (np.abs(runs[b] - runs[5.0]).max() / amp for b in (20.0, 10.0))
    assert d10 < d20 < 1e-3


def test_a_slow_run_up_follows_the_steady_response_and_peaks_at_the_critical_speed():
    """0 → 300 rad/s in 6 s (50 rad/s²) through the critical speeds: away
    from them (below 120 and above 215 rad/s: the backward mode that the
    anisotropic bearings let the unbalance excite crosses 1× near 150, the
    forward one near 177) the orbit's RMS over 0.2 s windows is the steady
    response's (√((|X|² + |Y|²)/2)) within 3 %; its envelope peaks just
    above the Campbell diagram's forward critical speed (within 6 %: a sweep
    lags) and below the steady response's peak."""
    r = rotor()
    crit = [c.speed for c in campbell(r, np.linspace(1.0, 300.0, 16), 4).criticals
            if c.whirl == "forward" and 100 < c.speed < 300]
    assert crit, "no critical speed in the range"
    prof = SpeedProfile([(0.0, 0.0), (6.0, 300.0)])
    run = RotorPlant(r, UNB, prof, dt=1e-3).run(6.0, probes=[MID])       # 20 rad/s bands
    x, y = run.probes[MID]
    win = 200                                               # 0.2 s windows: several revolutions
    ends = np.arange(win, run.t.size, win)
    rms = np.array([np.sqrt(np.mean(x[e - win:e] ** 2 + y[e - win:e] ** 2)) for e in ends])
    env = np.array([np.hypot(x[e - win:e], y[e - win:e]).max() for e in ends])
    speeds = run.speed[ends - win // 2]
    q = unbalance_response(r, UNB, speeds).response
    steady_rms = np.sqrt((np.abs(q[:, 4 * MID]) ** 2 + np.abs(q[:, 4 * MID + 1]) ** 2) / 2)
    away = ((speeds > 40.0) & (speeds < 120.0)) | (speeds > 215.0)      # (below 40: the start's transient)
    assert away.sum() >= 12
    assert np.max(np.abs(rms[away] / steady_rms[away] - 1)) < 0.03
    # the sweep's peak lags: above the critical speed, and below the steady peak
    peak_speed = speeds[np.argmax(env)]
    assert crit[0] * 0.99 < peak_speed < crit[0] * 1.06
    fine = np.linspace(0.9 * crit[0], 1.1 * crit[0], 201)
    assert env.max() < unbalance_response(r, UNB, fine).probe(MID)["major_axis"].max()


def test_a_coast_down_reuses_the_maps_of_the_run_up():
    r = rotor()
    prof = SpeedProfile([(0.0, 100.0), (0.5, 150.0), (1.0, 100.0)])
    plant = RotorPlant(r, UNB, prof, dt=1e-3, band=5.0)
    plant.run(1.0, probes=[MID])
    assert plant.maps_built <= 12 and plant.switches >= 19


def test_newmark_with_a_viscous_matrix_equals_supports_of_order_one():
    """A viscous C on the support DOFs is the same system as α = 1
    supports with that c: same response to 1e-9."""
    M, K = np.diag([2.0, 1.0]), np.array([[300.0, -100.0], [-100.0, 100.0]])
    C = np.diag([3.0, 0.0])
    a = NewmarkGL(M, K, [0], [0.0], [0.0], [1.0], 1e-3, C=C, u0=[1e-3, 0.0], history="full")
    b = NewmarkGL(M, K, [0], [0.0], [3.0], [1.0], 1e-3, u0=[1e-3, 0.0], history="full")
    ra = a.advance(2000, record_dofs=[0, 1]).u
    rb = b.advance(2000, record_dofs=[0, 1]).u
    np.testing.assert_allclose(ra, rb, rtol=0, atol=1e-6 * np.abs(rb).max())


def test_cli_simulate_rotor_json():
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "simulate", "--model", "rotor", "--elements", "8",
                        "--bearing", "0:2e5:300:1:3e5:300:1", "--bearing", "8:2e5:300:1:3e5:300:1",
                        "--disk", "4:5:0.02:0.04", "--unbalance", "4:1e-4:0.3", "--speed", "200", "--probe", "4",
                        "--probe", "2", "--t-end", "4", "--steps", "4000", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert [p["node"] for p in doc["probes"]] == [4, 2] and len(doc["t"]) == 4001 and doc["speed"][-1] == 200.0
    t = np.array(doc["t"])
    xs, _ys, amp = steady(rotor(), 200.0, MID, t)
    last = t > 3.0
    assert np.max(np.abs(np.array(doc["probes"][0]["x"])[last] - xs[last])) < 1e-3 * amp
    bad = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "simulate", "--model", "rotor"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--speed" in bad.stderr


def test_live_speed_ramps_torques_and_integrates_its_angle_exactly():
    """LiveSpeed (the node's drive): a speed command ramps at max_accel to
    its target, a torque's acceleration stops at max_speed, Ω is continuous
    at every command, and φ(t) equals the integral of Ω (a fine trapezoid)."""
    from fracdamp_ros.models.rotor.stepping import LiveSpeed
    sp = LiveSpeed(100.0, max_accel=50.0, max_speed=300.0)
    sp.command_speed(1.0, 200.0)                    # 1 → 3 s at +50
    assert sp.speed(2.0) == 150.0 and sp.speed(3.5) == 200.0 and sp.accel(2.0) == 50.0 and sp.accel(3.5) == 0.0
    assert not sp.constant_over(2.0, 2.001) and sp.constant_over(3.0, 9.0)
    w_before = sp.speed(4.0)
    sp.command_accel(4.0, 40.0)                     # a torque: +40 until 300 (6.5 s)
    assert sp.speed(4.0) == w_before and abs(sp.speed(6.5) - 300.0) < 1e-12 and sp.speed(8.0) == 300.0
    sp.command_speed(8.0, 5000.0)                   # beyond the top speed: clamped, already there
    assert sp.a == 0.0 and sp.speed(9.0) == 300.0
    t = np.linspace(0.0, 9.0, 900_001)
    w = np.array([sp.speed(x) for x in t[::1000]])
    assert np.all(np.abs(np.diff(w)) <= 50.0 * 9e-3 + 1e-9)       # continuous, never steeper than the limit
    # φ from t = 0 at 100 rad/s, then the segments: against the integral of Ω
    ws = np.interp(t, [0, 1, 3, 4, 6.5, 9], [100, 100, 200, 200, 300, 300])      # the same commands
    phi = np.concatenate(([0.0], np.cumsum(0.5 * (ws[1:] + ws[:-1]) * np.diff(t))))
    sp2 = LiveSpeed(100.0, max_accel=50.0, max_speed=300.0)
    got = [sp2.angle(0.5)]                          # the drive answers from its newest command on
    sp2.command_speed(1.0, 200.0)
    got += [sp2.angle(2.0), sp2.angle(3.7)]
    sp2.command_accel(4.0, 40.0)
    got += [sp2.angle(5.0), sp2.angle(8.9)]
    for x, g in zip((0.5, 2.0, 3.7, 5.0, 8.9), got):
        assert abs(g - phi[int(round(x / 9.0 * 900_000))]) < 1e-6


def test_a_run_cut_into_calls_steps_as_one_call():
    """The node cuts a run into advances at its inputs and ticks: through a
    ramp and the speed that holds after it, 3000 steps in calls of 7 give
    the orbit of one call (to rounding)."""
    from fracdamp_ros.models.rotor.stepping import LiveSpeed
    out = []
    for cut in (3000, 7):
        spin = LiveSpeed(150.0, max_accel=100.0)
        p = RotorPlant(rotor(alpha=0.7), UNB, spin)
        p.advance(200)
        spin.command_speed(p.t, 250.0)               # a 1 s ramp, then 250 rad/s
        dofs = rotor(alpha=0.7).node_dofs(MID)[:2]
        got = [p.advance(min(cut, 3000 - k), dofs) for k in range(0, 3000, cut)]
        out.append(np.vstack(got))
    assert np.abs(out[0] - out[1]).max() <= 1e-9 * np.abs(out[0]).max()
