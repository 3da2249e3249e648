"""The installed plant as a separate process, talking DDS to this one."""
import json
import os
import signal
import subprocess

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped, WrenchStamped  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from rosutil import Diag, _env, call, running_node, spin_until, step_response  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from fracdamp_ros.core.eigen import complex_modes  # noqa: E402
from fracdamp_ros.core.newmark import DEFAULT_SUBSTEPS  # noqa: E402
from fracdamp_ros.core.oscillator import OscillatorParams, poles  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("node")]   # one worker: one module plant


def test_installed_layout(install):
    pkg = install / "fracdamp_ros"
    for exe in ("shaft_node", "shaft_lifecycle_node", "fracdamp", "excite"):
        assert os.access(pkg / "lib" / "fracdamp_ros" / exe, os.X_OK)
    assert (pkg / "share" / "ament_index" / "resource_index" / "packages" / "fracdamp_ros").exists()
    assert (pkg / "share" / "fracdamp_ros" / "package.xml").exists()
    assert (pkg / "share" / "fracdamp_ros" / "config" / "shaft.yaml").exists()
    r = subprocess.run([str(pkg / "lib" / "fracdamp_ros" / "fracdamp"), "poles", "--json"],
                       capture_output=True, text=True, timeout=60, env=_env(install))
    assert json.loads(r.stdout)["omega_d"] == poles(OscillatorParams(1, 1, 1, 0.5)).omega_d


@pytest.fixture(scope="module")
def plant(install, tmp_path_factory, ros):
    d = tmp_path_factory.mktemp("run")
    with running_node(install, d, ros, "end_displacement_rate:=1000.0", ns="/rig") as proc:
        yield proc, d          # test_sigterm_… stops it itself; running_node then finds it stopped


def test_node_on_graph_and_force_pulse_matches_offline(ros, plant):
    got = step_response(ros, "/rig", "node_60", 20.0, 400)
    off = ShaftPlant(ShaftGeometry(), Bearing(1e4, 50, 1.0), dt=1e-3, substeps=DEFAULT_SUBSTEPS)
    off.set_force(60, 20.0)
    ref = off.advance(400).end_displacement
    assert len(got) > 300
    for j, v in got:
        assert v == pytest.approx(ref[j], rel=1e-9, abs=1e-15)


def test_services_answer_with_library_numbers(ros, plant):
    r = call(ros, Trigger, "/rig/compute_poles")
    doc = json.loads(r.message)
    assert r.success and doc["omega_d"] == pytest.approx(poles(OscillatorParams(1, 1, 1, 0.5)).omega_d, rel=1e-14)
    r = call(ros, Trigger, "/rig/compute_eigenmodes")
    doc = json.loads(r.message)
    ref = complex_modes(Shaft(ShaftGeometry(), Bearing(1e4, 50, 1.0)), 10)
    np.testing.assert_allclose([m["omega"] for m in doc["modes"]], ref.omega, rtol=1e-9)
    assert len(doc["modes"][0]["w_real"]) == 61
    ends = []
    sub = ros.create_subscription(PointStamped, "/rig/end_displacement", lambda m: ends.append(m.point.y), 100)
    r = call(ros, Trigger, "/rig/set_initial_deflection")
    assert r.success and json.loads(r.message)["w0"][-1] == pytest.approx(3e-3)
    assert spin_until(ros, lambda: any(abs(e - 3e-3) < 2e-4 for e in ends), 10)
    r = call(ros, Trigger, "/rig/reset")
    assert r.success
    ros.destroy_subscription(sub)


def _set(ros, **kv):
    req = SetParameters.Request()
    req.parameters = [Parameter(k.replace("__", "."), value=v).to_parameter_msg() for k, v in kv.items()]
    return call(ros, SetParameters, "/rig/shaft/set_parameters", req).results


