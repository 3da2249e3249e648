"""Replay analysis: identification on synthetic runs, bad files, replay over DDS."""
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("rclpy")
from geometry_msgs.msg import PointStamped  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402

from fracdamp_ros.analysis.analyze import analyze  # noqa: E402
from fracdamp_ros.analysis.reader import NotAFracdampRun, RunFile  # noqa: E402
from fracdamp_ros.mcap_log.recorder import Recorder  # noqa: E402


def synthetic_run(path, f=7.3, sigma=0.3, T=10.0, rate=1000.0, alpha=1.0, offset=0.0):
    rec = Recorder(str(path), {"model": "shaft", "bearing_left.alpha": alpha, "bearing_left.c": 50.0},
                   "test", latched_topics={"/eigenmodes"})   # as the node's latched publisher
    eig = Float64MultiArray(data=[2 * math.pi * f, 0.01, (2 * math.pi * f) ** 2, 0.0, 3.0, 1e-15,
                                  2 * math.pi * 3 * f, 0.01, (6 * math.pi * f) ** 2, 0.0, 3.0, 1e-15])
    eig.layout.dim = [MultiArrayDimension(label="mode", size=2, stride=12),
                      MultiArrayDimension(label="quantity", size=6, stride=6)]
    rec.write("eigenmodes", eig, 0)
    n = int(T * rate)
    for i in range(1, n + 1):
        t = i / rate
        m = PointStamped()
        m.point.x, m.point.y = 1.0, offset + 1e-3 * math.exp(-sigma * t) * math.sin(2 * math.pi * f * t)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
        rec.write("end_displacement", m, int(round(t * 1e9)))
    rec.close()
    assert rec.dropped == 0
    return str(path)


def test_identifies_known_damped_frequency_within_half_percent(tmp_path):
    f, sigma = 7.3, 0.3
    p = synthetic_run(tmp_path / "syn.mcap", f, sigma)
    res = analyze([p], str(tmp_path / "out"), progress=False)
    s = res["runs"][0]
    for w in s["windows"]:
        top = max(w["peaks"], key=lambda q: q["amplitude"])
        assert abs(top["frequency_hz"] / f - 1) < 5e-3
        assert abs(top["fitted_frequency_hz"] / f - 1) < 1e-3
        assert abs(top["fitted_decay_rate"] / sigma - 1) < 0.02
        assert top["nearest_mode"] == 1 and abs(top["relative_difference"]) < 1e-3
    assert abs(s["zero_crossings"] - 2 * f * 10) <= 2
    assert all(os.path.getsize(x) > 10_000 for x in res["figures"])


def test_comparison_of_several_runs(tmp_path):
    a = synthetic_run(tmp_path / "a.mcap", 7.3, 0.3, T=3.0, alpha=0.6)
    b = synthetic_run(tmp_path / "b.mcap", 5.0, 1.0, T=3.0, alpha=1.0)
    res = analyze([a, b], str(tmp_path / "out"), progress=False)
    assert any(x.endswith("comparison.png") for x in res["figures"])
    doc = json.load(open(tmp_path / "out" / "summary.json"))
    assert [r["parameters"]["bearing_left.alpha"] for r in doc["runs"]] == [0.6, 1.0]


