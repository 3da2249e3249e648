"""What the node benchmarks share: the installed plant (colcon's ./install,
as scripts/setup.sh builds it), a process's CPU time, and spinning a node
for a while."""
from __future__ import annotations

import os
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NODE_EXE = os.path.join(ROOT, "install", "fracdamp_ros", "lib", "fracdamp_ros", "shaft_node")
CONFIG_DIR = os.path.join(ROOT, "install", "fracdamp_ros", "share", "fracdamp_ros", "config")
SHAFT_CONFIG = os.path.join(CONFIG_DIR, "shaft.yaml")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far (s), from /proc."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def spin_for(node, seconds: float, step: float = 0.05) -> None:
    """Serve ``node``'s callbacks for ``seconds`` of wall time."""
    import rclpy

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=step)


def provenance() -> dict:
    """The machine and the commit a results file was measured on."""
    import datetime
    import platform
    import subprocess
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        commit = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True, timeout=10).stdout.strip())
    except OSError:
        commit, dirty = "", False
    return {"date": datetime.datetime.now().isoformat(timespec="seconds"), "commit": commit, "dirty": dirty,
            "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                        "python": platform.python_version()}}
