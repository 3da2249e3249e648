"""The models' registry and contract, and a model from another package
(``examples/twodof_model``, installed into a temporary directory as pip
installs any distribution) found by the node, run over DDS, recorded and
analysed with no change to fracdamp_ros."""
import ast
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from rosutil import ROOT, _env, recorded, running_node, spin_until, stamp

pytestmark = pytest.mark.xdist_group("models")     # the example installed once, on one worker
PKG = pathlib.Path(ROOT) / "fracdamp_ros"
EXAMPLE = pathlib.Path(ROOT) / "examples" / "twodof_model"


@pytest.fixture(scope="module")
def twodof(tmp_path_factory):
    """examples/twodof_model installed (pip, from its source, no network)
    into a directory of its own: the path to put on PYTHONPATH."""
    target = tmp_path_factory.mktemp("site")
    import wheel  # setuptools builds the distribution with it (requirements-test.txt)
    env = {**os.environ, "PYTHONPATH": os.path.dirname(os.path.dirname(wheel.__file__))}
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                        "--no-index", "--target", str(target), str(EXAMPLE)],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (target / "twodof_model").is_dir() and list(target.glob("twodof_model-*.dist-info"))
    return target


def _registry(*paths):
    """A registry of the built-ins as this process sees them, plus the
    entry points found on ``paths`` (a fresh one: MODELS is found once)."""
    from fracdamp_ros.models import BUILTIN, Registry
    sys.path[:0] = [str(p) for p in paths]
    try:
        reg = Registry(BUILTIN)
        list(reg)
    finally:
        del sys.path[:len(paths)]
    return reg


def test_the_built_in_models_keep_the_contract():
    """Each built-in model's default plant is a contract.Plant, describes
    itself with named fields, and steps through advance() as rule 2 says."""
    from fracdamp_ros.models import MODELS
    from fracdamp_ros.models.contract import Advance, Description, Plant
    from fracdamp_ros.params import build_plant, defaults, layout, plant_config
    assert {"shaft", "oscillator", "rotor"} <= set(MODELS)
    for name in ("shaft", "oscillator", "rotor"):
        values = {**defaults(**layout({"model": name})), "model": name}
        plant = build_plant(plant_config(values), name)
        assert isinstance(plant, Plant), name
        d = plant.describe()
        assert isinstance(d, Description) and d.name == name
        assert d.inputs and d.has_output("end_displacement"), name
        step = plant.advance(3, at=(3,))
        assert isinstance(step, Advance) and len(step.t) == 3 and np.isclose(step.t[-1], 3 * values["time_step"])
        np.testing.assert_array_equal(step.u_at[-1], plant.u)
        if d.has_modes:                       # rule 7: the modes of the plant now, lowest first
            res = plant.solve_modes(plant.modes_system(), 3)
            assert len(res.omega) == 3 and np.all(np.diff(res.omega) > 0) and res.omega[0] > 0, name


def test_an_unknown_model_is_refused_with_the_known_ones_named():
    from fracdamp_ros.params import defaults, validate_changes
    with pytest.raises(ValueError, match=r"model must be one of \('shaft', 'oscillator', 'rotor'.*got 'nope'"):
        validate_changes(defaults(), {"model": "nope"}, running=False)


def test_a_broken_plug_in_is_named_and_leaves_the_others(tmp_path):
    """A distribution whose entry point fails to import, and one that takes
    a built-in's name: both left out, each with its problem kept."""
    for dist, line in (("broken", "bad = no_such_module_here:SPEC"), ("thief", "rotor = json:loads")):
        info = tmp_path / f"{dist}-0.1.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
        (info / "entry_points.txt").write_text(f"[fracdamp_ros.models]\n{line}\n")
    reg = _registry(tmp_path)
    assert "bad" not in reg and "ModuleNotFoundError" in reg.problems["bad"]
    assert "already registered" in reg.problems["rotor"] and reg["rotor"].name == "rotor"
    with pytest.raises(ValueError, match="bad.*failed to load"):
        reg["bad"]


def test_the_plug_in_is_found_with_its_parameters(twodof):
    reg = _registry(twodof)
    assert reg["twodof"].name == "twodof" and not reg.problems
    from fracdamp_ros.models import MODELS
    assert "twodof" not in MODELS        # this process was not given it: nothing leaks


