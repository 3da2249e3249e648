"""ROSS's rotors brought in: `fracdamp rotor import` of ROSS 2.3.0's own
files (its compressor example: 91 Timoshenko elements, sleeves as coaxial
layers, 7 disks, 2 bearings and 12 seals whose coefficients depend on the
speed; and `rotor_example()` as ROSS's `Rotor.save` writes it) gives a
rotor file whose first 8 modes equal ROSS's at four speeds (damped
frequency 1e-6 relative, log decrement 1e-4, whirl identical; at rest
ROSS's tie-break against our "planar")."""
import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from rossutil import assert_modes_equal_ross

from fracdamp_ros.models.rotor.ross_file import ross_to_rotor_file
from fracdamp_ros.models.rotor.rotorfile import load_rotor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
pytestmark = pytest.mark.xdist_group("ross")


@pytest.fixture(scope="module")
def rs():
    return pytest.importorskip("ross")


def _fracdamp(*args):
    return subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=ROOT, env={**os.environ, "PYTHONPATH": ROOT})


def _import(src, out, *extra):
    r = _fracdamp("rotor", "import", src, "--out", out, "--json", *extra)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _same_modes(ours, ross_rotor, speeds, n=8):
    for speed, ms, modal, lateral in assert_modes_equal_ross(ours, ross_rotor, speeds, n):
        assert ms.complete, speed
        theirs = [_whirl(modal.shapes[i]) for i in lateral]
        # at rest a plane mode is "planar" here (ROSS labels it by a tie-break)
        assert all(o == t or (speed == 0 and o == "planar") for o, t in zip(ms.whirl, theirs)), (speed, ms.whirl)


def _whirl(shape):
    """ROSS's whirl of a mode (every node's orbit forward, backward, or
    mixed), from the nodes that move: ROSS also counts a node the mode
    leaves at rest (a mid-span node of an antisymmetric mode, 1e-10 of the
    largest orbit), whose orbit is noise, and calls such a mode mixed."""
    size = np.array([o.major_axis for o in shape.orbits])
    kappa = np.array([o.kappa for o in shape.orbits])[size > 1e-6 * size.max()]
    return "forward" if np.all(kappa > 0) else "backward" if np.all(kappa <= 0) else "mixed"


def test_the_compressor_example_equals_ross(rs, tmp_path):
    src = os.path.join(os.path.dirname(rs.__file__), "tests", "data", "compressor_example.toml")
    out = tmp_path / "compressor.yaml"
    summary = _import(src, out)
    assert summary["bearings"] == 14 and summary["speed_dependent"] and summary["disks"] == 7
    rf = load_rotor(str(out))
    _same_modes(rf.rotor, rs.compressor_example(), (0.0, 300.0, 600.0, 1000.0))


def test_a_rotor_ross_saves_equals_ross(rs, tmp_path):
    ross_rotor = rs.rotor_example()
    src = tmp_path / "example.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ross_rotor.save(src)
    out = tmp_path / "example.yaml"
    _import(src, out)
    rotor = load_rotor(str(out)).rotor
    _same_modes(rotor, ross_rotor, (0.0, 250.0, 500.0, 1000.0))
    # its bearings have no damping: poles on the axis to roundoff (1e-33 s), which is no instability
    from fracdamp_ros.models.rotor.physics import campbell
    res = campbell(rotor, np.linspace(0.0, 1000.0, 5), 4)
    assert res.instability_speed is None and max(abs(m.log_dec) for ms in res.modes for m in ms.modes) < 1e-12


def test_a_ross_bearing_made_fractional(rs, tmp_path):
    """--fractional TAG:ALPHA: that bearing's direct dampers of order α
    (its c then in N s^α/m); the others as ROSS gave them."""
    src = tmp_path / "example.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rs.rotor_example().save(src)
    tags = [k.split("_", 1)[1] for k in open(src).read().split("\n") if k.startswith('["BearingElement_')]
    tag = tags[0].rstrip('"]')
    _import(src, tmp_path / "f.yaml", "--fractional", f"{tag}:0.5")
    r = load_rotor(str(tmp_path / "f.yaml")).rotor
    alphas = sorted(b.alpha_x for _n, b in r.bearings)
    assert alphas[0] == 0.5 and alphas[-1] == 1.0


