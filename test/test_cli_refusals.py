"""Bad command lines: each refused with a one-line reason naming what is
wrong, exit 2, and nothing left behind (the output folder of a refused
sweep does not exist); no abbreviations, negative numbers parse, and the
command line's limits are the node's."""
import subprocess
import sys

import pytest


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", *args], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


@pytest.mark.parametrize("args,says", [
    (["--alpha", "abc"], "abc"),
    (["--alpha", "0.5:1.5:3"], "[0, 1]"),
    (["--c=-5:10:3"], "outside"),
    (["--c", "10:100:0"], "n must be at least 1"),
    (["--steps", "0"], "steps must be at least 1"),
    (["--t-end", "-1"], "t_end must be a positive"),
    (["--elements", "0"], "elements must be in"),
    (["--samples", "-3"], "samples must be >= 0"),
    (["--workers", "-1"], "--workers must be >= 0"),
    (["--scheduler", "tcp://127.0.0.1:9"], "no Dask scheduler answers"),
])
def test_a_refused_sweep_leaves_nothing_behind(tmp_path, args, says):
    out = tmp_path / "sweep"
    r = _cli("sweep", *args, "--out", str(out))
    assert r.returncode == 2 and says in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not out.exists()


def test_a_sweep_spec_with_misspelt_keys_is_refused(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text("axes: {alpha: '0.3:0.9:3'}\nmode: 4\nrespones: false\n")
    r = _cli("sweep", "--spec", str(spec), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "mode" in r.stderr and "respones" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args,says", [
    (["modes", "--length", "1500"], "within [0.001, 100]"),      # mm typed as m: the node refuses it too
    (["modes", "--mod", "3"], "unrecognized arguments: --mod"),   # no abbreviation of --modes
    (["simulate", "--bearing", "0:1e4:50"], "NODE:K:C:ALPHA"),
    (["modes", "--k", "-1e4"], "--k must be within"),             # a negative number is a value
])
def test_bad_arguments_are_one_line_and_exit_2(args, says):
    r = _cli(*args)
    assert r.returncode == 2 and says in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and "expected one argument" not in r.stderr


def test_the_command_line_s_limits_are_the_node_s():
    from fracdamp_ros.cli import build_parser
    from fracdamp_ros.params import PARAMS
    p = build_parser()
    lo, hi = PARAMS["shaft.length"].range
    assert p.parse_args(["modes", "--length", str(hi)]).length == hi
    with pytest.raises(SystemExit):
        p.parse_args(["modes", "--length", str(hi * 1.01)])
    assert p.parse_args(["poles", "--k", "-1e-3"]).k == -1e-3          # parsed; the model then refuses it
