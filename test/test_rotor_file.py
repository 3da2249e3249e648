"""The rotor file: a stepped, bored rotor with a disk from its geometry,
a point mass, anisotropic bearings and a material of its own, read and
compared with the same rotor built in ROSS 2.3.0 (modes at two speeds);
its mistakes refused naming the entry; `fracdamp campbell|unbalance
--rotor FILE` on the command line."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from rossutil import assert_modes_equal_ross

from fracdamp_ros.models.rotor.rotorfile import load_rotor, read_rotor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = os.path.join(ROOT, "examples", "rotors", "stepped.yaml")

FILE = """
materials:
  mine: {E: 2.05e11, rho: 7850.0, poisson: 0.29}
shear: true
sections:
  - {length: 0.1, od: 0.05, material: mine, elements: 2}
  - {length: 0.6, od: 0.08, id: 0.03, material: mine, elements: 6}
  - {length: 0.2, od: 0.05, material: mine, elements: 2}
disks:
  - {position: 0.4, width: 0.05, od: 0.35, id: 0.08, material: mine}
masses:
  - {node: 9, m: 2.5}
bearings:
  - {name: a, position: 0.05, k: 2.0e7, c: 3000.0, alpha: 1.0}
  - {name: b, position: 0.8, kxx: 2.0e7, kyy: 3.0e7, cxx: 3000.0, cyy: 4000.0, alpha_x: 1.0}
unbalances:
  - {position: 0.41, magnitude: 1.0e-4, phase: 0.5}
