"""Lockstep that one message cannot open, follow runs that repeat, stalls,
the sample at t = 0 and late inputs: the installed plant over DDS."""
import json
import os
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped, WrenchStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosutil import Diag, follow_runs, recorded, running_node, spin_until, stamp  # noqa: E402

from fracdamp_ros.core.newmark import DEFAULT_SUBSTEPS  # noqa: E402
from fracdamp_ros.core.shaft import Bearing, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402
from fracdamp_ros.signals import samples  # noqa: E402

pytestmark = pytest.mark.ros
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _force(t, value, node=60):
    m = WrenchStamped()
    m.header.frame_id = f"node_{node}"
    m.header.stamp = stamp(t)
    m.wrench.force.y = float(value)
    return m


def test_a_lockstep_answer_stamped_ahead_releases_nothing(install, tmp_path, ros):
    ns = "/ahead"
    ends = []
    with running_node(install, tmp_path, ros, "sync.mode:=lockstep", "end_displacement_rate:=1000.0",
                      "real_time_factor:=0.0", "sync.timeout:=0.0", "mcap.enabled:=false", ns=ns):
        sub = ros.create_subscription(PointStamped, f"{ns}/end_displacement",
                                      lambda m: ends.append(m.header.stamp.nanosec + 10**9 * m.header.stamp.sec),
                                      RELIABLE)
        pub = ros.create_publisher(WrenchStamped, f"{ns}/force", RELIABLE)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and ends, 30), "no sample 0 (hang?)"
        pub.publish(_force(5.0, 10.0))              # stamped 5 s ahead of the pending sample 0
        pub.publish(_force(0.0, 0.0))               # sample 0's answer (a zero stamp: "now")
        assert spin_until(ros, lambda: max(ends) >= 1_000_000, 30), "sample 1 never came (hang?)"
        spin_until(ros, lambda: max(ends) > 1_000_000, 2.0)   # would run on to 5 s if the loop were open
        ros.destroy_subscription(sub)
        ros.destroy_publisher(pub)
    assert max(ends) == 1_000_000, f"samples released without an answer, up to {max(ends) * 1e-9:.3f} s"


# channels whose content depends on the wall clock (what crosses them, or when)
WALL = ("/diagnostics", "/markers", "/parameter_events")


def _content(path, ns):
    """Every message of a run in namespace ``ns`` but the wall-clock ones:
    outputs with their log times, inputs (received at a moment of the wall
    clock) without; topics without the namespace."""
    from mcap.reader import make_reader
    out = []
    with open(path, "rb") as f:
        for _s, ch, m in make_reader(f).iter_messages(log_time_order=True):
            topic = ch.topic[len(ns):] if ch.topic.startswith(ns + "/") else ch.topic
            if topic.endswith(WALL):
                continue
            if topic == "/force":
                out.append((topic, m.data))
            else:
                out.append((topic, m.log_time, m.data))
    return sorted(out, key=repr)


def test_a_follow_run_repeats_and_equals_the_library(install, tmp_path, ros):
    for tag in ("a", "b"):
        (tmp_path / tag).mkdir()
    plant = ["end_displacement_rate:=1000.0", "run.duration:=0.5"]
    excite = ["signal:=chirp", "node:=30", "amplitude:=20.0", "f0:=2.0", "f1:=100.0", "duration:=0.5"]
    files = follow_runs(install, ros, [(tmp_path / tag, f"/follow{tag}", plant, excite) for tag in "ab"],
                        timeout=120)
    a, b = (_content(f, f"/follow{tag}") for f, tag in zip(files, "ab"))
    assert len(a) > 1000 and a == b, "two follow runs recorded different outputs"
    _tau, force = samples("chirp", 1000.0, 0.5, amplitude=20.0, f0=2.0, f1=100.0)
    applied = [r for m in recorded(files[0], "applied_inputs") for r in json.loads(m.ros_msg.data)]
    # every sample at its step (the closing zero at 0.5 s would act from the step run.duration stops at)
    assert [r["step"] for r in applied] == list(range(force.size))
    assert not any(r["late"] or r["superseded"] for r in applied)
    np.testing.assert_array_equal([r["value"][0] for r in applied], force)
    plant = ShaftPlant(ShaftGeometry(), Bearing(1e4, 50.0, 1.0), dt=1e-3, substeps=DEFAULT_SUBSTEPS)
    ref = [plant.end_displacement]
    for f in force:
        plant.set_force(30, f)
        ref.append(plant.advance(1).end_displacement[-1])
    ends = recorded(files[0], "end_displacement")
    assert [m.log_time_ns for m in ends] == [k * 1_000_000 for k in range(force.size + 1)]
    got = np.array([m.ros_msg.point.y for m in ends])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * np.max(np.abs(ref)))   # rounding of one build
    assert np.max(np.abs(ref)) > 1e-5


