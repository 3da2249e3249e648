"""Identification of the unequal rig's run recorded by the installed node
(per bearing, intervals, the CLI), and runs the tool must refuse."""
import json
import subprocess

import pytest

pytest.importorskip("rclpy")
from identify_runs import CASES, assert_targets, noisy, record_runs  # noqa: E402
from rosutil import _env  # noqa: E402

from fracdamp_ros.analysis.identify import identify, load_run  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("identify_unequal")]   # one worker: one recording


@pytest.fixture(scope="module")
def recorded(install, tmp_path_factory, ros):
    return record_runs(install, tmp_path_factory, ros, ["unequal"])


def test_identify_unequal_bearings_per_bearing_with_intervals(recorded):
    left, right, _node, _chirp = CASES["unequal"]
    res = identify(noisy(load_run(str(recorded["unequal"]))))
    assert res["fit"] == "per bearing" and res["note"] is None
    assert_targets(res, left, right)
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
    left, right, _node, _chirp = CASES["unequal"]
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


