"""`fracdamp paper --quick`: every figure written, numbers from the run."""
import json
import math
import os
import subprocess
import sys


def test_paper_quick_writes_figures_and_report(tmp_path):
    out = tmp_path / "paper"
    r = subprocess.run([sys.executable, "-m", "fracdamp_ros.cli", "paper", "--out", str(out), "--quick",
                        "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    names = os.listdir(out)
    for n in (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13):
        assert any(x.startswith(f"fig{n:02d}_") and x.endswith(".png") for x in names), n
    assert os.path.getsize(out / "case4_deflection.gif") > 10_000
    nums = json.load(open(out / "numbers.json"))
    assert abs(nums["omega_d_alpha0"] - math.sqrt(2)) < 1e-12
    assert abs(nums["omega_d_alpha1"] - math.sqrt(3) / 2) < 1e-12
    assert nums["crossings_caputo"] == 0 and nums["crossings_riemann_liouville"] >= 1
    report = (out / "report.md").read_text()
    assert f"{nums['omega_d_alpha0']:.6f}" in report
    assert report.count("![") >= 13
