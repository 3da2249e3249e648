"""The plant inside a ROS system: the installed node in namespaces of one
domain, parameter files and integers, concurrent service calls, strict JSON,
signals, split recordings, several clocks, the launch file.  Every test talks
DDS to the installed node running as a separate process."""
import json
import math
import signal

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped, WrenchStamped  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from rosutil import Diag, call, running_node, spin_until, start_node  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from fracdamp_ros.core.eigen import complex_modes  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry  # noqa: E402

pytestmark = pytest.mark.ros
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def strict_json(text):
    """json.loads that refuses NaN and ±Infinity (not JSON)."""
    def refuse(name):
        raise ValueError(f"non-finite number {name} in a service answer")
    return json.loads(text, parse_constant=refuse)


def get_params(ros, ns, names):
    req = GetParameters.Request(names=list(names))
    return call(ros, GetParameters, f"{ns}/shaft/get_parameters", req).values


def set_param(ros, ns, name, value_msg):
    req = SetParameters.Request(parameters=[ParameterMsg(name=name, value=value_msg)])
    return call(ros, SetParameters, f"{ns}/shaft/set_parameters", req).results[0]


def installed(install, *parts):
    return install / "fracdamp_ros" / "share" / "fracdamp_ros" / "/".join(parts)


def test_installed_config_applies_in_a_namespace_and_unknown_keys_refuse(install, tmp_path, ros):
    # the installed oscillator config differs from the defaults in `model`
    other = tmp_path / "shared.yaml"
    other.write_text("/**/shaft:\n  ros__parameters:\n    oscillator:\n      k: 4\n"   # an integer
                     "/**/some_other_node:\n  ros__parameters:\n    not_for_the_plant: 1\n")
    with running_node(install, tmp_path, ros, ns="/cfg1",
                      params_files=[installed(install, "config", "oscillator.yaml"), other]):
        model, k = get_params(ros, "/cfg1", ["model", "oscillator.k"])
        assert model.string_value == "oscillator"
        assert k.type == ParameterType.PARAMETER_DOUBLE and k.double_value == 4.0
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**/shaft:\n  ros__parameters:\n    bearing_lft:\n      k: 1.0\n")
    proc = start_node(install, tmp_path, ns="/cfg2", params_files=[bad])
    assert proc.wait(timeout=60) == 2
    assert "bearing_lft.k" in (tmp_path / "node_cfg2.log").read_text()


def test_integers_for_doubles_frames_and_eigen_follows(install, tmp_path, ros):
    ns = "/ints"
    with running_node(install, tmp_path, ros, "bearing_right.c:=60", "mcap.enabled:=false", ns=ns):
        (c,) = get_params(ros, ns, ["bearing_right.c"])
        assert c.type == ParameterType.PARAMETER_DOUBLE and c.double_value == 60.0
        r = set_param(ros, ns, "bearing_left.k",
                      ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=5000))
        assert r.successful, r.reason
        (k,) = get_params(ros, ns, ["bearing_left.k"])
        assert k.type == ParameterType.PARAMETER_DOUBLE and k.double_value == 5000.0
        r = set_param(ros, ns, "bearing_left.k",
                      ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=-1))
        assert not r.successful and "bearing_left.k" in r.reason
        # the answer is for the parameters just set, not the ones before
        doc = strict_json(call(ros, Trigger, f"{ns}/compute_eigenmodes").message)
        ref = complex_modes(Shaft(ShaftGeometry(), Bearing(5000.0, 50.0, 1.0), Bearing(1e4, 60.0, 1.0)), 10)
        np.testing.assert_allclose([m["omega"] for m in doc["modes"]], ref.omega, rtol=1e-9)
        # the true poles beside the paper's ω_r, in the answer and on the latched topic
        np.testing.assert_allclose([complex(*m["pole"]) for m in doc["modes"]], [m.pole for m in ref.modes],
                                   rtol=1e-9)
        eig = []
        sub = ros.create_subscription(Float64MultiArray, f"{ns}/eigenmodes", eig.append, LATCHED)
        assert spin_until(ros, lambda: eig and len(eig[-1].data) == 10 * 10, 10)
        fields = eig[-1].layout.dim[1].label.split(":", 1)[1].split(",")
        rows = np.asarray(eig[-1].data).reshape(10, -1)
        np.testing.assert_allclose(rows[:, fields.index("pole_im")], [m.pole.imag for m in ref.modes], rtol=1e-9)
        assert np.all(rows[:, fields.index("pole_oscillatory")] == 1.0)
        ros.destroy_subscription(sub)
        # frame ids that only look like node_<digits>
        d = Diag(ros, f"{ns}/shaft")
        assert spin_until(ros, lambda: d.values)
        rejected0 = int(d.values["inputs_rejected"])
        pub = ros.create_publisher(WrenchStamped, f"{ns}/force", 10)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0)
        for frame in ("node_\u0663", "node_\uff15", "node_5\n"):
            m = WrenchStamped()
            m.header.frame_id = frame
            m.wrench.force.y = 10.0
            pub.publish(m)
        assert spin_until(ros, lambda: int(d.values["inputs_rejected"]) >= rejected0 + 3, 10)
        ros.destroy_publisher(pub)
        ros.destroy_subscription(d.sub)


