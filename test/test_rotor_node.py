"""`model: rotor` in the installed node, over DDS and through its MCAP
files (decoded by mcap_ros2): the shipped config/rotor.yaml at constant
speed, whose recorded orbit equals the exact unbalance response once the
start's transient has decayed; a run-up through the critical speeds driven
by examples/run_up.py (follow mode: the recording equals the library's run
of the same commands), analysed by `fracdamp analyze`; speed, torque and
bad commands on joint_commands."""
import json
import math
import os
import subprocess

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from rosutil import ROOT, _env, recorded, running_node, spin_until, stamp, start_node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from fracdamp_ros.models.rotor.physics import RotorModes, rotor_modes, unbalance_response  # noqa: E402
from fracdamp_ros.params import build_plant, defaults, layout, plant_config  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("rotor")]
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _config(install):
    return install / "fracdamp_ros" / "share" / "fracdamp_ros" / "config" / "rotor.yaml"


def _run(install, tmp_path, *params, ns, timeout=180):
    """The shipped rotor as a process to its run.duration; its MCAP file."""
    proc = start_node(install, tmp_path, *params, ns=ns, params_files=[_config(install)], shipped=False)
    try:
        assert proc.wait(timeout=timeout) == 0, f"the plant failed or hung; log in {tmp_path}"
    finally:
        if proc.poll() is None:
            proc.kill()
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 1, files
    return files[0]


def _library_plant(path):
    """The library's plant of the parameters a run recorded."""
    from fracdamp_ros.analysis.reader import RunFile
    params = RunFile(str(path)).params
    cfg = plant_config({**defaults(**layout(params)), **params})
    return build_plant(cfg), cfg


def _probes(path):
    msgs = recorded(path, "probes")
    t = np.array([m.ros_msg.header.stamp.sec + 1e-9 * m.ros_msg.header.stamp.nanosec for m in msgs])
    return t, np.array([m.ros_msg.position for m in msgs]), list(msgs[0].ros_msg.name)


@pytest.fixture(scope="module")
def steady(install, tmp_path_factory):
    """6 s at the shipped 150 rad/s, no inputs: as fast as it can."""
    tmp = tmp_path_factory.mktemp("rotor_steady")
    return _run(install, tmp, "real_time_factor:=0.0", "run.duration:=6.0", ns="/rotor_steady")


def test_constant_speed_orbit_equals_the_unbalance_response(steady):
    """The probes of the recording equal the library's rotor plant (the same
    parameters, 6000 steps) to 1e-9, and over the last second the orbit at
    the disk equals the exact steady unbalance response D(iΩ, Ω) q = F
    (frequency domain) to 2e-3 of its amplitude; the keyphasor wraps once
    per revolution."""
    t, rows, names = _probes(steady)
    assert names == ["px", "py", "keyphasor"]
    assert t.size == 6001 and np.allclose(np.diff(t), 1e-3, atol=1e-9)
    plant, cfg = _library_plant(steady)
    lib = plant.advance(6000).probes
    scale = np.abs(lib[:, :2]).max()
    assert np.abs(rows[1:, :2] - lib[:, :2]).max() <= 1e-9 * scale
    speed = cfg.rotor.speed
    assert speed == 150.0
    phi = np.unwrap(rows[:, 2])
    assert np.allclose(phi, speed * t, atol=1e-9)             # φ = Ω t, from the keyphasor
    assert np.sum(np.diff(rows[:, 2]) < 0) == math.floor(speed * 6.0 / (2 * math.pi))
    node = cfg.rotor.probes[0].node
    R = unbalance_response(plant.rotor, cfg.rotor.unbalances, [speed]).response[0]
    X, Y = R[4 * node], R[4 * node + 1]
    model = np.column_stack(((X * np.exp(1j * phi)).real, (Y * np.exp(1j * phi)).real))
    last = t >= 5.0
    err = np.abs(rows[last, :2] - model[last]).max() / max(abs(X), abs(Y))
    assert err < 2e-3, f"orbit off the steady unbalance response by {err:.2e} of its amplitude"


