"""Reliability: faults injected into the running plant (divergence,
signals, SIGKILL, unwritable and full disks, floods); the parameter fuzz
tests, which need no ROS, are in test_params.py.
Fast cases run in CI; the long ones are marked ``slow``:

    scripts/test.sh -m slow test/test_reliability.py
"""
import json
import math
import os
import resource
import signal
import subprocess
import sys
import time

from conftest import ROOT
import pytest

# ---------------------------------------------------------------- the node
rclpy = pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped, WrenchStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosutil import Diag, _env, _stop, _wait_up, call, running_node, spin_until, start_node  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402


@pytest.mark.ros
def test_divergence_pauses_plant_publishes_no_nan_and_reset_recovers(install, tmp_path, ros):
    ns = "/div"
    with running_node(install, tmp_path, ros,
                      "limits.max_energy:=0.001", "end_displacement_rate:=1000.0", "mcap.enabled:=false", ns=ns):
        d = Diag(ros, f"{ns}/shaft")
        ends = []
        sub = ros.create_subscription(PointStamped, f"{ns}/end_displacement", lambda m: ends.append(m.point.y), 1000)
        pub = ros.create_publisher(WrenchStamped, f"{ns}/force", 10)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and d.values)
        m = WrenchStamped()
        m.header.frame_id = "node_60"
        m.wrench.force.y = 100.0       # static energy F²/2k ≈ 0.5 J ≫ 1 mJ
        pub.publish(m)
        assert spin_until(ros, lambda: d.level == 2 and "divergence" in d.message, 10), d.message
        n_at_pause = len(ends)
        spin_until(ros, lambda: False, 0.5)
        assert len(ends) <= n_at_pause + 2           # paused: nothing new published
        assert all(math.isfinite(e) for e in ends)
        m.wrench.force.y = 0.0
        pub.publish(m)
        r = call(ros, Trigger, f"{ns}/reset")
        assert r.success
        assert spin_until(ros, lambda: len(ends) > n_at_pause + 100, 30), "no steps after the reset (hang?)"
        # the divergence is cleared (no longer ERROR; a busy machine may still WARN of late ticks)
        assert spin_until(ros, lambda: d.level < 2 and "divergence" not in d.message, 30), (d.level, d.message)
        ros.destroy_subscription(sub)
        ros.destroy_subscription(d.sub)
        ros.destroy_publisher(pub)


@pytest.mark.ros
def test_sigint_finishes_file_and_sigkill_leaves_it_recoverable(install, tmp_path, ros):
    from mcap.reader import make_reader

    from fracdamp_ros.mcap_log.recover import recover
    for sig in (signal.SIGINT, signal.SIGKILL):
        d = tmp_path / sig.name
        d.mkdir()
        ns = f"/{sig.name.lower()}"
        proc = start_node(install, d, "end_displacement_rate:=1000.0", ns=ns)
        _wait_up(ros, ns)
        got = []          # the samples that crossed DDS: each was recorded before it was published
        sub = ros.create_subscription(PointStamped, f"{ns}/end_displacement", got.append,
                                      QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))
        assert spin_until(ros, lambda seen=got: len(seen) >= 3000, 120), f"{len(got)} samples in 120 s (hang?)"
        rc = _stop(proc, sig)
        ros.destroy_subscription(sub)
        f = next(d.glob("*.mcap"))
        if sig == signal.SIGINT:
            assert rc == 0
            with open(f, "rb") as fh:
                s = make_reader(fh).get_summary()
            ch = next(c for c in s.channels.values() if c.topic == f"{ns}/end_displacement")
            assert s.statistics.channel_message_counts[ch.id] >= len(got)     # nothing published is lost
        else:
            fixed = d / "fixed.mcap"
            n = recover(str(f), str(fixed))
            assert n > 1000          # up to the last chunk flushed (≤ 1 s lost)
            with open(fixed, "rb") as fh:
                assert make_reader(fh).get_summary().statistics.message_count == n


