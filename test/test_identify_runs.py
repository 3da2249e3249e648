"""Identification of runs recorded by the installed node, the two rigs
whose bearings are alike (fitted as one set); the unequal rig:
test_identify_runs_unequal.py (a module each: they record and fit on two
workers at once)."""
import pytest

pytest.importorskip("rclpy")
from identify_runs import CASES, assert_targets, noisy, record_runs  # noqa: E402

from fracdamp_ros.analysis.identify import identify, load_run  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("identify_one_set")]   # one worker: one recording


@pytest.fixture(scope="module")
def recorded(install, tmp_path_factory, ros):
    return record_runs(install, tmp_path_factory, ros, ["soft", "stiff_damped"])


@pytest.mark.parametrize("name", ["soft", "stiff_damped"])
def test_identify_identical_bearings_as_one_set(recorded, name):
    left, right, _node, _chirp = CASES[name]
    exact = identify(load_run(str(recorded[name])), symmetric=True)
    assert exact["fit"] == "one set"
    for side in ("left", "right"):      # a noise-free run is fitted to the model's precision
        for q, v in zip(("k", "c", "alpha"), left):
            assert exact["bearings"][side][q] == pytest.approx(v, rel=1e-5, abs=1e-6)
    fit = identify(noisy(load_run(str(recorded[name]))), symmetric=True)
    assert_targets(fit, left, right)
    assert 0.003 < fit["residual"] < 0.01      # the in-band share of the 1 % noise


