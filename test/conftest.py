"""Test isolation: DDS stays on loopback, in a domain of this run's own
(with pytest-xdist, one per worker, none equal to the one the run was given)."""
import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))
if int(os.environ["ROS_DOMAIN_ID"]) > 101:
    os.environ["ROS_DOMAIN_ID"] = str(int(os.environ["ROS_DOMAIN_ID"]) % 100 + 1)
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
if _worker.startswith("gw"):
    _base = int(os.environ["ROS_DOMAIN_ID"])
    os.environ["ROS_DOMAIN_ID"] = str((_base + 1 + int(_worker[2:])) % 102)   # 0..101, never _base
    # one BLAS thread per worker (and the plants it starts): two workers of
    # two threads each on two cores made the pure tests 1.6x slower (92 s vs 57 s)
    for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_v, "1")

import sys  # noqa: E402

# the PyPI ROS wheels keep their ament index under the venv prefix
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


import pathlib  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402

import pytest  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="session")
def install(tmp_path_factory):
    """The package as colcon installs it: ``scripts/test.sh`` has just built
    this checkout into ./install and says so in FRACDAMP_BUILT (its root:
    one build per run); otherwise a colcon build of a copy of the sources
    into a temporary workspace."""
    if os.path.realpath(os.environ.get("FRACDAMP_BUILT", "/nonexistent")) == os.path.realpath(ROOT):
        built = pathlib.Path(ROOT) / "install"
        assert (built / "fracdamp_ros" / "lib" / "fracdamp_ros" / "shaft_node").exists(), built
        return built
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / "fracdamp_ros"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".venv", "build", "install", "log", "runs", ".git", "__pycache__", "*.egg-info", ".pytest_cache"))
    r = subprocess.run([shutil.which("colcon") or "colcon", "build", "--base-paths", "src"],
                       cwd=ws, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return ws / "install"



@pytest.fixture(scope="session")
def ros():
    """One rclpy context and test node for the whole session."""
    rclpy = pytest.importorskip("rclpy")
    import faulthandler
    rclpy.init()
    node = rclpy.create_node("fracdamp_tester")
    yield node
    # rarely, on a loaded machine, a node's destruction spins inside
    # rclpy/Fast DDS and never returns: end this worker with the stacks
    # on stderr rather than hang the run (the tests have all reported)
    faulthandler.dump_traceback_later(60, exit=True)
    node.destroy_node()
    rclpy.shutdown()
    faulthandler.cancel_dump_traceback_later()


# The longest xdist groups first, longest first (with `--dist loadgroup`,
# scripts/test.sh): each starts at once on a worker while the others take
# the rest, so none of them is left to run alone at the end.  The last three
# are the pure tests' longest (subprocesses: Dask, the CLI, the paper's
# script): first among those, the pure run (-n 2) took 53 s instead of 60.
FIRST = ("test_rotor_node.py", "test_readme.py", "test_identify_runs_unequal.py", "test_rotor_ross.py",
         "test_identify_runs.py", "test_sync.py", "test_sweep.py", "test_exact.py", "test_paper.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(FIRST)}
    items.sort(key=lambda it: rank.get(it.path.name, len(FIRST)))   # stable: the rest keep their order
