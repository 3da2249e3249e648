"""Input validation (with a fuzz test) and the fracdamp command line."""
import json
import math
import re
import subprocess
import sys

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from fracdamp_ros.core.eigen import complex_modes
from fracdamp_ros.core.newmark import DEFAULT_SUBSTEPS
from fracdamp_ros.core.oscillator import OscillatorParams, poles
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry
from fracdamp_ros.inputs import InputRejected, parse_base_excitation, parse_base_vector, parse_force


def test_force_frames_and_limits():
    f = parse_force("node_7", 3.0, -1.0, default_node=60, n_nodes=61)
    assert (f.node, f.force, f.moment) == (7, 3.0, -1.0)
    assert parse_force("", 1.0, 0.0, default_node=60, n_nodes=61).node == 60
    for bad in ("node_61", "node_-1", "node_x", "base", "node_1 ", "NODE_1",
                # Arabic-Indic 3, fullwidth 5, a trailing newline, superscript 2
                "node_\u0663", "node_\uff15", "node_5\n", "node_\u00b2"):
        with pytest.raises(InputRejected):
            parse_force(bad, 1.0, 0.0, default_node=60, n_nodes=61)
    for val in (math.nan, math.inf, 1e9):
        with pytest.raises(InputRejected):
            parse_force("", val, 0.0, default_node=0, n_nodes=2)


def test_base_excitation_lengths():
    assert parse_base_excitation([1e-3]) == (1e-3, 1e-3)
    assert parse_base_excitation([1e-3, -2e-3]) == (1e-3, -2e-3)
    for bad in ([], [0, 0, 0], [math.nan, 0], [1.0, 0.0]):
        with pytest.raises(InputRejected):
            parse_base_excitation(bad)


def test_stamped_base_vector():
    assert parse_base_vector(1e-3, -2e-3, 0.0) == (1e-3, -2e-3)
    assert parse_base_vector(1e-3, 0.0, 5.0, n_bearings=1) == (1e-3,)
    for args, kw, why in (((1e-3, 1e-3, 0.0), {"n_bearings": 1}, "one base"), ((0.0, 0.0, math.nan), {}, "vector.z"),
                          ((1.0, 0.0, 0.0), {}, "exceeds the limit")):
        with pytest.raises(InputRejected, match=why):
            parse_base_vector(*args, **kw)


@settings(max_examples=400, deadline=None)
@given(frame=st.text(max_size=12), fy=st.floats(allow_nan=True, allow_infinity=True),
       mz=st.floats(allow_nan=True, allow_infinity=True),
       extra=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4))
def test_fuzz_force_conversion_accepts_only_applicable_inputs(frame, fy, mz, extra):
    try:
        f = parse_force(frame, fy, mz, default_node=3, n_nodes=11, other_components=extra)
    except InputRejected:
        return
    assert 0 <= f.node < 11 and math.isfinite(f.force) and math.isfinite(f.moment)
    # only the empty frame or exactly "node_" + ASCII digits naming that node
    assert frame == "" or re.fullmatch(f"node_0*{f.node}" if f.node else "node_0+", frame, re.ASCII)
    assert abs(f.force) <= 1e5 and abs(f.moment) <= 1e4
    assert all(math.isfinite(x) for x in extra)


@settings(max_examples=300, deadline=None)
@given(data=st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4))
def test_fuzz_base_conversion(data):
    try:
        y = parse_base_excitation(data)
    except InputRejected:
        return
    assert len(y) == 2 and all(math.isfinite(v) and abs(v) <= 0.05 for v in y)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", *args],
                          capture_output=True, text=True, timeout=120)