def test_fifty_concurrent_requests_all_answered_in_strict_json(install, tmp_path, ros):
    ns = "/many"
    deep = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns=ns):
        clients = {name: ros.create_client(Trigger, f"{ns}/{name}", qos_profile=deep)
                   for name in ("compute_poles", "compute_eigenmodes")}
        for c in clients.values():
            assert c.wait_for_service(timeout_sec=20)
        # a bearing change first: the eigen requests must wait for its modes
        r = set_param(ros, ns, "bearing_left.alpha",
                      ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5))
        assert r.successful
        futures = [(name, clients[name].call_async(Trigger.Request()))
                   for _ in range(25) for name in clients]
        assert spin_until(ros, lambda: all(f.done() for _, f in futures), 60), \
            f"{sum(f.done() for _, f in futures)} of {len(futures)} answered"
        ref = complex_modes(Shaft(ShaftGeometry(), Bearing(1e4, 50.0, 0.5), Bearing(1e4, 50.0, 1.0)), 10)
        for name, f in futures:
            res = f.result()
            doc = strict_json(res.message)
            assert res.success, doc
            if name == "compute_eigenmodes":
                np.testing.assert_allclose([m["omega"] for m in doc["modes"]], ref.omega, rtol=1e-9)
            else:
                assert math.isfinite(doc["omega_d"])
        for c in clients.values():
            ros.destroy_client(c)


def test_free_free_shaft_answers_and_publishes_only_finite_numbers(install, tmp_path, ros):
    ns = "/free"
    zero = ("bearing_left.k:=0", "bearing_left.c:=0", "bearing_right.k:=0", "bearing_right.c:=0")
    eigen, modal = [], []
    with running_node(install, tmp_path, ros, *zero, "mcap.enabled:=false", ns=ns):
        s1 = ros.create_subscription(Float64MultiArray, f"{ns}/eigenmodes", eigen.append, LATCHED)
        s2 = ros.create_subscription(Float64MultiArray, f"{ns}/modal", modal.append, 10)
        res = call(ros, Trigger, f"{ns}/compute_eigenmodes")
        doc = strict_json(res.message)
        assert res.success
        assert [m["rigid_body"] for m in doc["modes"][:3]] == [True, True, False]
        assert doc["modes"][0]["omega"] == 0.0 and doc["modes"][1]["omega"] == 0.0
        # the first flexible mode of a free-free beam: (4.7300 / L)^2 sqrt(EI / rho A)
        g = ShaftGeometry()
        beta = 4.730040745
        w_ff = beta**2 * math.sqrt(g.youngs_modulus * g.inertia / (g.density * g.area)) / g.length**2
        assert doc["modes"][2]["omega"] == pytest.approx(w_ff, rel=1e-3)
        assert spin_until(ros, lambda: eigen and len(modal) > 3, 10)
        assert all(np.all(np.isfinite(m.data)) for m in eigen + modal)
        strict_json(call(ros, Trigger, f"{ns}/compute_poles").message)
        ros.destroy_subscription(s1)
        ros.destroy_subscription(s2)


