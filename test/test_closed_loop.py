"""A controller in the loop: lockstep over DDS against the library's offline
closed loop, stamped inputs acting at their stamps, and a 1 kHz command
stream with nothing lost.  Plant and controller are separate processes."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import Vector3Stamped, WrenchStamped  # noqa: E402
from rosutil import ROOT, Diag, _env, running_node, spin_until  # noqa: E402

from fracdamp_ros.core.newmark import DEFAULT_SUBSTEPS  # noqa: E402
from fracdamp_ros.core.plant import closed_loop
from fracdamp_ros.core.shaft import Bearing, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402

pytestmark = pytest.mark.ros
EXAMPLE = os.path.join(ROOT, "examples", "velocity_feedback.py")
sys.path.insert(0, os.path.join(ROOT, "examples"))


def _recorded(directory, topic):
    from mcap_ros2.reader import read_ros2_messages
    (f,) = directory.glob("*.mcap")
    return [m for m in read_ros2_messages(str(f)) if m.channel.topic.endswith("/" + topic)]


def _lockstep_run(install, tmp_path, ros, tag):
    d = tmp_path / tag
    d.mkdir()
    ns = f"/lock{tag}"
    with running_node(install, d, ros, "sync.mode:=lockstep", "end_displacement_rate:=1000.0",
                      "real_time_factor:=0.0", "seismic.start_on_launch:=true", "run.duration:=0.3",
                      ns=ns) as proc:
        ctrl = subprocess.Popen([sys.executable, EXAMPLE, "--ros-args", "-r", f"__ns:={ns}", "-p", "gain:=20.0",
                                 "-p", "node:=60", "-p", "period:=0.001"], env=_env(install),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            proc.wait(timeout=120)                 # the plant stops itself at run.duration
        finally:
            ctrl.terminate()
            ctrl.wait(timeout=20)
    return np.array([m.ros_msg.point.y for m in _recorded(d, "end_displacement")])


def test_lockstep_closed_loop_equals_the_offline_loop_and_repeats(install, tmp_path, ros):
    from velocity_feedback import velocity_feedback_law
    runs = [_lockstep_run(install, tmp_path, ros, tag) for tag in ("a", "b")]
    plant = ShaftPlant(ShaftGeometry(), Bearing(1e4, 50.0, 1.0), dt=1e-3, substeps=DEFAULT_SUBSTEPS)
    plant.seismic_start(3e-3)
    _t, ref = closed_loop(plant, velocity_feedback_law(20.0, 60, 1e-3), 300)
    open_loop = ShaftPlant(ShaftGeometry(), Bearing(1e4, 50.0, 1.0), dt=1e-3, substeps=DEFAULT_SUBSTEPS)
    open_loop.seismic_start(3e-3)
    free = open_loop.advance(300).end_displacement
    assert runs[0].size == 301
    np.testing.assert_allclose(runs[0], ref, rtol=0, atol=1e-9 * 3e-3)
    assert np.max(np.abs(ref[1:] - free)) > 1e-5        # the feedback did act
    assert np.array_equal(runs[0], runs[1])             # bit for bit, run after run


def test_stamped_future_inputs_act_at_their_stamp(install, tmp_path, ros):
    """A force stamped 0.4 s and a base motion stamped 0.8 s ahead act from
    exactly those steps.  In follow mode (the plant runs up to the stamps
    both topics have covered), so that it holds on any machine; in free real
    time they would act there too unless the machine made them late."""
    from rosutil import stamp
    ns = "/stamped"
    with running_node(install, tmp_path, ros, "end_displacement_rate:=1000.0", "sync.mode:=follow",
                      "real_time_factor:=0.0", "sync.inputs:=[force, base_excitation_stamped]",
                      "run.duration:=1.2", ns=ns) as proc:
        fpub = ros.create_publisher(WrenchStamped, f"{ns}/force", 10)
        bpub = ros.create_publisher(Vector3Stamped, f"{ns}/base_excitation_stamped", 10)
        assert spin_until(ros, lambda: fpub.get_subscription_count() and bpub.get_subscription_count(), 30)
        for t_f, t_b in ((0.4, 0.8), (1.2, 1.2)):         # the second pair: the same values, covering to 1.2 s
            f = WrenchStamped()
            f.header.stamp = stamp(t_f)
            f.header.frame_id = "node_30"
            f.wrench.force.y = 50.0
            b = Vector3Stamped()
            b.header.stamp = stamp(t_b)
            b.vector.x, b.vector.y = 1e-3, 0.0
            fpub.publish(f)
            bpub.publish(b)
        proc.wait(timeout=120)                             # it stops at run.duration
        ros.destroy_publisher(fpub)
        ros.destroy_publisher(bpub)
    applied = [rec for m in _recorded(tmp_path, "applied_inputs") for rec in json.loads(m.ros_msg.data)]
    ends = [(m.log_time_ns, m.ros_msg.point.y) for m in _recorded(tmp_path, "end_displacement")]
    assert [(r["topic"], r["step"], r["late"]) for r in applied] == [
        ("force", 400, False), ("base_excitation_stamped", 800, False)]
    assert applied[0]["stamp"] == pytest.approx(0.4, abs=1e-9)
    before = [w for t, w in ends if t <= 400_000_000]
    after = [w for t, w in ends if t > 400_000_000]
    assert all(w == 0.0 for w in before) and after[0] != 0.0   # nothing before its step, a response at once


FLOOD = r"""
import sys, time, rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
rclpy.init()
n = rclpy.create_node("commander")
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
pub = n.create_publisher(WrenchStamped, sys.argv[1], qos)
end = time.monotonic() + 20
while pub.get_subscription_count() == 0 and time.monotonic() < end:
    rclpy.spin_once(n, timeout_sec=0.05)