def test_what_is_not_handled_is_refused_by_name():
    shaft = {"L": 0.1, "idl": 0.0, "odl": 0.05, "idr": 0.0, "odr": 0.04, "n": 0, "shear_effects": True,
             "material": {"name": "s", "E": 2e11, "rho": 7800.0, "G_s": 8e10}}
    with pytest.raises(ValueError, match="conical"):
        ross_to_rotor_file({"ShaftElement_a": shaft})
    with pytest.raises(ValueError, match="not handled.*MagneticBearingElement"):
        ross_to_rotor_file({"ShaftElement_a": {**shaft, "odr": 0.05}, "MagneticBearingElement_m": {"n": 0}})
    with pytest.raises(ValueError, match="no bearing named"):
        ross_to_rotor_file({"ShaftElement_a": {**shaft, "odr": 0.05}}, fractional={"nope": 0.5})


def test_import_export_gives_ross_its_own_matrices(rs, tmp_path):
    """compressor_example's TOML → our rotor file → `fracdamp rotor export`
    → ROSS's Rotor.load: M, G, K(Ω) and C(Ω) at three speeds equal those of
    ROSS's own compressor_example() to 1e-12 of their largest entry."""
    src = os.path.join(os.path.dirname(rs.__file__), "tests", "data", "compressor_example.toml")
    ours = tmp_path / "compressor.yaml"
    _import(src, ours)
    back = tmp_path / "back.toml"
    r = _fracdamp("rotor", "export", ours, "--out", back)
    assert r.returncode == 0, r.stderr
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a, b = rs.compressor_example(), rs.Rotor.load(back)
    assert a.ndof == b.ndof

    def close(x, y, what):
        assert np.abs(x - y).max() <= 1e-12 * np.abs(x).max(), what
    close(a.M(), b.M(), "M")
    close(a.G(), b.G(), "G")
    for w in (0.0, 500.0, 1000.0):
        close(a.K(w), b.K(w), f"K({w})")
        close(a.C(w), b.C(w), f"C({w})")


def test_a_fractional_bearing_is_not_exported(tmp_path):
    """ROSS has no fractional damper: export refuses it by the bearing's name."""
    shipped = os.path.join(ROOT, "examples", "rotors", "stepped.yaml")
    out = tmp_path / "x.toml"
    r = _fracdamp("rotor", "export", shipped, "--out", str(out))
    assert r.returncode == 2 and "drive_end" in r.stderr and "fractional" in r.stderr and not out.exists()


@pytest.mark.parametrize("which", ["compressor", "rotor_example"])
def test_static_deflection_equals_ross(rs, tmp_path, which):
    """`fracdamp rotor static` of the imported rotor: the deflection under
    gravity at every node and each bearing's load equal ROSS's run_static
    (rigid supports at the bearings, its seals left out) to 1e-9."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ross_rotor = rs.compressor_example() if which == "compressor" else rs.rotor_example()
        src = tmp_path / "r.toml"
        ross_rotor.save(src)
        ref = ross_rotor.run_static()
    out = tmp_path / "r.yaml"
    _import(src, out)
    r = _fracdamp("rotor", "static", str(out), "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    y_ref = np.asarray(ref.deformation).ravel()
    y = np.array(doc["displacement_y_m"])
    assert y.shape == y_ref.shape and np.abs(y).max() > 0
    np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-9 * np.abs(y_ref).max())
    loads = sorted(doc["bearing_loads_N"].values())
    ref_loads = sorted(float(v) for v in ref.bearing_forces.values())
    np.testing.assert_allclose(loads, ref_loads, rtol=1e-9)
    assert sum(loads) == pytest.approx(doc["weight_N"], rel=1e-9)


@pytest.mark.parametrize("which", ["compressor", "rotor_example"])
def test_undamped_critical_speed_map_equals_ross(rs, tmp_path, which):
    """`fracdamp rotor ucs`: the first 4 natural frequencies with every
    bearing (its seals left out) a spring k, at 3 stiffnesses from 1e6 to
    1e10 N/m, equal ROSS's run_ucs to 1e-6."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ross_rotor = rs.compressor_example() if which == "compressor" else rs.rotor_example()
        src = tmp_path / "r.toml"
        ross_rotor.save(src)
        ref = ross_rotor.run_ucs(stiffness_range=(6, 10), num=3, num_modes=16)
    out = tmp_path / "r.yaml"
    _import(src, out)
    r = _fracdamp("rotor", "ucs", str(out), "--k", "1e6:1e10:3:log",
                        "--modes", "4", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    np.testing.assert_allclose(doc["stiffness_N_per_m"], ref.stiffness_log, rtol=1e-12)
    np.testing.assert_allclose(doc["omega_rad_s"], np.asarray(ref.wn)[:4], rtol=1e-6)
