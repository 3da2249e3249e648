"""Identification: the stepped model against the integrator, and fits of
runs recorded by the installed node under `excite` (issue targets)."""
import json
import subprocess
import sys

import numpy as np
import pytest
from rosutil import ROOT, _env, _stop, _wait_up, start_node

from fracdamp_ros.analysis.identify import RunData, identify, load_run
from fracdamp_ros.core.plant import ShaftPlant
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry
from fracdamp_ros.core.stepped import SteppedResponse

GEOM = ShaftGeometry()
MID = GEOM.elements // 2


def _plant_run(bearings, node, n, substeps, seed=3, base=False):
    """The integrator stepped one output step at a time under a random
    force at ``node`` (and base motion under the left bearing)."""
    p = ShaftPlant(GEOM, dt=1e-3, substeps=substeps, bearings=bearings)
    rng = np.random.default_rng(seed)
    f = 20 * rng.standard_normal(n)
    yb = 1e-4 * rng.standard_normal(n) if base else np.zeros(n)
    y = np.zeros(n)
    for i in range(n - 1):
        p.set_force(node, f[i])
        p.set_base(yb[i], 0.0)
        p.advance(1)
        y[i + 1] = p.end_displacement
    return p, f, yb, y


@pytest.mark.parametrize("substeps", [1, 8])
def test_stepped_response_is_the_integrator(substeps):
    """The frequency-domain model of the stepped plant reproduces Newmark–GL
    (SOE history) stepped in the time domain, force and base inputs."""
    bearings = [(0, Bearing(2e4, 300, 0.5)), (GEOM.elements, Bearing(1e4, 1000, 0.3))]
    p, f, yb, y = _plant_run(bearings, MID, 1500, substeps, base=True)
    sh = p.shaft
    S = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, substeps, sh.end_dof,
                        [("dof", sh.node_dof(MID)), ("base", 0)], 2048)
    ym = S.response(sh.k, sh.c, sh.alpha, S.spectra(np.vstack([f, yb])), y.size)
    assert np.max(np.abs(ym - y)) < 2e-6 * np.max(np.abs(y))
    # and the substeps matter: the single-step model is far off the substepped plant
    if substeps > 1:
        S1 = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, 1, sh.end_dof,
                             [("dof", sh.node_dof(MID)), ("base", 0)], 2048)
        y1 = S1.response(sh.k, sh.c, sh.alpha, S1.spectra(np.vstack([f, yb])), y.size)
        assert np.max(np.abs(y1 - y)) > 1e-3 * np.max(np.abs(y))


def test_model_derivatives_match_differences():
    sh = Shaft(GEOM, bearings=[(0, Bearing()), (GEOM.elements, Bearing())])
    S = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, 4, sh.end_dof,
                        [("dof", sh.node_dof(15)), ("base", 0), ("base", 1)], 1024)
    x = np.array([2e4, 300, 0.5, 1e4, 1000, 0.3])
    H, dH = S.transfer(x[0::3], x[1::3], x[2::3], derivatives=True)
    for q in range(6):
        h = 1e-6 * x[q]
        up, dn = x.copy(), x.copy()
        up[q] += h
        dn[q] -= h
        fd = (S.transfer(up[0::3], up[1::3], up[2::3]) - S.transfer(dn[0::3], dn[1::3], dn[2::3])) / (2 * h)
        assert np.max(np.abs(fd - dH[:, q])) < 1e-6 * np.max(np.abs(dH[:, q]))


def test_confounded_bearings_fall_back_to_one_set():
    """Force and output at mid-span of a symmetric shaft: left and right
    bearings act identically, the per-bearing problem is singular; the tool
    sees it from its conditioning, fits one set (right), unless forced."""
    b = Bearing(2e4, 300, 0.5)
    sh = Shaft(GEOM, bearings=[(0, b), (GEOM.elements, b)])
    n = 4000
    u = 20 * np.random.default_rng(1).standard_normal(n)
    out = sh.node_dof(MID)
    S = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, 4, out, [("dof", out)], 8192)
    y = S.response(sh.k, sh.c, sh.alpha, S.spectra(u), n)
    data = RunData(sh, ["left", "right"], 1e-3, 4, [("dof", out)], ["force"], u[None], np.arange(n), y,
                   out_dof=out)
    res = identify(data, band=(1.0, 200.0))
    assert res["fit"] == "one set" and "cannot be told apart" in res["note"]
    assert max(abs(v) for v in res["conditioning"]["pair_correlation"].values()) > 0.99
    for side in ("left", "right"):
        assert res["bearings"][side]["k"] == pytest.approx(2e4, rel=1e-4)
        assert res["bearings"][side]["c"] == pytest.approx(300, rel=1e-3)
        assert res["bearings"][side]["alpha"] == pytest.approx(0.5, abs=1e-4)
    forced = identify(data, band=(1.0, 200.0), per_bearing=True)
    assert forced["fit"] == "per bearing" and "forced" in forced["note"]


