"""What a user meets first, through the installed entry points as a
separate process: `--help`, parameter files that rcl cannot parse, excite
with no plant, and a free real-time recording whose every message is
logged inside the run (never at the epoch)."""
import subprocess

import pytest
from rosutil import _env, recorded, start_node

pytestmark = pytest.mark.ros


def _exe(install, name):
    return str(install / "fracdamp_ros" / "lib" / "fracdamp_ros" / name)


@pytest.mark.parametrize("name,word", [("shaft_node", "usage"), ("shaft_lifecycle_node", "usage"),
                                       ("excite", "wait_timeout")])
def test_every_executable_answers_help_and_does_not_start(install, name, word):
    r = subprocess.run([_exe(install, name), "--help"], env=_env(install), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and word in r.stdout, (r.stdout, r.stderr)
    assert "recording to /" not in r.stdout + r.stderr and "model=" not in r.stderr     # it did not start


@pytest.mark.parametrize("text,says", [("/**/shaft:\n  ros__parameters:\n    k: [1,\n", "not valid YAML (line"),
                                       ("/**/shaft:\n  ros__parameters:\n    k:\n", "No value"),
                                       ("- 1\n- 2\n", "expected a mapping"),
                                       (None, "no such file")])
def test_a_parameter_file_rcl_cannot_parse_is_one_line_and_exit_2(install, tmp_path, text, says):
    f = tmp_path / "p.yaml"
    if text is not None:
        f.write_text(text)
    r = subprocess.run([_exe(install, "shaft_node"), "--ros-args", "--params-file", str(f)], env=_env(install),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    ours = [x for x in r.stderr.splitlines() if x.startswith("shaft_node:")]
    assert len(ours) == 1 and str(f) in ours[0] and says in ours[0], r.stderr
    assert "Traceback" not in r.stderr


def test_excite_with_no_plant_says_it_waits_and_gives_up(install, tmp_path):
    r = subprocess.run([_exe(install, "excite"), "--ros-args", "-r", "__ns:=/nobody", "-p", "wait_timeout:=3.0"],
                       env=_env(install), capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "waiting for a plant subscribed to /nobody/force" in r.stdout + r.stderr
    assert "gave up waiting for a plant subscribed to /nobody/force after wait_timeout = 3 s" in r.stderr


def test_a_free_real_time_recording_is_logged_inside_the_run(install, tmp_path):
    """Real time on the system clock (the default run): the latched poles
    and eigenmodes are logged at the run's start, not at 0 (a file that
    began in 1970); every message of every channel lies within the run."""
    from mcap.reader import make_reader
    proc = start_node(install, tmp_path, "run.duration:=1.5", ns="/rt")
    assert proc.wait(timeout=120) == 0, (tmp_path / "node_rt.log").read_text()
    path = next(tmp_path.glob("*.mcap"))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        stats = summary.statistics
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        times = {}
        for _schema, channel, message in reader.iter_messages():
            times.setdefault(channel.topic, []).append(message.log_time * 1e-9)
    ends = times["/rt/end_displacement"]
    start, end = min(ends), max(ends)
    assert 1.4 < end - start < 1.6
    for topic in ("/rt/poles", "/rt/eigenmodes"):
        assert topic in times and all(start - 1.0 <= t <= end for t in times[topic]), (topic, times.get(topic), start)
    assert all(start - 1.0 <= t <= end + 1.0 for ts in times.values() for t in ts)
    assert (stats.message_end_time - stats.message_start_time) * 1e-9 < 5.0
    # rosbag2's own record (what `ros2 bag info` reads from an MCAP file): its counts are the file's
    import yaml
    bag = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
    assert bag["storage_identifier"] == "mcap" and bag["message_count"] == stats.message_count
    counts = {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()}
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]} == counts
    assert bag["starting_time"]["nanoseconds_since_epoch"] == stats.message_start_time
    poles = recorded(path, "poles")
    assert poles and abs(poles[0].ros_msg.layout.dim[0].size) >= 1       # decoded by an independent reader


def test_sourcing_setup_changes_no_shell_option_and_the_venv_imports_the_package(tmp_path):
    """`. scripts/setup.sh` in an interactive shell: no `set -e` left behind
    (the README's failing example must not close the terminal), ROS_DISTRO
    set for ros2cli; and the venv's Python imports the package without
    sourcing anything."""
    import os
    import sys

    from conftest import ROOT
    script = ('. scripts/setup.sh >/dev/null 2>&1; echo "rc=$?"; set -o | grep -E "^(errexit|pipefail)"; '
              'fracdamp poles --alpha 1.5 >/dev/null 2>&1; echo "after=$?"; echo "distro=$ROS_DISTRO"')
    r = subprocess.run(["bash", "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=600)
    out = r.stdout
    assert "rc=0" in out and "after=2" in out and "distro=jazzy" in out, (out, r.stderr)
    assert all(line.split()[-1] == "off" for line in out.splitlines() if line.startswith(("errexit", "pipefail")))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    venv_python = os.path.join(ROOT, ".venv", "bin", "python")
    exe = venv_python if os.path.exists(venv_python) else sys.executable
    r = subprocess.run([exe, "-c", "import fracdamp_ros.models.rotor.physics, fracdamp_ros; "
                        "print(fracdamp_ros.__file__)"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_the_drive_plant_example_on_its_first_run(install, tmp_path, ros):
    """examples/drive_plant.py beside a plant just started: it waits for both
    directions of discovery (it used to take max() of no samples), then
    drives the pulse, changes a bearing and reads the modes."""
    import os
    import sys

    from conftest import ROOT
    from rosutil import running_node
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns="/drive"):
        r = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "drive_plant.py"), "--ros-args",
                            "-r", "__ns:=/drive"], env=_env(install), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "end displacement during the pulse: max" in r.stdout and "mode 1:" in r.stdout, r.stdout
    assert "parameter change: [(True" in r.stdout, r.stdout
