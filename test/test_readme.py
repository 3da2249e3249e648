"""Every command the README shows, run as written through the entry points
on PATH after sourcing install/setup.bash (scripts/setup.sh), in a scratch
folder; a command the README gains without a way to check it fails here.

Commands of tools this machine cannot have (the ros2 CLI, apt ROS) are
exempt: for each, the test named beside it does the same through rclpy,
as the README says."""
import os
import re
import shlex
import signal
import subprocess
import threading

from conftest import ROOT
import pytest

README = os.path.join(ROOT, "README.md")
pytestmark = pytest.mark.xdist_group("readme")   # one worker: one scratch folder

# command (its start) -> how it is checked: "run" (here, as written), "long"
# (started, its first output seen, stopped with SIGINT), "ci" (it is what
# .ci/run runs), or the test that does the same through rclpy
EXEMPT = {
    "ros2 run fracdamp_ros shaft_node --ros-args --params-file config/rotor.yaml":
        "test_rotor_node.py::run_up (the installed shaft_node, these parameters)",
    "python examples/run_up.py": "test_rotor_node.py::run_up (the example as written, against that plant)",
    "fracdamp analyze runs_up/": "test_rotor_node.py::test_run_up_analysed (fracdamp on PATH)",
    "scripts/test.sh": "ci",
    "source /opt/ros/jazzy/setup.bash": "an apt ROS machine: test_node.py::test_installed_layout",
    "mkdir -p ~/ws/src": "an apt ROS machine: conftest.py::install (colcon build of a copy)",
    "pip install mcap zstandard": "an apt ROS machine",
    "cd ~/ws && colcon build": "an apt ROS machine: conftest.py::install (colcon build of a copy)",
    "ros2 run fracdamp_ros shaft_node --ros-args --params-file install/": "test_node.py (the installed shaft_node)",
    "ros2 run fracdamp_ros fracdamp poles": "test_node.py::test_installed_layout (lib/fracdamp_ros/fracdamp)",
    "ros2 topic pub": "test_node.py::test_node_on_graph_and_force_pulse_matches_offline, "
                      "test_ros_system.py (base_excitation)",
    "ros2 param set": "test_node.py::test_parameter_change_takes_effect_and_bad_one_is_rejected",
    "ros2 service call": "test_node.py::test_services_answer_with_library_numbers",
    "ros2 run fracdamp_ros excite": "identify_runs.py::record_runs (the installed excite, follow mode)",
    "ros2 run fracdamp_ros shaft_node --ros-args --params-file config/shaft.yaml -p sync.mode:=lockstep":
        "test_closed_loop.py::test_lockstep_closed_loop_equals_the_offline_loop_and_repeats",
    "python examples/velocity_feedback.py": "test_closed_loop.py (the example as the controller)",
    "cat > rig.yaml": "run",
    "scripts/run.sh --params-file rig.yaml": "identify_runs.py::record_runs (the same plant, follow mode)",
    "ros2 run fracdamp_ros shaft_node --ros-args -p model:=twodof":
        "test_models.py::test_a_model_from_another_package_runs_in_the_node (the example installed, the "
        "installed shaft_node, these parameters)",
    "fracdamp identify runs/": "test_identify_runs_unequal.py::test_identify_cli_json_and_fix (fracdamp on PATH)",
}


def readme_commands():
    """The commands of the README's bash blocks (continuations joined) and
    its ``$ `` lines, in order."""
    text = open(README).read()
    cmds = []
    for lang, body in re.findall(r"```(\w*)\n(.*?)```", text, flags=re.S):
        if lang == "bash":
            joined = re.sub(r"\\\n\s*", " ", body)
            heredoc = None
            for line in joined.splitlines():
                if heredoc is not None:         # a here-document belongs to its command
                    cmds[-1] += "\n" + line
                    if line.strip() == heredoc:
                        heredoc = None
                    continue
                line = re.sub(r"\s+#.*$", "", line).strip()
                if line and not line.startswith("#"):
                    cmds.append(line)
                    m = re.search(r"<<'?(\w+)'?", line)
                    heredoc = m.group(1) if m else None
        elif lang == "":
            cmds += [line[2:].strip() for line in body.splitlines() if line.startswith("$ ")]
    return cmds


def how(cmd):
    for start, what in EXEMPT.items():
        if cmd.startswith(start):
            return what
    if cmd.startswith("scripts/run.sh") and "run.duration" not in cmd:
        return "long"
    return "run"