def _string_constants(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node


def test_no_model_name_outside_models():
    """Outside ``models/`` nothing branches on a model or names one (as
    ruff checks the style): a string constant equal to a model's name is
    allowed only as the ROS node's own name ("shaft", the interface's)."""
    from fracdamp_ros.models import BUILTIN
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG)
        if rel.parts[0] == "models":
            continue
        tree = ast.parse(path.read_text())
        node_names = {id(c.args[0]) for c in ast.walk(tree) if isinstance(c, ast.Call)
                      and isinstance(c.func, ast.Attribute) and c.func.attr == "__init__" and c.args}
        bad += [f"{rel}:{c.lineno}: {c.value!r}" for c in _string_constants(tree)
                if c.value in BUILTIN and id(c) not in node_names]
    assert not bad, "model names outside fracdamp_ros/models:\n" + "\n".join(bad)


@pytest.mark.ros
def test_a_model_from_another_package_runs_in_the_node(install, tmp_path, ros, twodof, monkeypatch):
    """``model:=twodof`` (the example's entry point, nothing of it in this
    package): in follow mode a force of 10 N on node_1 held from t = 0
    to 3 s; the recorded end displacement settles to F (1/k1 + 1/k2) and
    equals the example's plant stepped offline with the force the run
    recorded as acting; ``fracdamp analyze`` (on PATH) reads the run."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    sys.path.insert(0, str(twodof))
    try:
        from twodof_model import TwoDofPlant, config

        from fracdamp_ros.params import COMMON
    finally:
        sys.path.remove(str(twodof))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(twodof), os.environ.get("PYTHONPATH", "")]))
    ns = "/twodof"
    params = ["model:=twodof", "real_time_factor:=0.0", "sync.mode:=follow", "sync.inputs:=[force]",
              "run.duration:=3.0", "publish_rate:=100.0", "twodof.k1:=1000.0", "twodof.k2:=4000.0"]
    with running_node(install, tmp_path, ros, *params, ns=ns, shipped=False) as proc:
        pub = ros.create_publisher(WrenchStamped, f"{ns}/force",
                                   QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0, 30), "the plant has no force topic"
        for t in (0.0, 3.0):
            m = WrenchStamped()
            m.header.stamp, m.header.frame_id, m.wrench.force.y = stamp(t), "node_1", 10.0
            pub.publish(m)
        assert spin_until(ros, lambda: proc.poll() is not None, 120), "the run did not end at run.duration"
    mcap = next(tmp_path.glob("*.mcap"))
    ends = recorded(mcap, "end_displacement")
    t = np.array([m.log_time_ns for m in ends]) * 1e-9
    y = np.array([m.ros_msg.point.y for m in ends])
    assert t[-1] == pytest.approx(3.0) and len(ends) >= 300
    assert y[-1] == pytest.approx(10.0 * (1 / 1000.0 + 1 / 4000.0), rel=1e-3)
    acted = [r for m in recorded(mcap, "applied_inputs") for r in json.loads(m.ros_msg.data)
             if r["key"][0] == "force" and not r["superseded"]]
    assert acted and acted[0]["step"] == 0 and acted[0]["value"][0] == 10.0
    values = {**{k: p.default for k, p in COMMON.items()}, "twodof.m1": 1.0, "twodof.m2": 1.0,
              "twodof.k1": 1000.0, "twodof.k2": 4000.0, "twodof.c": 40.0, "twodof.alpha": 1.0}
    plant = TwoDofPlant(config(values))
    plant.set_force(1, 10.0)
    ref = plant.advance(3000).end_displacement[9::10]          # at each 100 Hz sample
    np.testing.assert_allclose(y[1:], ref[:len(y) - 1], rtol=0, atol=1e-9)
    out = tmp_path / "analysis"
    r = subprocess.run(["fracdamp", "analyze", str(mcap), "--out", str(out), "--json", "--quiet"],
                       env=_env(install), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)["runs"][0]
    assert summary["model"] == "twodof" and summary["duration_s"] == pytest.approx(3.0, abs=0.02)