def test_bad_files_get_clear_messages(tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    text = tmp_path / "notes.mcap"
    text.write_text("hello")
    with pytest.raises(NotAFracdampRun, match="empty"):
        RunFile(str(empty))
    with pytest.raises(NotAFracdampRun, match="not an MCAP"):
        RunFile(str(text))
    from mcap.writer import Writer
    other = tmp_path / "other.mcap"
    with open(other, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="another tool")
        w.finish()
    with pytest.raises(NotAFracdampRun, match="not a fracdamp run"):
        RunFile(str(other))
    good = synthetic_run(tmp_path / "g.mcap", T=1.0)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(open(good, "rb").read()[:5000])
    with pytest.raises(NotAFracdampRun, match="recover"):
        RunFile(str(cut))
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "analyze", str(other), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and "not a fracdamp run" in r.stderr
    assert not (tmp_path / "o").exists()                 # a refused file leaves nothing behind


@pytest.mark.ros
def test_replay_publishes_recorded_messages_with_timing(tmp_path, ros):
    import rclpy
    p = synthetic_run(tmp_path / "r.mcap", T=2.0)
    node = ros
    got = []
    s1 = node.create_subscription(PointStamped, "/replayed/end_displacement",
                             lambda m: got.append((time.monotonic(), m.point.y)), 3000)
    eig = []
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    s2 = node.create_subscription(Float64MultiArray, "/replayed/eigenmodes", lambda m: eig.append(m),
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    proc = subprocess.Popen([sys.executable, "-m", "fracdamp_ros.cli", "replay", p, "--rate", "2",
                             "--prefix", "/replayed", "--quiet", "--delay", "3"],
                            stdout=subprocess.PIPE, text=True)
    end = time.monotonic() + 30
    while time.monotonic() < end and proc.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.01)
    # replay waits for its messages to be acknowledged before it exits: take them (a hang-only deadline)
    last = time.monotonic()
    while len(got) < 2000 and time.monotonic() - last < 5.0:
        n = len(got)
        rclpy.spin_once(node, timeout_sec=0.05)
        if len(got) > n:
            last = time.monotonic()
    out = proc.stdout.read()
    node.destroy_subscription(s1)
    node.destroy_subscription(s2)
    assert proc.returncode == 0 and "replayed 2001 messages" in out
    assert len(got) > 1500 and eig
    # in the recorded order (the timing, --rate 2, is the wall clock's: not asserted)
    order = {round(1e-3 * math.exp(-0.3 * t) * math.sin(2 * math.pi * 7.3 * t), 15): k
             for k, t in enumerate(np.arange(1, 2001) / 1000)}
    ks = [order[round(v, 15)] for _, v in got if round(v, 15) in order]
    assert ks == sorted(ks)
    ref = {round(1e-3 * math.exp(-0.3 * t) * math.sin(2 * math.pi * 7.3 * t), 15) for t in np.arange(1, 2001) / 1000}
    assert sum(round(v, 15) in ref for _, v in got) > 0.99 * len(got)


def test_analysis_says_whether_the_run_follows_the_true_pole(tmp_path):
    """A run that decays at the true pole's frequency and rate, with a
    logged ω_r 3 % higher and a slower paper decay: analyze must say so."""
    f, sigma = 7.3, 2.0
    w_r, lam_im = 2 * math.pi * f * 1.03, 0.0       # paper: ω_r above Im s, decay Im √λ = 0 here
    rec = Recorder(str(tmp_path / "pole.mcap"), {"model": "shaft"}, "test", latched_topics={"/eigenmodes"})
    fields = ("omega", "loss_factor", "lambda_re", "lambda_im", "iterations", "residual", "rigid_body",
              "pole_re", "pole_im", "pole_oscillatory")
    eig = Float64MultiArray(data=[w_r, 0.0, w_r**2, lam_im, 3.0, 1e-15, 0.0, -sigma, 2 * math.pi * f, 1.0])
    eig.layout.dim = [MultiArrayDimension(label="mode", size=1, stride=10),
                      MultiArrayDimension(label="quantity:" + ",".join(fields), size=10, stride=10)]
    rec.write("eigenmodes", eig, 0)
    for i in range(1, 4001):
        t = i / 1000
        m = PointStamped()
        m.point.y = 1e-3 * math.exp(-sigma * t) * math.sin(2 * math.pi * f * t)
        rec.write("end_displacement", m, int(round(t * 1e9)))
    rec.close()
    s = analyze([str(tmp_path / "pole.mcap")], str(tmp_path / "out"), progress=False)["runs"][0]
    top = max(s["windows"][0]["peaks"], key=lambda q: q["amplitude"])
    assert top["pole_frequency_hz"] == pytest.approx(f) and top["pole_decay_rate"] == pytest.approx(sigma)
    assert top["follows"] == "true pole"


def test_frf_of_a_synthetic_run_matches_the_model(tmp_path):
    """A run driven by band-limited random force at mid-span, recorded the
    way the node records it: H1 from the recording against the model FRF."""
    from geometry_msgs.msg import WrenchStamped

    from fracdamp_ros.analysis.frf import run_frf
    from fracdamp_ros.analysis.reader import open_run
    from fracdamp_ros.core.shaft import Bearing, ShaftGeometry
    from fracdamp_ros.models.shaft import ShaftPlant
    from fracdamp_ros.params import defaults
    from fracdamp_ros.signals import samples
    b = Bearing(1e4, 1000.0, 0.5)
    params = {**defaults(), **{f"bearing_{s}.{q}": getattr(b, q)
                               for s in ("left", "right") for q in ("k", "c", "alpha")}}
    rec = Recorder(str(tmp_path / "frf.mcap"), params, "test")
    plant = ShaftPlant(ShaftGeometry(), b, b, dt=1e-3, substeps=8)
    _t, u = samples("random", 1000.0, 20.0, amplitude=20.0, f1=200.0, seed=1)
    for i, f in enumerate(u):
        m = WrenchStamped()
        m.header.frame_id = "node_30"
        m.wrench.force.y = float(f)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(i * 1_000_000, 1_000_000_000)
        rec.write("force", m, i * 1_000_000)
        plant.set_force(30, float(f))
        out = plant.advance(1)
        pt = PointStamped()
        pt.point.y = float(out.end_displacement[0])
        rec.write("end_displacement", pt, (i + 1) * 1_000_000)
    rec.close()
    res = run_frf(open_run(str(tmp_path / "frf.mcap")))
    assert res["input_node"] == 30 and res["band_hz"][0] < 2 and res["band_hz"][1] > 100
    band = (res["frequency_hz"] > 2) & (res["frequency_hz"] < 100) & (res["coherence"] > 0.95)
    err = np.abs(res["H"][band] - res["model"][band]) / np.abs(res["model"][band])
    fb = res["frequency_hz"][band]
    # Welch with ~9 averages at coherence 0.95: a few % of random error per bin
    assert np.median(err) < 0.03, (np.median(err), fb[np.argmax(err)], np.max(err))
    assert np.max(err[fb < 45]) < 0.1, (fb[np.argmax(err)], np.max(err))   # an antiresonance near 53 Hz


def test_frf_takes_the_force_from_the_step_it_acted_at(tmp_path):
    """Inputs that acted late (0 to 3 steps after their stamps, as on a busy
    machine), recorded with their applied_inputs as the node records them:
    H1 of what acted against the stepped plant's own FRF agrees within the
    3 % (median) of a run on time (test_frf_of_a_synthetic_run_...)."""
    from geometry_msgs.msg import WrenchStamped

    from fracdamp_ros.analysis.frf import run_frf
    from fracdamp_ros.analysis.reader import open_run
    from fracdamp_ros.core.shaft import Bearing, ShaftGeometry
    from fracdamp_ros.models.shaft import ShaftPlant
    from fracdamp_ros.params import defaults
    from fracdamp_ros.ros import messages
    from fracdamp_ros.signals import samples
    b = Bearing(1e4, 1000.0, 0.5)
    params = {**defaults(), "substeps": 8, **{f"bearing_{s}.{q}": getattr(b, q)
                                              for s in ("left", "right") for q in ("k", "c", "alpha")}}
    _t, u = samples("random", 1000.0, 20.0, amplitude=20.0, f1=200.0, seed=1)
    errs = {}
    for name, lag in (("late", lambda i: min(3, i // 5000)),):
        rec = Recorder(str(tmp_path / f"{name}.mcap"), params, "test")
        plant = ShaftPlant(ShaftGeometry(), b, b, dt=1e-3, substeps=8)
        acts = {i + lag(i): (i, float(f)) for i, f in enumerate(u)}
        held = 0.0
        for k in range(u.size):
            m = WrenchStamped()                              # the command stamped for step k
            m.header.frame_id = "node_30"
            m.wrench.force.y = float(u[k])
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
            rec.write("force", m, k * 1_000_000)
            if k in acts:
                i, held = acts[k][0], acts[k][1]
                doc = [{"topic": "force", "key": ["force", 30], "value": [held, 0.0], "step": k, "t": k * 1e-3,
                        "stamp": i * 1e-3, "late": k > i, "superseded": False}]
                rec.write("applied_inputs", messages.string(json.dumps(doc)), k * 1_000_000)
            plant.set_force(30, held)
            pt = PointStamped()
            pt.point.y = float(plant.advance(1).end_displacement[0])
            rec.write("end_displacement", pt, (k + 1) * 1_000_000)
        rec.close()
        res = run_frf(open_run(str(tmp_path / f"{name}.mcap")))
        assert res["force_from"] == "applied_inputs" and res["input_node"] == 30
        band = (res["frequency_hz"] > 2) & (res["frequency_hz"] < 100) & (res["coherence"] > 0.95)
        errs[name] = float(np.median(np.abs(res["H"][band] - res["model"][band]) / np.abs(res["model"][band])))
    assert errs["late"] < 0.03, errs


@pytest.mark.ros          # replay publishes over DDS
def test_a_missing_piece_is_reported_and_nothing_is_computed_across_it(tmp_path):
    """Piece 2 of a run split every second deleted: analyze says so and
    analyses the part before it only, identify refuses, replay warns."""
    from fracdamp_ros.analysis.identify import load_run
    rec = Recorder(str(tmp_path / "split.mcap"), {"model": "shaft"}, "test", max_duration_s=1.0)
    rec.set_origin(0)
    for i in range(4001):
        t = i / 1000
        m = PointStamped()
        m.point.y = 1e-3 * math.exp(-0.3 * t) * math.sin(2 * math.pi * 7.3 * t)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(i * 1_000_000, 1_000_000_000)
        rec.write("end_displacement", m, i * 1_000_000)
    rec.close()
    pieces = sorted(tmp_path.glob("split_*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    assert len(pieces) == 5                               # [0, 1), [1, 2), [2, 3), [3, 4), [4]
    pieces[2].unlink()
    s = analyze([str(pieces[0])], str(tmp_path / "out"), progress=False)["runs"][0]
    assert s["missing_pieces"] == [2] and "piece 2 missing (1.999-3.000 s not recorded)" in s["gap"]
    assert s["samples"] == 2000 and s["duration_s"] == pytest.approx(1.999)
    assert "WARNING: piece 2 missing" in open(tmp_path / "out" / "summary.txt").read()
    with pytest.raises(ValueError, match="piece 2 missing"):
        load_run(str(pieces[3]))
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "replay", str(pieces[1]), "--rate", "50",
                        "--quiet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "warning: piece 2 missing" in r.stderr, r.stderr


def test_a_run_missing_its_last_pieces_is_not_reported_whole(tmp_path):
    """Pieces 3 and 4 (the last ones) of a run split every second deleted:
    no piece left carries the run's end record, so analyze reports the run
    truncated (its duration that of the pieces left, the missing ones named)
    instead of a whole run of 2.999 s; identify refuses it."""
    from fracdamp_ros.analysis.identify import load_run
    rec = Recorder(str(tmp_path / "cut.mcap"), {"model": "shaft", "run.duration": 4.0, "mcap.max_duration": 1.0},
                   "test", max_duration_s=1.0)
    rec.set_origin(0)
    for i in range(4001):
        m = PointStamped()
        m.point.y = 1e-3 * math.sin(2 * math.pi * 7.3 * i / 1000)
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(i * 1_000_000, 1_000_000_000)
        rec.write("end_displacement", m, i * 1_000_000)
    rec.close()
    pieces = sorted(tmp_path.glob("cut_*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    assert len(pieces) == 5
    whole = analyze([str(pieces[0])], str(tmp_path / "whole"), progress=False)["runs"][0]
    assert not whole["gap"] and whole["missing_pieces"] == []          # all there: the end record says so
    pieces[3].unlink()
    pieces[4].unlink()
    s = analyze([str(pieces[0])], str(tmp_path / "out"), progress=False)["runs"][0]
    assert s["missing_pieces"] == [3, 4] and "the run's end record" in s["gap"], s["gap"]
    with pytest.raises(ValueError, match="missing"):
        load_run(str(pieces[0]))
