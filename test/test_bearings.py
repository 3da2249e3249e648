"""Bearings by position, any number, from a parameter file: three bearings
placed by position (one snapped to its node), driven through
base_excitation_joints and identified from an excite run — the installed
plant over DDS, in follow mode, against the library."""
import json
import subprocess

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped, Vector3Stamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosutil import _env, recorded, running_node, spin_until, stamp  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from fracdamp_ros.core.newmark import DEFAULT_SUBSTEPS  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("bearings")]
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
THREE = {"a": (0.0, (2e4, 300.0, 0.6)), "mid": (0.43, (5e3, 100.0, 0.8)), "b": (-1.0, (2e4, 300.0, 0.6))}


def _readme_file(tmp_path):
    """The README's three-bearing parameter file, as the README shows it."""
    import re

    from conftest import ROOT
    text = open(f"{ROOT}/README.md").read()
    block = next(b for b in re.findall(r"```yaml\n(.*?)```", text, flags=re.S) if "bearings: [a, mid, b]" in b)
    f = tmp_path / "readme_three.yaml"
    f.write_text(block)
    return f


def _params_file(tmp_path, bearings):
    lines = ["/**/shaft:", "  ros__parameters:", f"    bearings: [{', '.join(bearings)}]"]
    for name, (pos, (k, c, a)) in bearings.items():
        lines.append(f"    bearing_{name}: {{position: {pos}, k: {k}, c: {c}, alpha: {a}}}")
    f = tmp_path / "three.yaml"
    f.write_text("\n".join(lines) + "\n")
    return f


def test_three_bearings_by_position_driven_through_base_excitation_joints(install, tmp_path, ros):
    """The README's parameter file; 0.2 s: the base under `mid` a 30 Hz
    sine from step 0, under `a` a step from step 100 (mid's kept).  The recording equals the library's
    shaft on the same three bearings (mid snapped from 0.43 m to node 26),
    and bearing_forces carries three values labelled a, mid, b."""
    ns, n = "/three", 200
    y_mid = 1e-4 * np.sin(2 * np.pi * 30 * np.arange(n) * 1e-3)
    with running_node(install, tmp_path, ros, "sync.mode:=follow", "sync.inputs:=[base_excitation_joints]",
                      "end_displacement_rate:=1000.0", "real_time_factor:=0.0", "run.duration:=0.2", ns=ns,
                      params_files=[_readme_file(tmp_path)], shipped=False) as proc:
        ends = []
        ros.create_subscription(PointStamped, f"{ns}/end_displacement", lambda m: ends.append(m), RELIABLE)
        pub = ros.create_publisher(JointState, f"{ns}/base_excitation_joints", RELIABLE)
        two = ros.create_publisher(Vector3Stamped, f"{ns}/base_excitation_stamped", RELIABLE)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and two.get_subscription_count() > 0
                          and ends, 30), "no match (hang?)"
        two.publish(Vector3Stamped())        # two bearings' worth for three: refused, counted
        for k in range(n + 1):
            m = JointState()
            m.header.stamp = stamp(k * 1e-3)
            m.name, m.position = (["mid", "a"], [y_mid[k], 5e-5]) if 100 <= k < n else (["mid"], [y_mid[k % n]])
            pub.publish(m)
        assert spin_until(ros, lambda: proc.poll() is not None, 120), "the plant did not reach run.duration (hang?)"
    log = next(tmp_path.glob("node*.log")).read_text()
    assert "bearing mid: position 0.43 m snapped to node 26" in log
    mcap = next(tmp_path.glob("*.mcap"))
    forces = recorded(mcap, "bearing_forces")
    assert forces[0].ros_msg.layout.dim[0].label == "bearing:a,mid,b" and len(forces[0].ros_msg.data) == 3
    bearings = [(0, Bearing(*THREE["a"][1])), (26, Bearing(*THREE["mid"][1])), (60, Bearing(*THREE["b"][1]))]
    plant = ShaftPlant(ShaftGeometry(), dt=1e-3, substeps=DEFAULT_SUBSTEPS, bearings=bearings)
    ref = [plant.end_displacement]
    for k in range(n):
        plant.set_base(5e-5 if k >= 100 else 0.0, y_mid[k], 0.0)
        ref.append(plant.advance(1).end_displacement[-1])
    got = np.array([m.ros_msg.point.y for m in recorded(mcap, "end_displacement")])
    assert got.size == n + 1
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * np.max(np.abs(ref)))
    from mcap_ros2.reader import read_ros2_messages
    last = {}                             # the final /diagnostics, published as the plant stops
    for m in read_ros2_messages(str(mcap), topics=["/diagnostics"]):
        for st in m.ros_msg.status:
            if st.hardware_id == f"{ns}/shaft":
                last = {kv.key: kv.value for kv in st.values}
    assert last["inputs_rejected"] == "1"
    assert "use base_excitation_joints" in log


def test_three_bearings_identified_as_one_set_from_an_excite_base_run(install, tmp_path, ros):
    """excite target:=base with bearings:=a,mid,b (base_excitation_joints,
    every bearing moved alike) drives a follow plant on three equal
    bearings; identify --symmetric recovers their k, c, α."""
    ns, truth = "/three_id", (2e4, 300.0, 0.5)
    same = {name: (pos, truth) for name, (pos, _b) in THREE.items()}
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "excite"
    with running_node(install, tmp_path, ros, "sync.mode:=follow", "sync.inputs:=[base_excitation_joints]",
                      "end_displacement_rate:=1000.0", "real_time_factor:=0.0", "run.duration:=2.5", ns=ns,
                      params_files=[_params_file(tmp_path, same)], shipped=False) as proc:
        ex = subprocess.run([str(exe), "--ros-args", "-r", f"__ns:={ns}", "-p", "use_sim_time:=true",
                             "-p", "signal:=chirp", "-p", "target:=base", "-p", "bearings:=a,mid,b",
                             "-p", "amplitude:=1e-4", "-p", "f0:=1.0", "-p", "f1:=200.0", "-p", "duration:=2.0",
                             "-p", "settle:=0.5", "-p", "lead:=0.2"],
                            env=_env(install), capture_output=True, text=True, timeout=600)
        assert ex.returncode == 0, ex.stderr
        proc.wait(timeout=600)
    mcap = next(tmp_path.glob("*.mcap"))
    r = subprocess.run(["fracdamp", "identify", str(mcap), "--symmetric", "--json", "--out", str(tmp_path)],
                       capture_output=True, text=True, env=_env(install), timeout=600)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert set(res["bearings"]) == {"a", "mid", "b"}
    for q, v in zip(("k", "c", "alpha"), truth):
        assert res["bearings"]["mid"][q] == pytest.approx(v, rel=1e-3)