def test_parameter_change_takes_effect_and_bad_one_is_rejected(ros, plant):
    eig = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    sub = ros.create_subscription(Float64MultiArray, "/rig/eigenmodes", lambda m: eig.append(m), qos)
    assert spin_until(ros, lambda: len(eig) >= 1)       # latched: arrives on subscription
    res = _set(ros, bearing_left__c=800.0, bearing_left__alpha=0.6)
    assert all(r.successful for r in res)
    ref = complex_modes(Shaft(ShaftGeometry(), Bearing(1e4, 800, 0.6), Bearing(1e4, 50, 1.0)), 10)
    assert spin_until(ros, lambda: abs(eig[-1].data[0] - ref.omega[0]) < 1e-6 * ref.omega[0], 10)
    bad = _set(ros, bearing_left__alpha=1.5)[0]
    assert not bad.successful and bad.reason
    ro = _set(ros, shaft__elements=10)[0]
    assert not ro.successful and "read-only" in ro.reason.lower() or "read only" in ro.reason.lower()
    r = json.loads(call(ros, Trigger, "/rig/compute_eigenmodes").message)
    assert r["modes"][0]["omega"] == pytest.approx(ref.omega[0], rel=1e-9)   # unchanged by the bad one
    ros.destroy_subscription(sub)
    _set(ros, bearing_left__c=50.0, bearing_left__alpha=1.0)


def test_malformed_inputs_rejected_and_plant_keeps_running(ros, plant):
    d = Diag(ros, "/rig/shaft")
    fpub = ros.create_publisher(WrenchStamped, "/rig/force", 10)
    bpub = ros.create_publisher(Float64MultiArray, "/rig/base_excitation", 10)
    assert spin_until(ros, lambda: fpub.get_subscription_count() > 0 and bpub.get_subscription_count() > 0)
    assert spin_until(ros, lambda: d.values)
    before = int(d.values["inputs_rejected"])
    steps_before = int(d.values["steps"])
    m = WrenchStamped()
    m.wrench.force.y = float("nan")
    fpub.publish(m)
    m2 = WrenchStamped()
    m2.header.frame_id = "node_999"
    m2.wrench.force.y = 1.0
    fpub.publish(m2)
    bpub.publish(Float64MultiArray(data=[0.0, 0.0, 0.0]))
    # bytes that are not a WrenchStamped (a String's CDR) and a cut-short one:
    # the plant reads its inputs from the bytes, and refuses these
    fpub.publish(serialize_message(String(data="not a wrench")))
    fpub.publish(serialize_message(m2)[:-12])
    assert spin_until(ros, lambda: int(d.values["inputs_rejected"]) >= before + 5, 10)
    assert spin_until(ros, lambda: int(d.values["steps"]) > steps_before + 500, 10)
    for x in (fpub, bpub):
        ros.destroy_publisher(x)
    ros.destroy_subscription(d.sub)


