"""The node built from its tables: remapped topics recorded under their
resolved names and found by analyze; use_sim_time switched at run time; a
dump of the parameters loaded back; the private rclpy API it relies on."""
import json
import signal
import subprocess
import sys

import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped, WrenchStamped  # noqa: E402
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from rosutil import _env, _stop, _wait_up, call, recorded, running_node, spin_until, start_node  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("tables")]


def test_rclpy_private_api_is_still_there():
    from fracdamp_ros.ros import rclpy_private
    rclpy_private.check()             # raises naming what an rclpy release took away


def test_a_remapped_run_is_recorded_under_its_names_and_analysed(ros, install, tmp_path):
    proc = start_node(install, tmp_path, "end_displacement_rate:=1000.0", ns="/x",
                      remaps=("end_displacement:=w_end", "force:=cmd_force"))
    try:
        _wait_up(ros, "/x", proc)
        got = []
        ros.create_subscription(PointStamped, "/x/w_end", lambda m: got.append(m.point.y),
                                      QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE))
        pub = ros.create_publisher(WrenchStamped, "/x/cmd_force", 10)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and len(got) > 10, 30), "no match (hang?)"
        msg = WrenchStamped()
        msg.wrench.force.y = 50.0
        for _ in range(3):            # held: the last one wins
            pub.publish(msg)
        # (and more than 100 samples seen: the recording then has them whatever the machine's speed)
        assert spin_until(ros, lambda: any(abs(v) > 1e-7 for v in got) and len(got) > 100, 30), (
            "the force never acted (hang?)")
        names = dict(ros.get_topic_names_and_types())
        assert "/x/w_end" in names and "/x/cmd_force" in names and "/x/end_displacement" not in names
    finally:
        assert _stop(proc, signal.SIGINT) == 0
    mcap = next(tmp_path.glob("*.mcap"))
    from fracdamp_ros.analysis.reader import open_run
    run = open_run(str(mcap))
    assert run.params["channels"]["end_displacement"] == "/x/w_end"
    assert run.params["channels"]["force"] == "/x/cmd_force"
    assert "/x/end_displacement" not in run.topics and "/x/force" not in run.topics
    n_end = len(recorded(mcap, "w_end"))
    assert n_end > 100 and len(recorded(mcap, "cmd_force")) >= 1
    r = subprocess.run([str(install / "fracdamp_ros" / "bin" / "fracdamp"), "analyze", str(mcap), "--out",
                        str(tmp_path / "out"), "--json"], capture_output=True, text=True, timeout=300,
                       env=_env(install))
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    s = doc["runs"][0]
    assert s["samples"] == n_end and s["inputs_recorded"] >= 1


def _set(ros, name, params):
    req = SetParameters.Request()
    req.parameters = [p.to_parameter_msg() for p in params]
    return call(ros, SetParameters, f"{name}/set_parameters", req).results


def test_use_sim_time_at_run_time_follows_the_domain_clock(ros, install, tmp_path):
    clock = ros.create_publisher(Clock, "/clock", 10)
    stamps = []
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns="/simt"):
        sub = ros.create_subscription(PointStamped, "/simt/end_displacement",
                                      lambda m: stamps.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec),
                                      50)
        assert spin_until(ros, lambda: len(stamps) > 3, 30), "no samples (hang?)"
        assert stamps[-1] > 1e9                     # free real time: stamped in system time
        [res] = _set(ros, "/simt/shaft", [Parameter("use_sim_time", value=True)])
        assert res.successful, res.reason
        t_clock = 5000.0
        stamps.clear()
        deadline_ok = spin_until(ros, lambda: (clock.publish(_clock(t_clock)) or True) and len(stamps) > 0, 30)
        assert deadline_ok, "no sample after the switch (hang?)"
        for k in range(1, 41):                      # the domain's clock moves 0.4 s: so does the plant
            t_clock = 5000.0 + 0.01 * k
            clock.publish(_clock(t_clock))
            spin_until(ros, lambda: False, 0.02)
        assert spin_until(ros, lambda: stamps and stamps[-1] >= 5000.3, 30), f"plant at {stamps[-1:]} (hang?)"
        first = next(i for i, s in enumerate(stamps) if s < 1e9)      # (samples sent before the switch came first)
        assert all(4999.99 <= s <= 5000.41 for s in stamps[first:]), stamps[first:first + 5]
        assert stamps[first] == pytest.approx(5000.0, abs=0.011)       # re-anchored at the first clock it saw
        [res] = _set(ros, "/simt/shaft", [Parameter("use_sim_time", value=False)])
        assert res.successful, res.reason
        stamps.clear()
        assert spin_until(ros, lambda: len(stamps) > 3 and stamps[-1] > 1e9, 30), "not back on its own clock"
        ros.destroy_subscription(sub)


def _clock(t):
    from rosutil import stamp
    return Clock(clock=stamp(t))


def test_use_sim_time_is_refused_while_the_plant_publishes_clock(ros, install, tmp_path):
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", "real_time_factor:=0.0", ns="/own"):
        [res] = _set(ros, "/own/shaft", [Parameter("use_sim_time", value=True)])
        assert not res.successful and "publishes /clock itself" in res.reason


def test_a_dump_of_the_parameters_loads_back_without_unknown_ones(ros, install, tmp_path):
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns="/dump"):
        names = call(ros, ListParameters, "/dump/shaft/list_parameters").result.names
        req = GetParameters.Request()
        req.names = list(names)
        values = call(ros, GetParameters, "/dump/shaft/get_parameters", req).values
        assert "use_sim_time" in names and "bearing_left.k" in names
        req = SetParameters.Request()              # what `ros2 param load` of a dump sends
        from rcl_interfaces.msg import Parameter as ParameterMsg
        req.parameters = [ParameterMsg(name=n, value=v) for n, v in zip(names, values)]
        results = call(ros, SetParameters, "/dump/shaft/set_parameters", req).results
        refused = {n: r.reason for n, r in zip(names, results) if not r.successful}
        assert not [n for n, why in refused.items() if "unknown" in why.lower() or "not declared" in why.lower()]
        # what is refused is refused because it is read-only, and says so
        assert all("read-only" in why for why in refused.values()), refused
        assert "bearing_left.k" not in refused and "use_sim_time" not in refused
        assert len(refused) < len(names)


if __name__ == "__main__":
    sys.exit(pytest.main([__file__]))