time.sleep(1.0)
t0 = time.monotonic(); k = 0
m = WrenchStamped(); m.header.frame_id = "node_60"
while time.monotonic() - t0 < float(sys.argv[2]):
    k += 1
    m.wrench.force.y = float(k % 50)
    pub.publish(m)
    while time.monotonic() < t0 + k / 1000.0:
        time.sleep(0.0002)
time.sleep(2.0)          # let the reliable writer deliver the last ones
print(k)
"""


def test_a_1khz_command_stream_loses_nothing(install, tmp_path, ros):
    ns = "/cmd"
    with running_node(install, tmp_path, ros, "end_displacement_rate:=1000.0", "mcap.enabled:=false", ns=ns):
        d = Diag(ros, f"{ns}/shaft")
        assert spin_until(ros, lambda: d.values)
        base = int(d.values["inputs_applied"]) + int(d.values["inputs_superseded"])
        fl = subprocess.Popen([sys.executable, "-c", FLOOD, f"{ns}/force", "3.0"], stdout=subprocess.PIPE,
                              text=True, env=_env(install))
        while fl.poll() is None:
            rclpy.spin_once(ros, timeout_sec=0.05)
        sent = int(fl.stdout.read().strip().splitlines()[-1])
        assert sent > 0
        got = lambda: int(d.values["inputs_applied"]) + int(d.values["inputs_superseded"]) - base  # noqa: E731
        assert spin_until(ros, lambda: got() >= sent, 60), (
            got(), sent, {k: d.values[k] for k in ("inputs_received", "inputs_applied", "inputs_superseded",
                                                     "inputs_rejected", "late_inputs")})
        assert got() == sent and int(d.values["inputs_rejected"]) == 0
        ros.destroy_subscription(d.sub)


def test_excite_refuses_bad_parameters_with_a_message(install):
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "excite"
    cases = (("amplitude:=abc", "amplitude"), ("signal:=bogus", "signal"), ("rate:=-5.0", "rate"),
             ("node:=1.5", "node"))
    procs = [subprocess.Popen([str(exe), "--ros-args", "-p", bad], env=_env(install), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for bad, _word in cases]   # side by side
    for (bad, word), p in zip(cases, procs):
        _out, err = p.communicate(timeout=120)
        assert p.returncode == 2 and word in err and "Traceback" not in err, (bad, err)


def test_excite_publishes_the_requested_signal_at_its_stamps(install, tmp_path, ros):
    from fracdamp_ros.signals import samples
    ns = "/exc"
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "excite"
    with running_node(install, tmp_path, ros, ns=ns):
        r = subprocess.run([str(exe), "--ros-args", "-r", f"__ns:={ns}", "-p", "signal:=chirp", "-p", "node:=30",
                            "-p", "amplitude:=20.0", "-p", "f0:=2.0", "-p", "f1:=50.0", "-p", "duration:=1.0",
                            "-p", "rate:=200.0"],
                           env=_env(install), capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        spin_until(ros, lambda: False, 0.5)
    forces = _recorded(tmp_path, "force")[:-1]                       # the last: the closing zero
    _tau, ref = samples("chirp", 200.0, 1.0, amplitude=20.0, f0=2.0, f1=50.0)
    assert len(forces) == ref.size
    stamps = np.array([m.ros_msg.header.stamp.sec * 10**9 + m.ros_msg.header.stamp.nanosec for m in forces])
    assert np.all(np.abs(np.diff(stamps) - 5 * 10**6) <= 1)               # one sample per 1/rate (ns)
    np.testing.assert_allclose([m.ros_msg.wrench.force.y for m in forces], ref, rtol=0, atol=1e-12)
    assert all(m.ros_msg.header.frame_id == "node_30" for m in forces)
    applied = [rec for m in _recorded(tmp_path, "applied_inputs") for rec in json.loads(m.ros_msg.data)]
    assert len(applied) == ref.size + 1                              # the signal and its closing zero
    # at any speed: on time, an input acts at its stamp's step; late (a busy
    # machine), at a later one.  (A follow run has none late: test_sync.py.)
    t0 = applied[0]["t"] - applied[0]["step"] * 1e-3                 # ROS time of run step 0
    for rec in applied:
        named = math.ceil(round((rec["stamp"] - t0) / 1e-3, 6))
        assert rec["step"] == named if not rec["late"] else rec["step"] > named, rec