def test_rotor_topics_state_modes_and_markers(steady):
    """shaft_state names x_n, y_n, rx_n, ry_n and spin (φ in [0, 2π), Ω);
    eigenmodes carries the rotor's columns, equal to the library's modes at
    the running speed; bearing_forces is labelled per bearing and
    direction; the markers are the rotor in 3-D with disks, bearings and an
    orbit trail at each probe."""
    st = recorded(steady, "shaft_state")[-1].ros_msg
    assert st.name[:4] == ["x_0", "y_0", "rx_0", "ry_0"] and st.name[-1] == "spin" and len(st.name) == 4 * 13 + 1
    assert 0.0 <= st.position[-1] < 2 * math.pi and st.velocity[-1] == 150.0
    em = recorded(steady, "eigenmodes")
    assert len(em) == 1                                        # constant speed: solved once
    msg = em[0].ros_msg
    fields = msg.layout.dim[1].label.split(":")[1].split(",")
    assert fields == list(RotorModes.FIELDS)
    rows = np.array(msg.data).reshape(msg.layout.dim[0].size, len(fields))
    plant, cfg = _library_plant(steady)
    ref = rotor_modes(plant.rotor, 150.0, cfg.n_modal)
    assert np.allclose(rows[:, 0], ref.omega, rtol=1e-8)
    assert [{1.0: "forward", -1.0: "backward", 0.0: "mixed"}[w] for w in rows[:, 2]] == ref.whirl
    assert np.all(rows[:, fields.index("speed")] == 150.0)
    bf = recorded(steady, "bearing_forces")[-1].ros_msg
    assert bf.layout.dim[0].label == "bearing:left_x,left_y,right_x,right_y"
    mk = recorded(steady, "markers")[-1].ros_msg
    spaces = [m.ns for m in mk.markers]
    assert spaces.count("rotor") == 1 and spaces.count("disks") == 1 and spaces.count("bearings") == 2
    assert spaces.count("orbits") == 2
    trail = next(m for m in mk.markers if m.ns == "orbits")
    assert len(trail.points) > 10 and trail.colors[0].a < trail.colors[-1].a       # fading
    assert {round(p.x, 9) for p in trail.points} == {0.5}                          # at the probe


@pytest.fixture(scope="module")
def run_up(install, tmp_path_factory):
    """The README's run-up: the plant in follow mode, examples/run_up.py
    driving it (the two commands as the README shows them)."""
    tmp = tmp_path_factory.mktemp("rotor_run_up")
    proc = start_node(install, tmp, "sync.mode:=follow", "real_time_factor:=0.0", "run.duration:=8.0",
                      ns="/", params_files=[_config(install)], shipped=False)
    try:
        ex = subprocess.run(["python", os.path.join(ROOT, "examples", "run_up.py")], env=_env(install),
                            cwd=tmp, capture_output=True, text=True, timeout=180)
        assert ex.returncode == 0, ex.stdout + ex.stderr
        assert proc.wait(timeout=60) == 0, f"the plant failed or hung; log in {tmp}"
    finally:
        if proc.poll() is None:
            proc.kill()
    return next(tmp.glob("*.mcap")), ex.stdout


def test_run_up_follows_its_commands_as_the_library_does(run_up):
    """Ω(t) from shaft_state is the commanded ramp (150 → 350 from 0.5 s,
    → 100 from 4.5 s, at 100 rad/s²: continuous, never steeper), and the
    recorded probes equal the library's plant given the same speed commands
    at the same steps (follow mode: nothing depends on the machine)."""
    path, out = run_up
    assert "peak reading" in out
    st = recorded(path, "shaft_state")
    t = np.array([m.ros_msg.header.stamp.sec + 1e-9 * m.ros_msg.header.stamp.nanosec for m in st])
    w = np.array([m.ros_msg.velocity[-1] for m in st])
    expect = np.interp(t, [0, 0.5, 2.5, 4.5, 7.0, 8.0], [150, 150, 350, 350, 100, 100])
    assert np.abs(w - expect).max() < 1e-9
    plant, cfg = _library_plant(path)
    spin = plant.describe().joint_names.index("spin")
    got = []
    for k0, k1, target in ((0, 500, None), (500, 4500, 350.0), (4500, 8000, 100.0)):
        if target is not None:
            plant.command_joints([spin], ["velocity"], [target])
        got.append(plant.advance(k1 - k0).probes)
    lib = np.vstack(got)
    _t, rows, _n = _probes(path)
    assert np.abs(rows[1:, :2] - lib[:, :2]).max() <= 1e-9 * np.abs(lib[:, :2]).max()