def test_cli_poles_json_matches_library():
    r = _cli("poles", "--m", "1", "--c", "1", "--k", "1", "--alpha", "0.5", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    ref = poles(OscillatorParams(1, 1, 1, 0.5))
    assert doc["omega_d"] == ref.omega_d and len(doc["r_roots"]) == 4
    assert sum(doc["r_true"]) == 2


def test_cli_response_json_full_precision():
    r = _cli("response", "--alpha", "1", "--c", "0.4", "--k", "4", "--excitation", "ic",
             "--x0", "1", "--dt", "1e-3", "--t-end", "2", "--json")
    doc = json.loads(r.stdout)
    from fracdamp_ros.core.oscillator import viscous_response
    t, x = np.array(doc["t"]), np.array(doc["x"])
    assert x.size == 2001
    np.testing.assert_allclose(x, viscous_response(OscillatorParams(1, 0.4, 4, 1), t, "ic", x0=1), atol=1e-5)


def test_cli_modes_and_simulate():
    r = _cli("modes", "--diameter", "0.04", "--k", "1e4", "--c", "1000", "--alpha", "1",
             "--modes", "5", "--json")
    doc = json.loads(r.stdout)
    ref = complex_modes(Shaft(ShaftGeometry(), Bearing(1e4, 1000, 1)), 5)
    np.testing.assert_allclose([m["omega"] for m in doc["modes"]], ref.omega, rtol=1e-12)
    r = _cli("simulate", "--case", "3", "--json")
    w = np.array(json.loads(r.stdout)["w_end"])
    assert w.size == 1001 and w.min() > 0


@pytest.mark.parametrize("args,name", [(["poles", "--m", "-1"], "m"),
                                       (["poles", "--alpha", "1.5"], "alpha"),
                                       (["poles", "--c", "nan"], "c"),
                                       (["modes", "--elements", "0"], "elements")])
def test_cli_bad_input_names_the_argument(args, name):
    r = _cli(*args)
    assert r.returncode == 2
    assert name in r.stderr


def test_cli_response_to_a_sampled_force_matches_the_api(tmp_path):
    from fracdamp_ros.core.oscillator import response
    f = np.sin(np.arange(2001) * 1e-3 * 3.0)
    path = tmp_path / "force.txt"
    np.savetxt(path, f)
    r = _cli("response", "--alpha", "0.7", "--excitation", "force", "--force-file", str(path),
             "--dt", "1e-3", "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    x = np.array(doc["x"])
    assert doc["substeps"] == DEFAULT_SUBSTEPS
    ref = response(OscillatorParams(1, 1, 1, 0.7), "force", dt=1e-3, t_end=2.0, force=f,
                   substeps=DEFAULT_SUBSTEPS, history="soe")
    np.testing.assert_allclose(x, ref.x, rtol=1e-12, atol=1e-15)
    bad = _cli("response", "--excitation", "force")
    assert bad.returncode == 2 and "--force-file" in bad.stderr


def test_cli_three_bearings_modes_and_simulate_match_the_library():
    from fracdamp_ros.models.shaft import ShaftPlant
    three = [(0, Bearing(1e4, 50.0, 0.5)), (30, Bearing(2e4, 300.0, 0.8)), (60, Bearing(1e4, 50.0, 0.5))]
    args = [a for n, b in three for a in ("--bearing", f"{n}:{b.k!r}:{b.c!r}:{b.alpha!r}")]
    doc = json.loads(_cli("modes", *args, "--modes", "3", "--json").stdout)
    ref = complex_modes(Shaft(ShaftGeometry(), bearings=three), 3)
    np.testing.assert_allclose([m["omega"] for m in doc["modes"]], ref.omega, rtol=1e-12)
    sim = json.loads(_cli("simulate", *args, "--steps", "200", "--t-end", "0.2", "--json").stdout)
    p = ShaftPlant(ShaftGeometry(), dt=1e-3, substeps=DEFAULT_SUBSTEPS, bearings=three)
    p.seismic_start(3e-3)
    ref_w = p.advance(200).end_displacement
    # the CLI is another process: its BLAS may sum in another order (another
    # thread count), which moves a response by rounding of the propagator's
    # products, ~1e-7 relative where it crosses zero: so the tolerance is
    # absolute, 1e-8 of the response's peak, with 1e-9 relative beside it
    np.testing.assert_allclose(sim["w_end"][1:], ref_w, rtol=1e-9, atol=1e-8 * np.abs(ref_w).max())
    bad = _cli("modes", "--bearing", "0:1e4:50")
    assert bad.returncode == 2 and "NODE:K:C:ALPHA" in bad.stderr