def test_a_stall_counts_every_missed_tick(install, tmp_path, ros):
    ns = "/stall"
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns=ns) as proc:
        d = Diag(ros, f"{ns}/shaft")
        assert spin_until(ros, lambda: d.values, 30), "no diagnostics (hang?)"
        before = int(d.values["late_ticks"])
        os.kill(proc.pid, signal.SIGSTOP)
        time.sleep(2.0)                              # the stall itself, not a wait for anything
        os.kill(proc.pid, signal.SIGCONT)
        assert spin_until(ros, lambda: float(d.values["stall_s"]) >= 1.9, 30), d.values
        assert int(d.values["late_ticks"]) - before >= 190, d.values
        ros.destroy_subscription(d.sub)


def test_the_first_sample_is_t0_in_every_piece(install, tmp_path, ros):
    with running_node(install, tmp_path, ros, "real_time_factor:=0.0", "end_displacement_rate:=1000.0",
                      "seismic.start_on_launch:=true", "run.duration:=1.0", "mcap.max_duration:=0.25",
                      ns="/zero") as proc:
        proc.wait(timeout=120)
    pieces = sorted(tmp_path.glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    assert len(pieces) >= 4
    stamps = [[m.log_time_ns for m in recorded(p, "end_displacement")] for p in pieces]
    for k, s in enumerate(stamps[:4]):           # piece k: [k, k + 1) x 0.25 s, every sample
        assert s == [j * 1_000_000 for j in range(250 * k, 250 * (k + 1))], (k, s[:3], s[-3:])
    first = recorded(pieces[0], "end_displacement")[0].ros_msg.point.y
    assert first == pytest.approx(3e-3, rel=1e-12)          # the released deflection, at t = 0


def test_a_late_superseded_input_counts_as_late(install, tmp_path, ros):
    ns = "/late"
    with running_node(install, tmp_path, ros, "sync.mode:=lockstep", "end_displacement_rate:=1000.0",
                      "real_time_factor:=0.0", "sync.timeout:=0.0", "mcap.enabled:=false", ns=ns):
        ends = []
        sub = ros.create_subscription(PointStamped, f"{ns}/end_displacement",
                                      lambda m: ends.append(m.header.stamp.nanosec), RELIABLE)
        pub = ros.create_publisher(WrenchStamped, f"{ns}/force", RELIABLE)
        d = Diag(ros, f"{ns}/shaft")
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and ends and d.values, 30)
        pub.publish(_force(0.0, 1.0))                                  # answers sample 0
        assert spin_until(ros, lambda: max(ends) >= 1_000_000, 30), "sample 1 never came (hang?)"
        pub.publish(_force(0.001, 1.0))                                # answers sample 1 (pending now)
        assert spin_until(ros, lambda: max(ends) >= 2_000_000, 30), "sample 2 never came (hang?)"
        pub.publish(_force(0.0005, 2.0))                               # names step 1, taken: late
        pub.publish(_force(0.0008, 3.0))                               # late too
        pub.publish(_force(0.002, 4.0))                                # sample 2's answer: wins the step
        assert spin_until(ros, lambda: int(d.values["inputs_received"]) == 5
                          and int(d.values["inputs_applied"]) == 3, 30), d.values
        assert int(d.values["inputs_superseded"]) == 2 and int(d.values["late_inputs"]) == 2, d.values
        ros.destroy_subscription(sub)
        ros.destroy_subscription(d.sub)
        ros.destroy_publisher(pub)