def test_sighup_finishes_the_file(install, tmp_path, ros):
    from mcap.reader import make_reader
    with running_node(install, tmp_path, ros, ns="/hup", stop_signal=signal.SIGHUP):
        d = Diag(ros, "/hup/shaft")
        assert spin_until(ros, lambda: d.values and int(d.values["steps"]) > 1000, 15)
        ros.destroy_subscription(d.sub)
    (f,) = tmp_path.glob("*.mcap")
    with open(f, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics.message_count > 100


def test_split_recording_pieces_stand_alone_and_read_as_one_run(install, tmp_path, ros):
    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader

    from fracdamp_ros.analysis.reader import open_run
    with running_node(install, tmp_path, ros, "mcap.max_duration:=1.0", ns="/split"):
        d = Diag(ros, "/split/shaft")
        assert spin_until(ros, lambda: d.values and float(d.values["sim_time_s"]) > 3.6, 20)
        assert "MCAP" not in d.message, d.message           # recording normally (late ticks may WARN)
        ros.destroy_subscription(d.sub)
    pieces = sorted(tmp_path.glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    assert len(pieces) >= 4
    ids, total = set(), 0
    for i, p in enumerate(pieces):
        with open(p, "rb") as fh:
            r = make_reader(fh)
            meta = {m.name: dict(m.metadata) for m in r.iter_metadata()}["fracdamp_run"]
            summary = r.get_summary()
        assert meta["piece"] == str(i) and meta["format_version"] == "2"
        ids.add(meta["run_id"])
        topics = {c.topic for c in summary.channels.values()}
        # latched channels repeated in every piece: each piece stands alone
        assert {"/split/eigenmodes", "/split/poles", "/split/end_displacement"} <= topics
        n = sum(1 for _ in read_ros2_messages(str(p)))
        assert n == summary.statistics.message_count
        total += n
        with AnyReader([p]) as ar:
            assert sum(1 for _ in ar.messages()) == n
        # piece i: the run's [i, i + 1) s (piece 0 also what was logged before t = 0: the modes)
        ends = [m.log_time_ns for m in read_ros2_messages(str(p)) if m.channel.topic == "/split/end_displacement"]
        if i == 0:
            t0 = ends[0]
        assert t0 + i * 10**9 <= ends[0] and ends[-1] < t0 + (i + 1) * 10**9, (i, ends[0] - t0, ends[-1] - t0)
        assert i == len(pieces) - 1 or len(ends) == 100        # every 10 ms sample of its second
    assert len(ids) == 1
    run = open_run(str(pieces[1]))
    assert run.paths == [str(p) for p in pieces]
    ends = [t for _n, t, _m in run.messages(["end_displacement"])]
    assert np.all(np.diff(ends) > 0) and ends[-1] - ends[0] > 3.5
    eig = [m for _n, _t, m in run.messages(["eigenmodes"])]
    assert len(eig) == 1                         # the repeats are not new messages
    all_topics = {t for p in pieces for t in run.topics}
    assert "/split/markers" in all_topics and "/split/poles" in all_topics


def test_two_plants_one_domain_and_one_clock(install, tmp_path, ros):
    names, back = set(), [0]
    last = [None]

    def on_clock(m):
        t = m.clock.sec + 1e-9 * m.clock.nanosec
        if last[0] is not None and t < last[0]:
            back[0] += 1
        last[0] = t

    def on_diag(m):
        names.update(s.name for s in m.status)
    s1 = ros.create_subscription(Clock, "/clock", on_clock, 100)
    s2 = ros.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    a = tmp_path / "a"
    b = tmp_path / "b"
    a.mkdir(), b.mkdir()
    with running_node(install, a, ros, "real_time_factor:=0.0", "mcap.enabled:=false", ns="/simA"), \
            running_node(install, b, ros, "real_time_factor:=0.0", "clock.publish:=false",
                         "mcap.enabled:=false", ns="/simB"):
        assert spin_until(ros, lambda: {"fracdamp_ros/simA/shaft", "fracdamp_ros/simB/shaft"} <= names, 15), names
        assert spin_until(ros, lambda: last[0] is not None and last[0] > 5.0, 20)
    assert back[0] == 0
    ros.destroy_subscription(s1)
    ros.destroy_subscription(s2)


def test_use_sim_time_without_clock_reports_then_follows_an_external_clock(install, tmp_path, ros):
    ns = "/follow"
    stamps = []
    with running_node(install, tmp_path, ros, "use_sim_time:=true", "clock.publish:=false",
                      "mcap.enabled:=false", ns=ns):
        d = Diag(ros, f"{ns}/shaft")
        assert spin_until(ros, lambda: d.values, 10), "no /diagnostics without a /clock"
        assert float(d.values["sim_time_s"]) == 0.0
        sub = ros.create_subscription(PointStamped, f"{ns}/end_displacement",
                                      lambda m: stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec), 100)
        pub = ros.create_publisher(Clock, "/clock", 10)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0)
        t = 100.0
        for _ in range(20):                          # 0.25 s of clock per 50 ms
            t += 0.25
            sec = int(t)
            pub.publish(Clock(clock=rclpy.time.Time(seconds=sec, nanoseconds=int((t - sec) * 1e9)).to_msg()))
            spin_until(ros, lambda: False, 0.05)
        assert spin_until(ros, lambda: stamps and stamps[-1] >= t - 0.011, 10), stamps[-3:]
        assert 100.0 < stamps[0] and stamps[-1] <= t + 1e-9
        spin_until(ros, lambda: False, 1.2)          # the clock stands still: so does the plant
        assert stamps[-1] <= t + 1e-9
        assert float(d.values["stamp_time_s"]) == pytest.approx(t, abs=0.011)
        ros.destroy_subscription(sub)
        ros.destroy_subscription(d.sub)
        ros.destroy_publisher(pub)


def test_launch_file_installed_and_loads(install):
    path = installed(install, "launch", "plant.launch.py")
    compile(path.read_text(), str(path), "exec")
    pytest.importorskip("launch", reason="the ROS launch package is not on PyPI")
    pytest.importorskip("launch_ros")
    from launch.launch_description_sources import PythonLaunchDescriptionSource

    from launch import LaunchContext
    desc = PythonLaunchDescriptionSource(str(path)).get_launch_description(LaunchContext())
    assert {a.name for a in desc.get_launch_arguments()} == {"namespace", "model", "params_file", "use_sim_time",
                                                            "log_level", "count"}
