"""The spinning rotor (models.rotor.physics): the planar shaft in each plane, the
sign of the gyroscopics, true poles of fractional bearings with their
residuals and a count by the argument principle, critical speeds, the
unbalance response, and the CLI."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry
from fracdamp_ros.models.rotor.physics import (
    Disk,
    Rotor,
    RotorBearing,
    campbell,
    count_poles,
    unbalance_force,
    unbalance_response,
)

GEOM = ShaftGeometry(length=1.5, diameter=0.05, elements=18)
FRAC = RotorBearing.isotropic(1e6, 3000.0, 0.5)


def _rotor(bearing=FRAC, **kw):
    return Rotor(GEOM, [(0, bearing), (18, bearing)], [(6, Disk(10.0, 0.05, 0.1)), (12, Disk(15.0, 0.08, 0.16))], **kw)


def test_each_plane_is_the_planar_shaft_without_rotary_inertia_and_gyroscopics():
    b = Bearing(2e4, 300.0, 0.5)
    sh = Shaft(GEOM, bearings=[(0, b), (9, b), (18, b)])
    r = Rotor(GEOM, [(n, RotorBearing.isotropic(b.k, b.c, b.alpha)) for n in (0, 9, 18)],
              rotary_inertia=False, gyroscopic=False)
    x = np.array([4 * n + q for n in range(19) for q in (0, 3)])        # (x, β) = the planar (w, θ)
    y = np.array([4 * n + q for n in range(19) for q in (1, 2)])        # (y, α) = (w, −θ)
    T = np.diag([1.0, -1.0] * 19)
    for s, w in ((2j * 50, 50.0), (-3 + 400j, 400.0)):
        Dp = sh.M * s * s + sh.K_shaft + 0j
        for n in (0, 9, 18):
            Dp[2 * n, 2 * n] += b.k + b.c * s ** b.alpha
        D = r.dynamic_stiffness(s, speed=w)
        np.testing.assert_allclose(D[np.ix_(x, x)], Dp, rtol=0, atol=1e-12 * np.abs(Dp).max())
        np.testing.assert_allclose(D[np.ix_(y, y)], T @ Dp @ T, rtol=0, atol=1e-12 * np.abs(Dp).max())
        assert np.abs(D[np.ix_(x, y)]).max() == 0.0                     # the planes do not couple
    assert np.abs(r.G).max() == 0.0


def test_forward_whirl_rises_with_speed_and_backward_falls():
    """The sign of G shows only here: the frequencies of a pair split, the
    forward one (orbit turning with the spin) rising."""
    r = _rotor()
    slow, fast = r.modes(200.0, 4), r.modes(1500.0, 4)
    for ms in (slow, fast):
        assert [m.whirl for m in ms.modes] == ["backward", "forward", "backward", "forward"]
    for j in range(4):
        grows = fast.modes[j].omega > slow.modes[j].omega
        assert grows == (slow.modes[j].whirl == "forward"), j
    # and the split grows with the disks' polar inertia: none, no split
    still = Rotor(GEOM, [(0, FRAC), (18, FRAC)], [(6, Disk(10.0, 0.05, 0.0))], gyroscopic=False).modes(1500.0, 2)
    assert still.modes[1].omega == pytest.approx(still.modes[0].omega, rel=1e-9)


@pytest.mark.parametrize("speed", [0.0, 800.0])
def test_fractional_poles_converged_and_none_missed(speed):
    r = Rotor(GEOM, [(0, FRAC), (18, RotorBearing(kxx=1e6, cxx=3000.0, alpha_x=0.5, kyy=2e6, cyy=1000.0,
                                                    alpha_y=0.7, kxy=2e4, cxy=5.0))],
              [(6, Disk(10.0, 0.05, 0.1)), (12, Disk(15.0, 0.08, 0.16))])
    ms = r.modes(speed, 6, shapes=True)
    assert len(ms.modes) == 6
    for m in ms.modes:
        assert m.residual <= 1e-10
        D = r.dynamic_stiffness(m.pole, speed)
        assert np.linalg.norm(D @ m.shape) <= 1e-8 * np.linalg.norm(D, 2) * np.linalg.norm(m.shape)
        assert m.omega > 0 and np.isfinite(m.log_dec)
    top = 0.5 * (ms.modes[5].omega + r.modes(speed, 7).modes[6].omega)    # between the 6th and the 7th
    assert count_poles(r, speed, top) == 6
    assert count_poles(r, speed, 0.5 * (ms.modes[1].omega + ms.modes[2].omega)) == 2


def test_a_repeated_pole_at_rest_counts_twice():
    r = _rotor()
    ms = r.modes(0.0, 4)
    assert ms.modes[0].pole == pytest.approx(ms.modes[1].pole, rel=1e-9)
    assert ms.modes[2].pole == pytest.approx(ms.modes[3].pole, rel=1e-9)
    assert count_poles(r, 0.0, 0.5 * (ms.modes[1].omega + ms.modes[2].omega)) == 2


def test_critical_speeds_are_where_any_mode_meets_the_synchronous_line():
    """Each critical speed (backward and forward alike: an isotropic rotor's
    pair gives one of each) is where its mode's damped frequency equals the
    speed, refined from the 50 rad/s grid to 1e-8, and says its whirl."""
    r = _rotor()
    res = campbell(r, np.linspace(0.0, 600.0, 13), 4)
    assert [c.whirl for c in res.criticals] == ["backward", "forward", "backward", "forward"]
    assert res.critical_speeds == sorted(res.critical_speeds)
    for c in res.criticals:
        there = r.modes(c.speed, 4).modes[c.mode - 1]
        assert there.omega == pytest.approx(c.speed, rel=1e-8)
        assert there.whirl == c.whirl and (c.forward > 0.99 if c.whirl == "forward" else c.forward < 0.01)
    assert res.instability_speed is None and res.complete


def test_unbalance_response_solves_the_synchronous_equation_and_peaks_at_the_critical_speed():
    r = _rotor()
    speeds = np.linspace(50.0, 400.0, 351)
    res = unbalance_response(r, [(6, 1e-3, 0.4)], speeds)
    k = 123
    D = r.dynamic_stiffness(1j * speeds[k], speeds[k])
    F = unbalance_force(r, [(6, 1e-3, 0.4)], speeds[k])
    assert np.linalg.norm(D @ res.response[k] - F) <= 1e-13 * np.linalg.norm(D, 2) * np.linalg.norm(res.response[k])
    assert abs(F[4 * 6]) == pytest.approx(1e-3 * speeds[k] ** 2) and np.angle(F[4 * 6]) == pytest.approx(0.4)
    p = res.probe(6)
    wc = campbell(r, np.linspace(0.0, 600.0, 13), 4).critical_speeds[0]
    assert abs(speeds[int(np.argmax(p["major_axis"]))] - wc) < 0.02 * wc
    # an isotropic rotor whirls in circles: x and y equal in amplitude, y 90° behind x
    np.testing.assert_allclose(p["x"]["amplitude"], p["y"]["amplitude"], rtol=1e-9)
    np.testing.assert_allclose(np.exp(1j * (p["x"]["phase"] - p["y"]["phase"])), 1j, atol=1e-9)
    np.testing.assert_allclose(p["major_axis"], p["x"]["amplitude"], rtol=1e-9)


def _cli(*args):
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", *args], capture_output=True, text=True, timeout=300)
    return r


ROTOR_FLAGS = ["--length", "1.5", "--diameter", "0.05", "--elements", "18", "--bearing", "0:1e6:3000:0.5",
               "--bearing", "18:1e6:3000:0.5", "--disk", "6:10:0.05:0.1", "--disk", "12:15:0.08:0.16"]


def test_campbell_and_unbalance_cli(tmp_path):
    r = _cli("campbell", *ROTOR_FLAGS, "--speed", "0:600:13", "--modes", "4", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    lib = campbell(_rotor(), np.linspace(0, 600, 13), 4)
    assert doc["speeds"] == lib.speeds.tolist() and doc["critical_speeds"] == pytest.approx(lib.critical_speeds)
    assert [len(ms) for ms in doc["modes"]] == [4] * 13
    first = doc["modes"][5][0]
    assert set(first) == {"omega", "log_dec", "whirl", "forward", "pole", "residual"} and first["residual"] <= 1e-10
    assert all(reg["complete"] and reg["count"] >= 4 for reg in doc["search"])
    assert all(a["omega"] <= b["omega"] for ms in doc["modes"] for a, b in zip(ms, ms[1:]))
    assert (tmp_path / "campbell.png").stat().st_size > 10_000 and (tmp_path / "campbell.csv").exists()
    one = _cli("campbell", *ROTOR_FLAGS, "--speed", "300:300:1", "--modes", "2", "--json")
    assert one.returncode == 0 and json.loads(one.stdout)["speeds"] == [300.0]
    r = _cli("unbalance", *ROTOR_FLAGS, "--node", "6", "--magnitude", "1e-3", "--phase", "0.4", "--speed",
             "50:400:36", "--probe", "6", "--probe", "12", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    ref = unbalance_response(_rotor(), [(6, 1e-3, 0.4)], np.linspace(50, 400, 36)).probe(12)
    p = doc["probes"][1]
    assert p["node"] == 12 and p["major_axis"] == pytest.approx(ref["major_axis"].tolist(), rel=1e-12)
    assert p["x"]["phase"] == pytest.approx(ref["x"]["phase"].tolist(), abs=1e-12)
    amp = p["amplification"][0]
    assert amp["amplification_factor"] > 2.5 and 0 < amp["separation_margin_required_percent"] < 17
    assert (tmp_path / "unbalance.png").stat().st_size > 10_000
    for bad, word in ((["--speed", "5:1:3"], "--speed"), (["--bearing", "0:1:2"], "NODE:K:C:ALPHA"),
                      (["--disk", "99:1:1:1"], "node 99")):
        r = _cli("campbell", *ROTOR_FLAGS, *bad)
        assert r.returncode == 2 and word in r.stderr, r.stderr


def test_gyroscopic_matrix_is_skew_and_mass_stiffness_symmetric():
    r = _rotor()
    assert np.abs(r.G + r.G.T).max() == 0.0
    assert np.abs(r.M - r.M.T).max() == 0.0 and np.abs(r.K - r.K.T).max() <= 1e-9 * np.abs(r.K).max()
    assert np.all(np.linalg.eigvalsh(r.M) > 0)
    assert r.polar_inertia == pytest.approx(7900 * math.pi * 0.05 ** 4 / 32 * 1.5 + 0.26)


def test_the_readme_rotor_example_says_what_it_computes():
    """The README's Python example of the rotor, run as shown: the critical
    speeds in its comment are the ones it computes."""
    import os
    import re
    text = open(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "README.md")).read()
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "rotor.physics import" in b)
    line = next(x for x in block.splitlines() if ".critical_speeds" in x)
    shown = [float(v) for v in re.search(r"#\s*\[([^\]]*)\]", line).group(1).split(",")]
    scope = {}
    exec(block, scope)                                   # every line, as the README shows it
    got = eval(line.split("#")[0], scope)
    assert got == pytest.approx(shown, abs=0.05)


def test_modes_continued_from_a_nearby_speed_equal_the_modes_solved_afresh():
    """rotor_modes(start=...) (the node's modes following a run-up, 1 %
    speed steps): the same poles, to 1e-10, and the same whirl as the modes
    solved from the viscous starts, over a sweep through the gyroscopic
    splitting of the first pairs."""
    from fracdamp_ros.models.rotor.physics import rotor_modes
    r = _rotor()
    prev = rotor_modes(r, 100.0, 6, shapes=True)
    w = 100.0
    for _ in range(25):
        w *= 1.01
        fresh = rotor_modes(r, w, 6, shapes=True)
        cont = rotor_modes(r, w, 6, shapes=True, start=prev)
        assert np.allclose([m.pole for m in cont.modes], [m.pole for m in fresh.modes], rtol=1e-10, atol=0)
        assert cont.whirl == fresh.whirl
        prev = cont
