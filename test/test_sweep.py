"""`fracdamp sweep`: the points against the single-point commands, the same
sweep on a Dask scheduler + worker started here, resuming after a kill."""
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("distributed")
from fracdamp_ros import sweep  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = {**os.environ, "PYTHONPATH": ROOT + os.pathsep + os.environ.get("PYTHONPATH", "")}
SPEC = sweep.make_spec({"alpha": "0.5:1.0:2", "c": "50:500:2:log", "k": "1e4"}, modes=2)


def _cli(*args):
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", *args], capture_output=True, text=True,
                       timeout=300, env=ENV)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_release_metrics_of_a_known_signal():
    t = np.arange(0, 2.0, 1e-3)
    w = 1e-3 * np.exp(-2 * t) * np.cos(2 * math.pi * 3 * t)        # 12 zero crossings in 2 s
    m = sweep.release_metrics(t, w)
    assert m["peak"] == pytest.approx(1e-3)
    assert m["zero_crossings"] == 12
    # the last time |w - w_final| leaves 2 % of the peak: e^{-2t}|cos| = 0.02 near t = 1.95
    assert 1.7 < m["settling_time"] < 2.0


def test_points_match_modes_and_simulate(tmp_path):
    res = sweep.run_sweep(SPEC, str(tmp_path / "sw"), workers=2, batch=2, progress=False)
    rows = res["rows"]
    assert res["computed"] == 4 and [r["point"] for r in rows] == [0, 1, 2, 3]
    for r in (rows[0], rows[3]):
        b = f"--k 1e4 --c {r['c']!r} --alpha {r['alpha']!r}".split()
        modes = _cli("modes", *b, "--modes", "2", "--json")["modes"]
        for i, m in enumerate(modes, 1):
            assert r[f"omega_{i}"] == pytest.approx(m["omega"], rel=1e-12)
            assert r[f"eta_{i}"] == pytest.approx(m["loss_factor"], rel=1e-12, abs=1e-15)
            if m["pole"] is not None:
                assert r[f"pole_im_{i}"] == pytest.approx(m["pole"][1], rel=1e-12)
        sim = _cli("simulate", *b, "--imposed", "3e-3", "--json")
        ref = sweep.release_metrics(np.array(sim["t"]), np.array(sim["w_end"]))
        for key in sweep.RESPONSE_COLUMNS:
            assert r[key] == pytest.approx(ref[key], rel=1e-7, abs=1e-9)   # BLAS threads differ: rounding
    mask = sweep.where(rows, "eta_1 > 0.01 and not settling_time >= 10")
    assert list(mask) == [r["eta_1"] > 0.01 for r in rows]
    for bad in ("__import__('os')", "eta_1.real > 0", "nope > 1", "eta_1 >"):
        with pytest.raises(ValueError):
            sweep.where(rows, bad)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_and_worker_give_the_same_results(tmp_path):
    local = sweep.run_sweep(SPEC, str(tmp_path / "local"), workers=2, progress=False)["rows"]
    port = _free_port()
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    log = open(tmp_path / "dask.log", "w")
    sched = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                              "--no-dashboard"], stdout=log, stderr=subprocess.STDOUT, env=ENV)
    worker = subprocess.Popen([dask, "worker", f"tcp://127.0.0.1:{port}", "--nworkers", "1",
                               "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"],
                              stdout=log, stderr=subprocess.STDOUT, env=ENV)
    try:
        from distributed import Client
        with Client(f"tcp://127.0.0.1:{port}", timeout="60s") as c:
            c.wait_for_workers(1, timeout=60)
        remote = sweep.run_sweep(SPEC, str(tmp_path / "remote"), scheduler=f"tcp://127.0.0.1:{port}",
                                 progress=False)["rows"]
    finally:
        for p in (worker, sched):
            p.send_signal(signal.SIGINT)
        for p in (worker, sched):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
    assert remote == local                       # bit for bit, whichever process computed them


def test_a_killed_sweep_resumes_without_recomputing(tmp_path):
    out = str(tmp_path / "sw")
    spec_args = ["--alpha", "0.3:1.0:4", "--c", "50:500:3", "--modes", "1", "--t-end", "0.3", "--steps", "300",
                 "--out", out,
                 "--workers", "0", "--batch", "1", "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "fracdamp_ros.cli", "sweep", *spec_args], env=ENV)
    path = os.path.join(out, "results.csv")
    end = time.monotonic() + 120
    while time.monotonic() < end and proc.poll() is None:
        if os.path.exists(path) and len(sweep.read_results(out)) >= 3:
            break
        time.sleep(0.05)
    proc.kill()                                   # the hardest interruption
    proc.wait(timeout=30)
    before = {r["point"]: r for r in sweep.read_results(out)}
    assert 3 <= len(before) < 12          # killed within ~50 ms of the third point: 9 more cannot be done
    spec = json.load(open(os.path.join(out, "spec.json")))
    res = sweep.run_sweep(spec, out, workers=0, progress=False)
    assert res["computed"] == 12 - len(before)
    assert all(res["rows"][k] == v for k, v in before.items())      # kept, not recomputed
    fresh = sweep.run_sweep(spec, str(tmp_path / "fresh"), workers=0, progress=False)["rows"]
    assert res["rows"] == fresh
    with pytest.raises(ValueError, match="another sweep"):
        sweep.run_sweep(sweep.make_spec({"alpha": "0.5"}), out, workers=0, progress=False)


def test_a_bad_request_writes_nothing_and_the_corrected_one_runs(tmp_path):
    out = tmp_path / "sw"
    args = ["sweep", "--alpha", "0.5:1.0:2", "--k", "1e4", "--modes", "1", "--no-response", "--out", str(out)]
    for bad in (["--where", "eta_9 > 0.1"], ["--where", "eta_1 >"], ["--plot", "nope"]):
        r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", *args, *bad], capture_output=True,
                           text=True, timeout=300, env=ENV)
        assert r.returncode == 2 and bad[1].split()[0] in r.stderr, r.stderr
        assert not (out / "spec.json").exists() and not (out / "results.csv").exists()
    good = _cli(*args, "--where", "eta_1 > 0.0", "--json")
    assert good["points"] == 2 and good["where"]["satisfied"] == 2