def test_sigterm_finishes_the_mcap_file(ros, plant):
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_typestore
    proc, d = plant
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=20) == 0
    files = list(d.glob("*.mcap"))
    assert len(files) == 1
    ts = get_typestore(Stores.ROS2_JAZZY)
    with open(files[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 1000
        topics = {c.topic for c in summary.channels.values()}
        assert {"/rig/end_displacement", "/rig/force", "/rig/shaft_state", "/diagnostics",
                "/rig/eigenmodes", "/parameter_events"} <= topics
        events = []
        for schema, channel, message in reader.iter_messages():
            m = ts.deserialize_cdr(message.data, schema.name)
            if channel.topic == "/parameter_events":
                events.append(m)
    assert events and all(e.node == "/rig/shaft" for e in events), [e.node for e in events]   # the full name


def test_sim_time_mode_publishes_its_own_clock(install, tmp_path, ros):
    with running_node(install, tmp_path, ros,
                      "real_time_factor:=0.0", "mcap.enabled:=false", ns="/fast", stop_signal=signal.SIGINT):
        clocks = []
        sub = ros.create_subscription(Clock, "/clock",
                                      lambda m: clocks.append(m.clock.sec + 1e-9 * m.clock.nanosec), 10)
        assert spin_until(ros, lambda: len(clocks) > 0, 30)
        c0 = clocks[-1]
        # its own clock runs (how fast is a figure: bench/bench_node.py) and never goes back
        assert spin_until(ros, lambda: clocks[-1] > c0 + 1.0, 60), "the plant's /clock stopped (hang?)"
        assert all(b >= a for a, b in zip(clocks, clocks[1:]))
        ros.destroy_subscription(sub)


def test_sim_time_run_records_every_tick_in_log_time_order(install, tmp_path, ros):
    """Sim-time mode advances several publish ticks per call: each tick's
    state still goes out (equal to the library's at that time), and the
    file is written in log-time order across channels."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with running_node(install, tmp_path, ros, "real_time_factor:=0.0", "run.duration:=2.0",
                      "seismic.start_on_launch:=true", ns="/order", stop_signal=signal.SIGINT) as proc:
        proc.wait(timeout=60)                   # run.duration: it stops by itself
    path = next(tmp_path.glob("*.mcap"))
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        rows = [(ch.topic, msg.log_time, ros_msg)
                for _s, ch, msg, ros_msg in r.iter_decoded_messages(log_time_order=False)]
    times = [t for _topic, t, _m in rows]
    assert all(a <= b for a, b in zip(times, times[1:])), "file not in log-time order"
    states = {round(t * 1e-6): m for topic, t, m in rows if topic == "/order/shaft_state"}
    assert sorted(states) == list(range(0, 2001, 10))          # t = 0 and every 10 ms tick to 2 s
    plant = ShaftPlant(ShaftGeometry(), dt=1e-3, substeps=DEFAULT_SUBSTEPS)
    plant.seismic_start(3e-3)
    done = 0
    for ms in (10, 370, 1230, 2000):
        plant.advance(ms - done)
        done = ms
        np.testing.assert_allclose(states[ms].position, plant.u, rtol=0, atol=1e-12)
        # other block products than the library's one call: velocities agree to round-off of T^m
        np.testing.assert_allclose(states[ms].velocity, plant.v, rtol=0, atol=1e-6 * np.max(np.abs(plant.v)))


def test_unknown_parameter_in_file_refuses_to_start(install, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("shaft:\n  ros__parameters:\n    bearing_left:\n      stiffnes: 1.0\n")
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "shaft_node"
    r = subprocess.run([str(exe), "--ros-args", "--params-file", str(bad), "-p", "mcap.enabled:=false"],
                       env=_env(install), capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert "bearing_left.stiffnes" in r.stderr


def test_modal_markers_and_state_topics(ros, install, tmp_path):
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns="/topics"):
        got = {}
        subs = [ros.create_subscription(Float64MultiArray, "/topics/modal", lambda m: got.__setitem__("modal", m), 10),
                ros.create_subscription(MarkerArray, "/topics/markers", lambda m: got.__setitem__("markers", m), 10),
                ros.create_subscription(JointState, "/topics/shaft_state", lambda m: got.__setitem__("state", m), 10),
                ros.create_subscription(Float64MultiArray, "/topics/bearing_forces",
                                        lambda m: got.__setitem__("forces", m), 10)]
        assert spin_until(ros, lambda: len(got) == 4, 20), sorted(got)
        modal = got["modal"]
        assert modal.layout.dim[0].label == "mode" and modal.layout.dim[0].size == 10
        assert modal.layout.dim[1].label.startswith("quantity:omega,loss_factor,q,q_dot,energy")
        rows = np.asarray(modal.data).reshape(10, 5)
        ref = complex_modes(Shaft(ShaftGeometry(), Bearing(1e4, 50, 1.0)), 10)
        np.testing.assert_allclose(rows[:, 0], ref.omega, rtol=1e-9)
        line = got["markers"].markers[0]
        assert len(line.points) == 61 and line.header.frame_id == "shaft"
        st = got["state"]
        assert st.name[:2] == ["w_0", "theta_0"] and len(st.position) == 122 == len(st.velocity)
        assert len(got["forces"].data) == 2
        for s in subs:
            ros.destroy_subscription(s)


def test_oscillator_model_as_the_plant(ros, install, tmp_path):
    from fracdamp_ros.models.oscillator import OscillatorPlant
    with running_node(install, tmp_path, ros, "model:=oscillator", "oscillator.alpha:=0.6",
                      "end_displacement_rate:=1000.0", "mcap.enabled:=false", ns="/osc"):
        got = step_response(ros, "/osc", "node_0", 2.0, 300)
        off = OscillatorPlant(1.0, 1.0, 1.0, 0.6, dt=1e-3, substeps=DEFAULT_SUBSTEPS)
        off.set_force(0, 2.0)
        ref = off.advance(300).end_displacement
        assert len(got) > 250
        for j, v in got:
            assert v == pytest.approx(ref[j], rel=1e-9, abs=1e-15)
        r = json.loads(call(ros, Trigger, "/osc/compute_eigenmodes").message)
        assert "error" in r                       # a 1-DOF plant has poles, not shaft modes
