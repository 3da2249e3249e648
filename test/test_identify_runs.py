"""Identification of runs recorded by the installed node: a chirp from
`excite`, recorded in ``sync.mode: follow`` (sim time), so that every run is
the same on any machine, however busy; and runs the tool must refuse."""
import json
import subprocess

import numpy as np
import pytest

pytest.importorskip("rclpy")
from rosutil import _env, _stop, _wait_up, start_node  # noqa: E402
from rosutil import recorded as messages_of  # noqa: E402

from fracdamp_ros.analysis.identify import identify, load_run  # noqa: E402
from fracdamp_ros.core.shaft import ShaftGeometry  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("identify_runs")]   # one worker: one recording
GEOM = ShaftGeometry()
MID = GEOM.elements // 2
CHIRP_S, SETTLE_S = 20.0, 2.0

CASES = {   # name: (left (k, c, alpha), right, force node)
    "soft": ((2e4, 300.0, 0.5), (2e4, 300.0, 0.5), MID),
    "stiff_damped": ((1e4, 1000.0, 0.3), (1e4, 1000.0, 0.3), MID),
    "unequal": ((2e4, 300.0, 0.5), (1e4, 1000.0, 0.3), 15),
}


@pytest.fixture(scope="module")
def recorded(install, tmp_path_factory, ros):
    """The three issue runs recorded by the installed node, side by side in
    their own namespaces: a 20 s chirp 1-200 Hz, 20 N, by `excite` on the
    plant's clock, then 2 s of rest; the plants follow its stamps (sim
    time) and stop themselves at the end."""
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "excite"
    procs, dirs = {}, {}
    try:
        for name, (left, right, _node) in CASES.items():
            d = tmp_path_factory.mktemp(name)
            dirs[name] = d
            params = ["end_displacement_rate:=1000.0", "sync.mode:=follow", "real_time_factor:=0.0",
                      f"run.duration:={CHIRP_S + SETTLE_S}"] + [
                f"bearing_{side}.{q}:={float(v)}" for side, b in (("left", left), ("right", right))
                for q, v in zip(("k", "c", "alpha"), b)]
            # one clock per plant and its excite (three sim-time clocks in one domain would mix)
            procs[name] = start_node(install, d, *params, ns=f"/{name}", remaps=[f"/clock:=/{name}/clock"])
        for name in CASES:
            _wait_up(ros, f"/{name}")
        excites = [subprocess.Popen([str(exe), "--ros-args", "-r", f"__ns:=/{name}", "-r", f"/clock:=/{name}/clock",
                                     "-p", "use_sim_time:=true",
                                     "-p", "signal:=chirp", "-p", f"node:={node}", "-p", "amplitude:=20.0",
                                     "-p", "f0:=1.0", "-p", "f1:=200.0", "-p", f"duration:={CHIRP_S}",
                                     "-p", f"settle:={SETTLE_S}", "-p", "lead:=0.2"],
                                    env=_env(install), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
                   for name, (_l, _r, node) in CASES.items()]
        for e in excites:     # a deadline only a hang reaches
            assert e.wait(timeout=600) == 0, e.stderr.read()
        for p in procs.values():
            p.wait(timeout=600)       # the plants stop at run.duration
    finally:
        rcs = {name: _stop(p) for name, p in procs.items()}
    assert all(rc == 0 for rc in rcs.values()), rcs
    files = {name: next(d.glob("*.mcap")) for name, d in dirs.items()}
    for name, f in files.items():         # each one complete: every force of the chirp and its rest
        assert len(messages_of(f, "force")) == int(CHIRP_S * 1000) + int(SETTLE_S * 1000) + 1, name
    return files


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


def test_identify_cli_json_and_fix(install, recorded, tmp_path):
    left, right, _node = CASES["unequal"]
    r = subprocess.run(["fracdamp", "identify", str(recorded["unequal"]), "--json",
                        "--fix", "left.alpha=0.5", "--out", str(tmp_path)],
                       capture_output=True, text=True, env=_env(install), timeout=600)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert set(res["bearings"]) == {"left", "right"} and len(res["band_hz"]) == 2
    assert res["bearings"]["left"]["alpha"] == 0.5 and "alpha" not in res["bearings"]["left"]["ci"]
    for side, truth in (("left", left), ("right", right)):
        for q, v in zip(("k", "c", "alpha"), truth):
            assert res["bearings"][side][q] == pytest.approx(v, rel=1e-5)
    assert (tmp_path / (recorded["unequal"].stem + "_identify.png")).stat().st_size > 10_000
    bad = subprocess.run(["fracdamp", "identify", str(recorded["unequal"]), "--fix", "middle.k=3"],
                         capture_output=True, text=True, env=_env(install), timeout=600)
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