"""


def _write(tmp_path, text, name="rotor.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_the_file_is_the_rotor_it_describes(tmp_path):
    import yaml
    rf = load_rotor(_write(tmp_path, FILE))
    r = rf.rotor
    assert r.n_nodes == 11 and r.geom.length == pytest.approx(0.9) and r.geom.shear
    x = r.geom.nodes_x
    assert [n for n, _ in r.bearings] == [1, 9] and x[1] == pytest.approx(0.05) and x[9] == pytest.approx(0.8)
    (n_disk, disk), (n_mass, mass) = r.disks
    m = 7850.0 * np.pi * 0.05 * (0.35 ** 2 - 0.08 ** 2) / 4          # a ring of steel 50 mm wide
    assert (n_disk, n_mass) == (5, 9) and disk.m == pytest.approx(m, rel=1e-12) and mass.m == 2.5
    assert disk.ip == pytest.approx(m * (0.35 ** 2 + 0.08 ** 2) / 8, rel=1e-12)
    b = r.bearings[1][1]
    assert (b.kxx, b.kyy, b.cxx, b.cyy) == (2e7, 3e7, 3000.0, 4000.0)
    assert rf.unbalances == [(5, 1e-4, 0.5)] and any("0.41 m at node 5" in n for n in rf.notes)
    # the same dictionary read directly: the same matrices
    again = read_rotor(yaml.safe_load(FILE)).rotor
    np.testing.assert_array_equal(again.M, r.M)


@pytest.mark.xdist_group("ross")
def test_the_file_rotor_equals_ross(tmp_path):
    rs = pytest.importorskip("ross")
    r = load_rotor(_write(tmp_path, FILE)).rotor
    mat = rs.Material(name="mine_t", rho=7850.0, E=2.05e11, Poisson=0.29)
    els = [rs.ShaftElement(L / n, idl=i_d, odl=od, material=mat, shear_effects=True, rotary_inertia=True,
                           gyroscopic=True) for L, od, i_d, n in ((0.1, 0.05, 0.0, 2), (0.6, 0.08, 0.03, 6),
                                                                  (0.2, 0.05, 0.0, 2)) for _ in range(n)]
    disks = [rs.DiskElement.from_geometry(n=5, material=mat, width=0.05, i_d=0.08, o_d=0.35),
             rs.DiskElement(n=9, m=2.5, Id=0.0, Ip=0.0)]
    bearings = [rs.BearingElement(n=1, kxx=2e7, cxx=3000.0), rs.BearingElement(n=9, kxx=2e7, kyy=3e7, cxx=3000.0,
                                                                               cyy=4000.0)]
    ross_rotor = rs.Rotor(els, disks, bearings)
    assert len(list(assert_modes_equal_ross(r, ross_rotor, (0.0, 1000.0), 6))) == 2


@pytest.mark.parametrize("change, message", [
    (("od: 0.08, id: 0.03", "od: 0.03, id: 0.03"), r"sections\[1\].*inner diameter"),
    (("material: mine, elements: 6", "material: unobtainium, elements: 6"), r"sections\[1\].*unobtainium"),
    (("position: 0.8, kxx", "position: 1.8, kxx"), r"bearings\[1\].*off the shaft"),
    (("{name: a, position: 0.05, k: 2.0e7", "{name: a, position: 0.05, k: 2.0e7, kxx: 1.0"),
     r"bearings\[0\].*not both"),
    (("masses:", "mases:"), r"unknown key.*mases"),
    (("{node: 9, m: 2.5}", "{node: 11, m: 2.5}"), r"masses\[0\].*node must be"),
    (("magnitude: 1.0e-4", "magnitude: lots"), r"unbalances\[0\].*must be a number"),
    (("shear: true", "shear: maybe"), r"shear must be true or false"),
    (("sections:\n", "sections: []\nx:\n"), r"unknown key"),
])
def test_a_mistake_is_named(tmp_path, change, message):
    with pytest.raises(ValueError, match=message):
        load_rotor(_write(tmp_path, FILE.replace(*change)))


def test_a_file_that_is_not_a_rotor_is_refused(tmp_path):
    with pytest.raises(ValueError, match="not YAML"):
        load_rotor(_write(tmp_path, "sections: [\n"))
    with pytest.raises(ValueError, match="expected a mapping"):
        load_rotor(_write(tmp_path, "- 1\n- 2\n"))
    with pytest.raises(ValueError, match="No such file"):
        load_rotor(str(tmp_path / "missing.yaml"))


def _fracdamp(*args):
    return subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT, env={**os.environ, "PYTHONPATH": ROOT})


def test_campbell_and_unbalance_of_a_rotor_file(tmp_path):
    """The shipped example through the CLI: its Campbell diagram as JSON
    equals the library's on the file's rotor, and the unbalance response
    takes the file's unbalance and probe."""
    from fracdamp_ros.models.rotor.physics import campbell
    r = _fracdamp("campbell", "--rotor", SHIPPED, "--speed", "0:1500:4", "--modes", "4", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    ref = campbell(load_rotor(SHIPPED).rotor, np.linspace(0, 1500, 4), 4)
    assert doc["speeds"] == ref.speeds.tolist() and doc["complete"]
    np.testing.assert_allclose([[m["omega"] for m in ms] for ms in doc["modes"]],
                               [[m.omega for m in ms.modes] for ms in ref.modes], rtol=1e-9)
    assert {"omega", "log_dec", "whirl", "pole", "residual"} <= set(doc["modes"][0][0])
    r = _fracdamp("unbalance", "--rotor", SHIPPED, "--speed", "100:1500:30", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["unbalances"] == [{"node": 6, "magnitude": 2e-4, "phase": 0.0}]
    assert [p["node"] for p in doc["probes"]] == [6]
    r = _fracdamp("simulate", "--model", "rotor", "--rotor", SHIPPED, "--speed", "300", "--t-end", "0.1",
                  "--steps", "100", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert [p["node"] for p in doc["probes"]] == [6] and len(doc["t"]) == 101
    assert max(map(abs, doc["probes"][0]["x"])) > 0
    bad = _write(tmp_path, FILE.replace("od: 0.08, id: 0.03", "od: 0.03, id: 0.03"))
    r = _fracdamp("campbell", "--rotor", bad)
    assert r.returncode == 2 and "sections[1]" in r.stderr and "Traceback" not in r.stderr
    r = _fracdamp("campbell", "--rotor", SHIPPED, "--disk", "3:1:0.1:0.2")
    assert r.returncode == 2 and "--rotor FILE describes the whole rotor" in r.stderr


def test_the_shipped_stepped_rotor_its_poles_and_its_orbit():
    """examples/rotors/stepped.yaml (stepped and bored, Timoshenko, a disk
    from its geometry, fractional bearings α = 0.5): each reported pole is a
    root of the full dynamic stiffness (σ_min(D(s)) a hundredth of its value
    1e-6 away at least), and from rest at 300 rad/s the orbit at the probe
    settles to the frequency-domain unbalance response within 2e-3 of its
    amplitude (α = 0.5 leaves a t^(-1.5) tail: 6 s of run)."""
    from fracdamp_ros.models.rotor.physics import unbalance_response
    from fracdamp_ros.models.rotor.stepping import RotorPlant
    rf = load_rotor(SHIPPED)
    r, speed = rf.rotor, 300.0
    smin = lambda s: np.linalg.svd(r.dynamic_stiffness(s, speed), compute_uv=False)[-1]  # noqa: E731
    ms = r.modes(speed, 6)
    assert ms.complete
    for m in ms.modes:
        assert smin(m.pole) <= 1e-2 * smin(m.pole * (1 + 1e-6)), m
    _name, node, _angle = rf.probes[0]
    run = RotorPlant(r, rf.unbalances, speed, dt=1e-3).run(6.0, probes=[node])
    x, y = run.probes[node]
    q = unbalance_response(r, rf.unbalances, [speed]).response[0]
    X, Y = q[4 * node], q[4 * node + 1]
    amp = max(abs(X), abs(Y))
    last = run.t > 5.0
    assert np.max(np.abs(x[last] - np.real(X * np.exp(1j * speed * run.t[last])))) < 2e-3 * amp
    assert np.max(np.abs(y[last] - np.real(Y * np.exp(1j * speed * run.t[last])))) < 2e-3 * amp
    assert np.max(np.abs(x[last])) > 0.5 * amp


def test_speeds_in_rpm(tmp_path):
    """--speed-unit rpm: the speeds asked in rpm are the same diagram as
    in rad/s (its JSON in rad/s), and the text and the CSV say rpm."""
    import math
    a = _fracdamp("campbell", "--rotor", SHIPPED, "--speed", "0:12000:3", "--modes", "2", "--speed-unit", "rpm",
                  "--json")
    b = _fracdamp("campbell", "--rotor", SHIPPED, "--speed", f"0:{12000 * math.pi / 30!r}:3", "--modes", "2",
                  "--json")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    da, db = json.loads(a.stdout), json.loads(b.stdout)
    np.testing.assert_allclose(da["speeds"], db["speeds"], rtol=1e-12)
    np.testing.assert_allclose(da["critical_speeds"], db["critical_speeds"], rtol=1e-9)
    t = _fracdamp("campbell", "--rotor", SHIPPED, "--speed", "0:12000:3", "--modes", "2", "--speed-unit", "rpm",
                  "--out", str(tmp_path))
    assert t.returncode == 0, t.stderr
    line = next(x for x in t.stdout.splitlines() if x.startswith("critical speeds (rpm)"))
    first = float(line.split(":")[1].split("(")[0])
    assert first == pytest.approx(da["critical_speeds"][0] * 30 / math.pi, rel=1e-5)
    assert open(tmp_path / "campbell.csv").readline().startswith("speed (rpm),mode,omega (cpm)")


def test_mode_shapes_and_drawing(tmp_path):
    """`fracdamp rotor modes FILE --speed W`: the shapes written are the
    library's mode vectors (x, y per node), each a root of D(s) with its
    vector (‖D v‖ small against ‖D‖ ‖v‖); `fracdamp rotor draw` writes a PNG
    that matplotlib reads back."""
    from fracdamp_ros.models.rotor.physics import rotor_modes
    r = _fracdamp("rotor", "modes", SHIPPED, "--speed", "300", "--modes", "3", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    rotor = load_rotor(SHIPPED).rotor
    ref = rotor_modes(rotor, 300.0, 3, shapes=True)
    for m, d in zip(ref.modes, doc["modes"]):
        assert d["omega"] == pytest.approx(m.omega, rel=1e-12)
        X = np.array(d["x"]["re"]) + 1j * np.array(d["x"]["im"])
        np.testing.assert_allclose(X, m.shape[0::4], atol=1e-12)
        v = m.shape
        D = rotor.dynamic_stiffness(m.pole, 300.0)
        assert np.linalg.norm(D @ v) <= 1e-8 * np.linalg.norm(D) * np.linalg.norm(v)
    rows = open(tmp_path / "mode_shapes.csv").read().splitlines()
    assert rows[0].startswith("mode,omega (rad/s)") and len(rows) == 1 + 3 * rotor.n_nodes
    png = tmp_path / "rotor.png"
    r = _fracdamp("rotor", "draw", SHIPPED, "--out", str(png))
    assert r.returncode == 0, r.stderr
    import matplotlib.image
    img = matplotlib.image.imread(str(png))
    assert img.ndim == 3 and img.shape[1] > 500


TABLE = FILE.replace("  - {name: b, position: 0.8, kxx: 2.0e7, kyy: 3.0e7, cxx: 3000.0, cyy: 4000.0, alpha_x: 1.0}",
                     "  - {name: b, position: 0.8, speeds: [0.0, 500.0, 1000.0], kxx: [1.0e7, 2.0e7, 4.0e7],\n"
                     "     kyy: [1.5e7, 3.0e7, 6.0e7], cxx: [2000.0, 3000.0, 5000.0], kxy: [0.0, 1.0e6, 3.0e6]}")


def test_speed_dependent_bearings_in_time():
    """A bearing whose k, c and cross-coupling change with speed, stepped in
    time: from rest at 600 rad/s, and after a run-up 300 → 600 rad/s (its
    bands' bearings taken at each band's speed), the orbit settles to the
    steady response with the bearing at 600 rad/s (2e-3 of its amplitude),
    which is not the one with it at rest (more than 5 % apart)."""
    import yaml

    from fracdamp_ros.models.rotor.physics import unbalance_response
    from fracdamp_ros.models.rotor.stepping import RotorPlant, SpeedProfile
    rf = read_rotor(yaml.safe_load(TABLE))
    r, node, W = rf.rotor, 5, 600.0
    assert r.speed_dependent
    q = unbalance_response(r, rf.unbalances, [W]).response[0]
    X, Y = q[4 * node], q[4 * node + 1]
    amp = max(abs(X), abs(Y))
    at_rest = read_rotor(yaml.safe_load(TABLE.replace("speeds: [0.0, 500.0, 1000.0]", "speeds: [0.0]")
                                        .replace("[1.0e7, 2.0e7, 4.0e7]", "[1.0e7]")
                                        .replace("[1.5e7, 3.0e7, 6.0e7]", "[1.5e7]")
                                        .replace("[2000.0, 3000.0, 5000.0]", "[2000.0]")
                                        .replace("[0.0, 1.0e6, 3.0e6]", "[0.0]"))).rotor
    X0 = unbalance_response(at_rest, rf.unbalances, [W]).response[0][4 * node]
    assert abs(X0 - X) > 0.05 * amp
    for profile, t_end in ((W, 1.5), (SpeedProfile([(0.0, 300.0), (1.0, W)]), 2.5)):
        run = RotorPlant(r, rf.unbalances, profile, dt=1e-3).run(t_end, probes=[node])
        x, y = run.probes[node]
        last = run.t > t_end - 0.3
        assert np.abs(x[last] - np.real(X * np.exp(1j * W * run.t[last] + 1j * _phase(profile, run.t[last], W)))
                      ).max() < 2e-3 * amp
        assert np.abs(x[last]).max() > 0.5 * amp


def _phase(profile, t, W):
    """The unbalance's angle minus W t (0 at constant speed; after a ramp the angle it gained)."""
    if not hasattr(profile, "angle"):
        return 0.0
    return np.array([profile.angle(ti) for ti in t]) - W * t