def test_every_readme_command_has_a_check():
    cmds = readme_commands()
    assert len(cmds) > 10
    for c in cmds:
        assert how(c), c
    ran = [c for c in cmds if how(c) in ("run", "long")]
    assert any(c.startswith("fracdamp ") for c in ran) and any(c.startswith("scripts/run.sh") for c in ran)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    os.symlink(os.path.join(ROOT, "scripts"), d / "scripts")
    os.symlink(os.path.join(ROOT, "examples"), d / "examples")
    os.symlink(os.path.join(ROOT, "config"), d / "config")
    return d


def _run_in(scratch, cmd, timeout=600):
    """``cmd`` as written, in a bash that has sourced scripts/setup.sh."""
    script = f". scripts/setup.sh >/dev/null && {cmd}"
    return subprocess.run(["bash", "-c", script], cwd=scratch, capture_output=True, text=True, timeout=timeout)


@pytest.mark.ros
@pytest.mark.parametrize("cmd", [c for c in readme_commands() if how(c) == "run" and not c.startswith(
    (". scripts/setup.sh", "fracdamp analyze runs/", "scripts/run.sh -p seismic"))])
def test_readme_command_runs_as_written(scratch, cmd):
    r = _run_in(scratch, cmd)
    assert r.returncode == 0, f"{cmd}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"


@pytest.mark.ros
def test_readme_walkthrough_run_record_analyse(scratch):
    """The walk-through: the plant records 3 s and stops, `fracdamp analyze`
    reads the file (commands exactly as the README shows them)."""
    cmds = readme_commands()
    run = next(c for c in cmds if c.startswith("scripts/run.sh -p seismic"))
    analyze = next(c for c in cmds if c.startswith("fracdamp analyze runs/"))
    for c in (run, ". scripts/setup.sh", analyze):
        r = _run_in(scratch, c)
        assert r.returncode == 0, f"{c}\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    out = shlex.split(analyze)[shlex.split(analyze).index("--out") + 1]
    assert "end-displacement samples" in r.stdout
    # the numbers, not only the exit codes: a run of its run.duration (a
    # file timed from 1970 gave 1.8e9 s and empty windows), every window
    # filled, each with a spectral peak
    import json
    run_s = float(re.search(r"run\.duration:=([0-9.]+)", run).group(1))
    summary = json.loads((scratch / out / "summary.json").read_text())["runs"][0]
    assert abs(summary["duration_s"] - run_s) < 0.1, summary["duration_s"]
    assert summary["windows"] and all(w["samples"] > 100 and w["peaks"] for w in summary["windows"])
    assert 0 < summary["settling_time_s"] < run_s
    # refusals change nothing: a second file that is not a run, windows past
    # the run or backwards, and identify given two files
    (scratch / "not.mcap").write_text("not an mcap file")
    for bad, word in (("fracdamp analyze runs/latest not.mcap --out refused1", "not.mcap"),
                      ("fracdamp analyze runs/latest --out refused2 --windows 100:200", "beyond the run"),
                      ("fracdamp analyze runs/latest --out refused3 --windows 5:1", "0 <= A < B"),
                      ("fracdamp identify runs/latest runs/latest", "identify fits one run, got 2")):
        r = _run_in(scratch, bad)
        assert r.returncode == 2 and word in r.stderr, (bad, r.stderr[-1000:])
    assert not any((scratch / f"refused{i}").exists() for i in (1, 2, 3))


@pytest.mark.ros
@pytest.mark.parametrize("cmd", [c for c in readme_commands() if how(c) == "long"])
def test_readme_long_running_command_starts_and_stops(scratch, cmd):
    """Started as written, its first output seen (the node is recording),
    stopped with SIGINT: exit 0 and a finished MCAP file."""
    proc = subprocess.Popen(["bash", "-c", f"exec {cmd}"], cwd=scratch, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    lines = []
    hang = threading.Timer(300, lambda: os.killpg(proc.pid, signal.SIGKILL))   # only a hang reaches it
    hang.start()
    try:
        for line in proc.stdout:
            lines.append(line)
            if "recording to" in line:
                break
        assert any("recording to" in x for x in lines), "".join(lines)
    finally:
        hang.cancel()
        os.killpg(proc.pid, signal.SIGINT)
        rc = proc.wait(timeout=120)
    assert rc == 0, "".join(lines)
