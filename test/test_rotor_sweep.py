"""Design maps of a rotor file (`fracdamp rotor sweep`): each point the
library's Campbell diagram and API 684 factors of the rotor with that
point's values; the same rows from a Dask cluster of two worker processes
as from one process; resumed without recomputing; every bad request
refused before anything is written."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from fracdamp_ros.models.rotor.physics import amplification_from_model, campbell
from fracdamp_ros.models.rotor.rotorfile import read_rotor
from fracdamp_ros.models.rotor.sweep import apply, make_spec

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = os.path.join(ROOT, "examples", "rotors", "stepped.yaml")
VARY = ["--vary", "bearings.drive_end.k=5e6:4e7:2", "--vary", "disks.0.width=0.03:0.06:2"]


def _sweep(out, *extra):
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "rotor", "sweep", SHIPPED, *VARY, "--speed",
                        "0:1500:7", "--modes", "4", "--criticals", "2", "--out", str(out), "--quiet", "--json",
                        *extra], capture_output=True, text=True, timeout=600, cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": ROOT})
    return r


def _rows(out):
    import csv
    with open(out / "results.csv", newline="") as f:
        return sorted(csv.DictReader(f), key=lambda r: int(r["point"]))     # written as they come


def test_a_rotor_sweep_is_the_library_point_by_point(tmp_path):
    r = _sweep(tmp_path / "one", "--workers", "0")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["points"] == 4
    rows = _rows(tmp_path / "one")
    spec = make_spec(SHIPPED, {"bearings.drive_end.k": "5e6:4e7:2", "disks.0.width": "0.03:0.06:2"},
                     speeds="0:1500:7", modes=4, criticals=2)
    for row in rows[::3]:                          # the grid's corners
        pt = {k: float(row[k]) for k in spec["axes"]}
        rf = read_rotor(apply(spec["rotor"], pt))
        res = campbell(rf.rotor, np.linspace(0, 1500, 7), 4)
        assert float(row["critical_1"]) == pytest.approx(res.criticals[0].speed, rel=1e-12)
        assert float(row["log_dec_1"]) == pytest.approx(res.criticals[0].log_dec, rel=1e-12)
        amp = amplification_from_model(rf.rotor, rf.unbalances, rf.probes[0][1], res.criticals[0].speed)
        assert float(row["af_1"]) == pytest.approx(amp["amplification_factor"], rel=1e-9)
        assert row["complete"] == "1.0"
    # a stiffer drive-end bearing raises the first critical speed
    k_lo = [float(r_["critical_1"]) for r_ in rows if float(r_["bearings.drive_end.k"]) == 5e6]
    k_hi = [float(r_["critical_1"]) for r_ in rows if float(r_["bearings.drive_end.k"]) == 4e7]
    assert all(b > a for a, b in zip(k_lo, k_hi))
    again = _sweep(tmp_path / "one", "--workers", "0")
    assert again.returncode == 0 and json.loads(again.stdout)["computed"] == 0


def test_a_cluster_of_two_gives_the_same_rows(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    assert _sweep(one, "--workers", "0").returncode == 0
    r = _sweep(two, "--workers", "2", "--batch", "1")
    assert r.returncode == 0, r.stderr
    assert _rows(one) == _rows(two)


@pytest.mark.parametrize("vary, message", [
    ("bearings.nope.k=1:2:2", "no bearing named 'nope'"),
    ("disks.7.m=1:2:2", "disks has items 0 .. 1"),
    ("sections.1.od=0.01:0.02:2", "inner diameter"),
    ("bearings.drive_end.k", "expected PATH=A:B:N"),
])
def test_a_bad_rotor_sweep_writes_nothing(tmp_path, vary, message):
    out = tmp_path / "never"
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "rotor", "sweep", SHIPPED, "--vary", vary,
                        "--out", str(out), "--workers", "0"], capture_output=True, text=True, timeout=300, cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": ROOT})
    assert r.returncode == 2 and message in r.stderr and not out.exists(), r.stderr