def test_run_up_modes_follow_the_speed(run_up):
    """eigenmodes is solved again as the speed moves (recorded with the
    speed it is of), spanning the ramp, each equal to the library's modes
    at that speed.  How many solves fit in the run depends on the machine:
    the run goes as fast as it can (real_time_factor 0) and does not wait
    for the modes thread, so only "many" (10) is asserted, not one per 1 %."""
    path, _ = run_up
    em = recorded(path, "eigenmodes")
    speeds = []
    for m in em:
        msg = m.ros_msg
        rows = np.array(msg.data).reshape(msg.layout.dim[0].size, -1)
        speeds.append(rows[0, -1])
    assert len(set(speeds)) >= 10 and min(speeds) <= 101 and max(speeds) >= 346, sorted(set(speeds))
    plant, cfg = _library_plant(path)
    for i in (len(em) // 3, 2 * len(em) // 3):
        msg = em[i].ros_msg
        rows = np.array(msg.data).reshape(msg.layout.dim[0].size, -1)
        ref = rotor_modes(plant.rotor, rows[0, -1], cfg.n_modal)
        assert np.allclose(rows[:, 0], ref.omega, rtol=1e-8)


def test_run_up_analysed(run_up, install, tmp_path):
    """`fracdamp analyze` on the run-up: the 1x order's peak lies above the
    forward critical speed of the Campbell diagram (an acceleration delays
    it) by less than 15 %, the orbit, Bode and spectral-map figures are
    written, and at 350 rad/s once the transient of the criticals has decayed the tracked 1x
    amplitude is the steady unbalance response within 5 %."""
    path, _ = run_up
    out = tmp_path / "an"
    r = subprocess.run(["fracdamp", "analyze", str(path), "--out", str(out)], env=_env(install),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    s = json.load(open(out / "summary.json"))["runs"][0]
    crit = s["nearest_critical_rad_s"]
    assert 200 < crit < 260
    assert 0.0 < s["peak_vs_critical"] < 0.15, s
    for kind in ("orbit", "bode", "spectral_map"):
        assert (out / f"{path.stem}_{kind}.png").stat().st_size > 10_000
    assert "run-up peak at" in (out / "summary.txt").read_text()
    from fracdamp_ros.analysis.reader import open_run
    from fracdamp_ros.models.rotor.run import load, track_1x
    rec = load(open_run(str(path)))
    order = track_1x(rec)
    plant, cfg = _library_plant(path)
    far = (order.speed > 300) & (order.t > 3.8) & (order.t < 4.5)      # at 350 rad/s, the critical's transient gone
    node = cfg.rotor.probes[0].node
    R = unbalance_response(plant.rotor, cfg.rotor.unbalances, order.speed[far]).response
    model = np.abs(R[:, 4 * node])
    assert far.sum() >= 5
    assert np.all(np.abs(np.abs(order.phasor[far, 0]) / model - 1) < 0.05)


def _cmd(t, names, velocity=(), effort=()):
    m = JointState()
    m.header.stamp = stamp(t)
    m.name, m.velocity, m.effort = list(names), [float(v) for v in velocity], [float(e) for e in effort]
    return m


def test_torque_speed_parameter_and_bad_commands(install, tmp_path, ros):
    """In follow mode: a torque T on spin accelerates at T / I_p (the rotor's
    polar inertia) from its stamp to the next command's; a change of the
    rotor.speed parameter, made while the plant waits at 0.6 s, is a speed
    command from there, ramped at rotor.max_acceleration; a negative speed, a
    speed above rotor.max_speed, a velocity on x_6 and an unknown joint are
    rejected and counted, and change nothing; compute_eigenmodes answers
    with the modes of the speed reached."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from rosutil import call
    ns = "/rotor_cmd"
    with running_node(install, tmp_path, ros, "sync.mode:=follow", "real_time_factor:=0.0", "run.duration:=1.5",
                      ns=ns, params_files=[_config(install)], shipped=False) as proc:
        clock = []
        ros.create_subscription(Clock, "/clock", lambda m: clock.append(m.clock.sec + 1e-9 * m.clock.nanosec), 10)
        pub = ros.create_publisher(JointState, f"{ns}/joint_commands", RELIABLE)
        assert spin_until(ros, lambda: pub.get_subscription_count() > 0, 30), "no match (hang?)"
        for bad in (_cmd(0.1, ["spin"], velocity=[-5.0]), _cmd(0.1, ["spin"], velocity=[5000.0]),
                    _cmd(0.1, ["x_6"], velocity=[1.0]), _cmd(0.1, ["nope"], effort=[1.0])):
            pub.publish(bad)
        pub.publish(_cmd(0.2, ["spin"], effort=[2.0]))                 # 2 N m from 0.2 s
        pub.publish(_cmd(0.55, ["spin"], effort=[0.0]))                # no torque from 0.55 s
        pub.publish(_cmd(0.6, ["x_6"], effort=[0.0]))                  # covers the run to 0.6 s
        assert spin_until(ros, lambda: clock and clock[-1] >= 0.6 - 1e-6, 60), "the plant did not run to 0.6 s"
        from std_srvs.srv import Trigger
        eig = json.loads(call(ros, Trigger, f"{ns}/compute_eigenmodes").message)
        em_speed = eig["speed"]           # the modes of the present speed (within rotor.modes_speed_step)
        assert eig["search"]["complete"]              # every pole below its band (the argument principle)
        # the oscillator's poles are not the rotor's: no poles topic, no compute_poles
        services = {name for name, _types in ros.get_service_names_and_types()}
        assert f"{ns}/compute_eigenmodes" in services and f"{ns}/compute_poles" not in services
        assert not ros.get_publishers_info_by_topic(f"{ns}/poles")
        res = call(ros, SetParameters, f"{ns}/shaft/set_parameters",
                   SetParameters.Request(parameters=[Parameter("rotor.speed", value=100.0).to_parameter_msg()]))
        assert res.results[0].successful, res.results[0].reason
        pub.publish(_cmd(1.5, ["x_6"], effort=[0.0]))                  # covers the run to its end
        assert spin_until(ros, lambda: proc.poll() is not None, 120), "the plant did not reach run.duration"
    path = next(tmp_path.glob("*.mcap"))
    plant, cfg = _library_plant(path)
    accel = 2.0 / plant.rotor.polar_inertia
    sts = recorded(path, "shaft_state")
    t = np.array([m.ros_msg.header.stamp.sec + 1e-9 * m.ros_msg.header.stamp.nanosec for m in sts])
    w = np.array([m.ros_msg.velocity[-1] for m in sts])
    w06 = 150.0 + accel * 0.35
    torque = (t <= 0.6 + 1e-9)
    assert np.allclose(w[torque], 150.0 + accel * np.clip(t[torque] - 0.2, 0, 0.35), atol=1e-9)
    # the parameter, set while the plant waited at 0.6 s, acts from there: down at 100 rad/s² to 100
    later = t > 0.6 + 1e-9
    assert abs(w[later][0] - (w06 - 100.0 * (t[later][0] - 0.6))) < 1e-9
    assert np.all(np.diff(w[later]) <= 1e-9) and abs(w[-1] - 100.0) < 1e-9
    assert np.all(np.abs(np.diff(w[later])) <= 100.0 * 0.01 + 1e-9)
    assert w[later][0] <= w06 + 1e-9
    assert abs(em_speed - w06) <= 0.01 * w06 + 1e-9
    ref = rotor_modes(plant.rotor, em_speed, cfg.n_modal)
    assert [m["whirl"] for m in eig["modes"]] == ref.whirl
    assert np.allclose([m["omega"] for m in eig["modes"]], ref.omega, rtol=1e-8)
    diag = recorded(path, "diagnostics")[-1].ros_msg.status[0]
    values = {kv.key: kv.value for kv in diag.values}
    assert int(values["inputs_rejected"]) == 4


def test_lockstep_rotor_with_a_controller_equals_the_offline_loop(install, tmp_path, ros):
    """Lockstep: a controller answers every end_displacement sample (the
    end's x) with a force on x_12 against it, and from sample 100 on with a
    speed command of 250 rad/s too; 300 samples equal the library's loop of
    the same law (each answer acting over the sample's step), to 1e-9."""
    from geometry_msgs.msg import PointStamped
    ns = "/rotor_lock"
    gain, n = 2e5, 300

    def law(k, x):
        names, effort, velocity = ["x_12"], [-gain * x], []
        if k >= 100:
            names, effort, velocity = ["x_12", "spin"], [-gain * x, float("nan")], [float("nan"), 250.0]
        return names, effort, velocity

    with running_node(install, tmp_path, ros, "sync.mode:=lockstep", "real_time_factor:=0.0",
                      f"run.duration:={n * 1e-3}", ns=ns, params_files=[_config(install)], shipped=False) as proc:
        pub = ros.create_publisher(JointState, f"{ns}/joint_commands", RELIABLE)
        answered = set()

        def on_sample(m):
            k = int(round((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec) / 1e-3))
            if k in answered:
                return                        # a republished pending sample
            answered.add(k)
            names, effort, velocity = law(k, m.point.y)
            cmd = JointState(name=names, effort=effort, velocity=velocity)
            cmd.header.stamp = m.header.stamp
            pub.publish(cmd)

        ros.create_subscription(PointStamped, f"{ns}/end_displacement", on_sample, RELIABLE)
        assert spin_until(ros, lambda: proc.poll() is not None, 120), "the lockstep run did not end (hang?)"
        ros.destroy_publisher(pub)
    path = next(tmp_path.glob("*.mcap"))
    ends = np.array([m.ros_msg.point.y for m in recorded(path, "end_displacement")])
    plant, _cfg = _library_plant(path)
    joints = plant.describe().joint_names
    ref = [plant.end_displacement[0]]
    for k in range(n):
        names, effort, velocity = law(k, ref[-1])
        idx = [joints.index(x) for x in names]
        kinds = ["velocity" if v == v else "effort" for v in (velocity or [float("nan")] * len(names))]
        vals = [v if kd == "velocity" else e for kd, e, v in zip(kinds, effort, velocity or effort)]
        plant.command_joints(idx, kinds, vals)
        ref.append(plant.advance(1).end_displacement[0, 0])
    assert ends.size == n + 1
    np.testing.assert_allclose(ends, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    free, _ = _library_plant(path)
    assert np.abs(free.advance(n).end_displacement[:, 0] - ref[1:]).max() > 1e-2 * np.abs(ref).max()   # it acted


def test_a_bare_rotor_without_disks_unbalances_or_probes(install, tmp_path):
    """model rotor with none of the lists (their defaults, empty): it runs
    to its run.duration and records (its markers without orbit trails, its
    probes message the keyphasor alone), with the rotor.speed of the file
    at every sample; `fracdamp analyze` refuses it with the reason and
    leaves no output folder."""
    cfg = tmp_path / "bare.yaml"
    cfg.write_text("/**/shaft:\n  ros__parameters:\n    model: rotor\n    rotor: {speed: 80.0}\n"
                   "    end_displacement_rate: 1000.0\n")
    proc = start_node(install, tmp_path, "real_time_factor:=0.0", "run.duration:=0.3", ns="/bare",
                      params_files=[cfg], shipped=False)
    assert proc.wait(timeout=120) == 0, f"log in {tmp_path}"
    path = next(tmp_path.glob("*.mcap"))
    pr = recorded(path, "probes")
    assert len(pr) == 301 and all(list(m.ros_msg.name) == ["keyphasor"] for m in pr)
    assert all(m.ros_msg.velocity[-1] == 80.0 for m in recorded(path, "shaft_state"))
    assert {m.ns for msg in recorded(path, "markers") for m in msg.ros_msg.markers} == {"rotor", "bearings"}
    out = tmp_path / "an"
    r = subprocess.run(["fracdamp", "analyze", str(path), "--out", str(out)], env=_env(install),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "no probes" in r.stderr and not out.exists(), r.stderr


def test_run_up_example_against_a_free_real_time_plant(install, tmp_path, ros):
    """examples/run_up.py against a free plant on the system clock: its
    commands go unstamped as their times come on the plant's clock (acting
    at once: where a busy machine keeps the plant behind the wall clock, later
    in its own time); what holds at any machine speed: the rotor reaches 350 rad/s and comes back
    to 100, never faster than the drive's 100 rad/s² (in plant time)."""
    import signal

    from rosutil import _stop
    proc = start_node(install, tmp_path, ns="/", params_files=[_config(install)], shipped=False)
    try:
        ex = subprocess.run(["python", os.path.join(ROOT, "examples", "run_up.py")], env=_env(install),
                            cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert ex.returncode == 0 and "system clock" in ex.stdout, ex.stdout + ex.stderr
        # a plant behind the wall clock (a busy machine) takes the last commands later in its own time
        last = []
        sub = ros.create_subscription(JointState, "/shaft_state", lambda m: last.append(m.velocity[-1]), RELIABLE)
        assert spin_until(ros, lambda: last and abs(last[-1] - 100.0) < 1e-9, 300), "the coast-down never ended (hang?)"
        ros.destroy_subscription(sub)
    finally:
        rc = _stop(proc, signal.SIGINT)           # the run-up is done: Ctrl-C finishes the MCAP
    assert rc == 0, f"log in {tmp_path}"
    st = recorded(next(tmp_path.glob("*.mcap")), "shaft_state")
    t = np.array([m.ros_msg.header.stamp.sec + 1e-9 * m.ros_msg.header.stamp.nanosec for m in st])
    w = np.array([m.ros_msg.velocity[-1] for m in st])
    assert abs(w.max() - 350.0) < 1e-9 and abs(w[-1] - 100.0) < 1e-9
    assert np.all(np.abs(np.diff(w)) <= 100.0 * np.diff(t) + 1e-4)       # (stamps on the system clock: ~1e-8 s)


def test_a_rotor_file_in_the_node(install, tmp_path):
    """``rotor.file``: the shipped stepped, bored Timoshenko rotor with its
    fractional bearings runs in the node (sim time, 300 rad/s, 1 s): its
    probes carry the file's names and equal the library's plant of the
    recorded parameters (the same file) to 1e-9; its bearings' forces the
    file's bearing names."""
    rotor_file = os.path.join(ROOT, "examples", "rotors", "stepped.yaml")
    cfg = tmp_path / "file.yaml"
    cfg.write_text("/**/shaft:\n  ros__parameters:\n    model: rotor\n"
                   f"    rotor: {{speed: 300.0, file: {rotor_file}}}\n    end_displacement_rate: 1000.0\n")
    proc = start_node(install, tmp_path, "real_time_factor:=0.0", "run.duration:=1.0", ns="/rfile",
                      params_files=[cfg], shipped=False)
    assert proc.wait(timeout=120) == 0, f"log in {tmp_path}"
    path = next(tmp_path.glob("*.mcap"))
    t, rows, names = _probes(path)
    assert names == ["px", "keyphasor"] and t.size == 1001
    plant, pcfg = _library_plant(path)
    assert pcfg.bearing_names == ("drive_end", "free_end") and pcfg.geometry.shear
    lib = plant.advance(1000).probes
    scale = np.abs(lib[:, :1]).max()
    assert scale > 0 and np.abs(rows[1:, :1] - lib[:, :1]).max() <= 1e-9 * scale
    forces = recorded(path, "bearing_forces")
    assert forces and "drive_end" in str(forces[-1].ros_msg)