# ---------------------------------------------------------------- node runs
CASES = {   # name: (left (k, c, alpha), right, force node)
    "soft": ((2e4, 300.0, 0.5), (2e4, 300.0, 0.5), MID),
    "stiff_damped": ((1e4, 1000.0, 0.3), (1e4, 1000.0, 0.3), MID),
    "unequal": ((2e4, 300.0, 0.5), (1e4, 1000.0, 0.3), 15),
}


@pytest.fixture(scope="module")
def recorded(install, tmp_path_factory, ros):
    """The three issue runs recorded by the installed node, side by side in
    their own namespaces: a 20 s chirp 1-200 Hz, 20 N, by `excite`."""
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "excite"
    procs, dirs = {}, {}
    try:
        for name, (left, right, _node) in CASES.items():
            d = tmp_path_factory.mktemp(name)
            dirs[name] = d
            params = ["end_displacement_rate:=1000.0"] + [
                f"bearing_{side}.{q}:={float(v)}" for side, b in (("left", left), ("right", right))
                for q, v in zip(("k", "c", "alpha"), b)]
            procs[name] = start_node(install, d, *params, ns=f"/{name}")
        for name in CASES:
            _wait_up(ros, f"/{name}")
        excites = [subprocess.Popen([str(exe), "--ros-args", "-r", f"__ns:=/{name}", "-p", "signal:=chirp",
                                     "-p", f"node:={node}", "-p", "amplitude:=20.0", "-p", "f0:=1.0",
                                     "-p", "f1:=200.0", "-p", "duration:=20.0"],
                                    env=_env(install), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
                   for name, (_l, _r, node) in CASES.items()]
        for e in excites:
            assert e.wait(timeout=120) == 0, e.stderr.read()
    finally:
        rcs = {name: _stop(p) for name, p in procs.items()}
    assert all(rc == 0 for rc in rcs.values()), rcs
    return {name: next(d.glob("*.mcap")) for name, d in dirs.items()}


def _noisy(data, fraction=0.01, seed=7):
    rng = np.random.default_rng(seed)
    data.y = data.y + fraction * np.sqrt(np.mean(data.y**2)) * rng.standard_normal(data.y.size)
    return data


def _assert_targets(res, truth_left, truth_right):
    for side, truth in (("left", truth_left), ("right", truth_right)):
        b = res["bearings"][side]
        k, c, a = truth
        assert abs(b["alpha"] - a) <= 0.02, (side, b)
        assert abs(b["c"] / c - 1) <= 0.05, (side, b)
        assert abs(b["k"] / k - 1) <= 0.02, (side, b)
    assert res["seconds"] < 60


@pytest.mark.parametrize("name", ["soft", "stiff_damped"])
def test_identify_identical_bearings_as_one_set(recorded, name):
    left, right, _node = CASES[name]
    exact = identify(load_run(str(recorded[name])), symmetric=True)
    assert exact["fit"] == "one set"
    for side in ("left", "right"):      # a noise-free run is fitted to the model's precision
        for q, v in zip(("k", "c", "alpha"), left):
            assert exact["bearings"][side][q] == pytest.approx(v, rel=1e-5, abs=1e-6)
    noisy = identify(_noisy(load_run(str(recorded[name]))), symmetric=True)
    _assert_targets(noisy, left, right)
    assert 0.003 < noisy["residual"] < 0.01      # the in-band share of the 1 % noise


def test_identify_unequal_bearings_per_bearing_with_intervals(recorded):
    left, right, _node = CASES["unequal"]
    res = identify(_noisy(load_run(str(recorded["unequal"]))))
    assert res["fit"] == "per bearing" and res["note"] is None
    _assert_targets(res, left, right)
    # One noise draw: each 95 % interval holds the truth 95 % of the time, so
    # the six together fail now and then (a recording of the node differs
    # run to run).  Asserted: the truth within twice the half-width (3.9 σ:
    # an interval too narrow by 2x fails) and no half-width above twice the
    # targets (left c measured at 0.9 of its target: the least determined);
    # the coverage over draws is measured by bench/bench_identify.py.
    tol = {"k": 0.04, "c": 0.10, "alpha": 0.04}
    for side, truth in (("left", left), ("right", right)):
        ci = res["bearings"][side]["ci"]
        for q, v in zip(("k", "c", "alpha"), truth):
            mid, half = 0.5 * (ci[q][0] + ci[q][1]), 0.5 * (ci[q][1] - ci[q][0])
            assert abs(mid - v) <= 2 * half, (side, q, ci[q], v)
            assert half <= tol[q] * (1 if q == "alpha" else v), (side, q, ci[q])


def test_identify_cli_json_and_fix(recorded, tmp_path):
    left, right, _node = CASES["unequal"]
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "identify", str(recorded["unequal"]), "--json",
                        "--fix", "left.alpha=0.5", "--out", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert set(res["bearings"]) == {"left", "right"} and len(res["band_hz"]) == 2
    assert res["bearings"]["left"]["alpha"] == 0.5 and "alpha" not in res["bearings"]["left"]["ci"]
    for side, truth in (("left", left), ("right", right)):
        for q, v in zip(("k", "c", "alpha"), truth):
            assert res["bearings"][side][q] == pytest.approx(v, rel=1e-5)
    assert (tmp_path / (recorded["unequal"].stem + "_identify.png")).stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "identify", str(recorded["unequal"]),
                          "--fix", "middle.k=3"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert bad.returncode == 2 and "middle.k" in bad.stderr


def test_identify_refuses_a_run_it_cannot_fit(tmp_path):
    """A run without applied_inputs, and one whose bearings changed while it
    ran, are refused with a message (not fitted wrongly)."""
    from geometry_msgs.msg import PointStamped

    from fracdamp_ros.mcap_log.recorder import Recorder
    from fracdamp_ros.params import defaults
    from fracdamp_ros.ros import messages

    def run(name, with_inputs, change):
        rec = Recorder(str(tmp_path / name), defaults(), "test")
        for i in range(200):
            if with_inputs and i == 0:
                doc = [{"topic": "force", "key": ["force", 30], "value": [5.0, 0.0], "step": 0, "t": 0.0,
                        "stamp": None, "late": False, "superseded": False}]
                rec.write("applied_inputs", messages.string(json.dumps(doc)), 0)
            pt = PointStamped()
            pt.header.stamp.sec, pt.header.stamp.nanosec = divmod(i * 1_000_000, 1_000_000_000)
            pt.point.y = 1e-6 * i
            rec.write("end_displacement", pt, i * 1_000_000)
            if change and i == 100:
                rec.log_parameters({"bearing_left.c": 80.0}, i * 1_000_000)
        rec.close()
        return str(tmp_path / name)

    with pytest.raises(ValueError, match="no applied_inputs"):
        load_run(run("quiet.mcap", False, False))
    with pytest.raises(ValueError, match="bearing_left.c was changed during the run"):
        load_run(run("changed.mcap", True, True))
    data = load_run(run("fine.mcap", True, False))
    assert data.channels == [("dof", 60)] and data.u[0, 0] == 5.0 and data.y.size == 200


def test_identify_from_a_decimated_end_displacement():
    """end_displacement at 100 Hz of a 1 kHz plant (the default rates): the
    model is compared at the recorded steps only, the band stops below the
    output's Nyquist frequency."""
    from fracdamp_ros.signals import samples
    b = Bearing(1e4, 1000.0, 0.3)
    p = ShaftPlant(GEOM, dt=1e-3, substeps=4, bearings=[(0, b), (GEOM.elements, b)])
    _tau, f = samples("chirp", 1000.0, 10.0, amplitude=20.0, f0=1.0, f1=40.0)
    u = np.concatenate((np.zeros(200), f, np.zeros(500)))
    y = np.zeros(u.size)
    for i in range(u.size - 1):
        p.set_force(MID, u[i])
        p.advance(1)
        y[i + 1] = p.end_displacement
    steps = np.arange(0, u.size, 10)
    sh = Shaft(GEOM, bearings=[(0, Bearing()), (GEOM.elements, Bearing())])
    data = RunData(sh, ["left", "right"], 1e-3, 4, [("dof", sh.node_dof(MID))], ["force"], u[None], steps, y[steps])
    res = identify(data, symmetric=True)
    assert res["band_hz"][1] <= 45.0 and res["samples"] == steps.size
    for q, v in zip(("k", "c", "alpha"), (1e4, 1000.0, 0.3)):
        assert res["bearings"]["left"][q] == pytest.approx(v, rel=1e-5)