@pytest.mark.ros
def test_unwritable_directory_and_full_disk_keep_the_plant_running(install, tmp_path, ros):
    # a directory that cannot be created (its parent is a file)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    # as fast as it can (real_time_factor 0): what is asserted holds at any pace
    with running_node(install, tmp_path, ros, f"mcap.directory:={blocker}/runs", "real_time_factor:=0.0",
                      ns="/nodir"):
        d = Diag(ros, "/nodir/shaft")
        assert spin_until(ros, lambda: d.values and int(d.values["steps"]) > 1500, 10)
        assert d.values["mcap_status"].startswith("failed")
        assert d.level == 1 and "MCAP recording could not start" in d.message, (d.level, d.message)
        ros.destroy_subscription(d.sub)
    # a full disk: the file-size limit makes write() fail with EFBIG
    full = tmp_path / "full"
    full.mkdir()
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "shaft_node"
    cfg = install / "fracdamp_ros" / "share" / "fracdamp_ros" / "config" / "shaft.yaml"

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
    proc = subprocess.Popen([str(exe), "--ros-args", "--params-file", str(cfg), "-r", "__ns:=/full",
                             "-p", f"mcap.directory:={full}", "-p", "end_displacement_rate:=1000.0",
                             "-p", "real_time_factor:=0.0"],
                            env=_env(install), preexec_fn=limit, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        _wait_up(ros, "/full")
        d = Diag(ros, "/full/shaft")
        assert spin_until(ros, lambda: d.values.get("mcap_status", "").startswith("stopped"), 30), d.values
        steps = int(d.values["steps"])
        assert spin_until(ros, lambda: int(d.values["steps"]) > steps + 1500, 10)
        assert d.level == 1 and "MCAP recording stopped" in d.message, (d.level, d.message)
        ros.destroy_subscription(d.sub)
    finally:
        assert _stop(proc) == 0
    from fracdamp_ros.mcap_log.recover import recover
    f = next(full.glob("*.mcap"))
    assert recover(str(f), str(tmp_path / "fixed.mcap")) > 500


FLOODER = os.path.join(ROOT, "bench", "flooder.py")   # shared with bench/bench_flood.py


def _flood(install, tmp_path, ros, seconds):
    """A 10 kHz force flood from another process against a real-time plant:
    every input the plant received is accounted for, the last value wins,
    the plant keeps serving.  The rates and late ticks are printed as figures
    (bench/bench_flood.py measures them against baselines), never asserted: they depend on
    how busy the machine is."""
    ns = "/flood"
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", "end_displacement_rate:=1000.0",
                      ns=ns):
        d = Diag(ros, f"{ns}/shaft")
        assert spin_until(ros, lambda: d.values, 30), "no diagnostics (hang?)"
        late0, sim0, t0 = int(d.values["late_ticks"]), float(d.values["sim_time_s"]), time.monotonic()
        fl = subprocess.Popen([sys.executable, FLOODER, f"{ns}/force", str(seconds)],
                              stdout=subprocess.PIPE, text=True)
        while fl.poll() is None:
            rclpy.spin_once(ros, timeout_sec=0.05)
        rate = float(fl.stdout.read().strip().splitlines()[-1])
        counts = lambda: {k: int(d.values[k]) for k in ("inputs_received", "inputs_applied",  # noqa: E731
                                                         "inputs_superseded", "inputs_rejected")}
        accounted = lambda c: c["inputs_received"] == c["inputs_applied"] + c["inputs_superseded"]  # noqa: E731
        assert spin_until(ros, lambda: accounted(counts()), 60), counts()
        c = counts()
        assert c["inputs_received"] > 100 and c["inputs_rejected"] == 0, c
        sim_last = float(d.values["sim_time_s"])
        # the last value wins: 2 s after it (10 decay times of mode 1) the
        # shaft rests at the static deflection under 25 N
        assert spin_until(ros, lambda: float(d.values["sim_time_s"]) > sim_last + 2.0, 60), "plant stopped"
        wall, sim = time.monotonic() - t0, float(d.values["sim_time_s"]) - sim0
        ends = []
        sub = ros.create_subscription(PointStamped, f"{ns}/end_displacement", lambda m: ends.append(m.point.y), 10)
        assert spin_until(ros, lambda: len(ends) > 50, 30), "no end_displacement (hang?)"
        res = call(ros, Trigger, f"{ns}/compute_eigenmodes")
        assert res.success                             # still serving
        late = int(d.values["late_ticks"]) - late0
        ros.destroy_subscription(sub)
        ros.destroy_subscription(d.sub)
        return {"flood_rate": rate, "received": c["inputs_received"], "late_fraction": late / (wall * 100),
                "rtf": sim / wall, "w_end": ends[-1]}


def _static_end_deflection(force):
    import numpy as np

    from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry
    s = Shaft(ShaftGeometry(), Bearing(1e4, 50, 1.0))
    F = np.zeros(s.N)
    F[s.node_dof(60)] = force
    return np.linalg.solve(s.stiffness(), F)[s.end_dof]


@pytest.mark.ros
def test_flood_short(install, tmp_path, ros):
    r = _flood(install, tmp_path, ros, 3.0)
    print("FIGURES flood_3s", json.dumps(r))
    assert r["w_end"] == pytest.approx(_static_end_deflection(25.0), rel=0.01)


@pytest.mark.slow
@pytest.mark.ros
def test_flood_one_minute(install, tmp_path, ros):
    r = _flood(install, tmp_path, ros, 60.0)
    print("FIGURES flood_60s", json.dumps(r))
    assert r["w_end"] == pytest.approx(_static_end_deflection(25.0), rel=0.01)


@pytest.mark.slow
@pytest.mark.ros
def test_one_hour_simulated_memory_and_step_cost(install, tmp_path, ros):
    ns = "/hour"
    proc = start_node(install, tmp_path, "real_time_factor:=0.0", "run.duration:=3600.0",
                      "mcap.enabled:=false", ns=ns)
    try:
        _wait_up(ros, ns)
        d = Diag(ros, f"{ns}/shaft")

        def rss():
            with open(f"/proc/{proc.pid}/status") as f:
                return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024
        t_wall0 = time.monotonic()
        assert spin_until(ros, lambda: d.values and float(d.values["sim_time_s"]) > 60, 60)
        rss0, cost0 = rss(), float(d.values["step_cost_us"])
        rss1 = cost1 = None
        while proc.poll() is None:
            rclpy.spin_once(ros, timeout_sec=0.5)
            if d.values and float(d.values["sim_time_s"]) > 3500:
                try:
                    rss1, cost1 = rss(), float(d.values["step_cost_us"])
                except (FileNotFoundError, StopIteration):
                    break       # the node finished its hour and exited
        print("FIGURES hour", json.dumps({"rss_start_MB": rss0, "rss_end_MB": rss1,
                                          "cost_start_us": cost0, "cost_end_us": cost1,
                                          "wall_s": time.monotonic() - t_wall0}))
        assert rss1 - rss0 < 10          # bounded memory (the step cost is a figure, printed above)
        ros.destroy_subscription(d.sub)
    finally:
        _stop(proc)
