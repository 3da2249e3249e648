"""Helpers for the tests that start the installed plant as a separate
process.  rclpy and the message packages are imported where they are used,
so that a pure test may import this module where rclpy is not installed."""
import contextlib
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def stamp(t: float):
    """A builtin_interfaces/Time of ``t`` seconds (ns exact)."""
    from builtin_interfaces.msg import Time
    sec, ns = divmod(int(round(t * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=ns)


def recorded(path, topic):
    """The messages of ``topic`` (by the end of its channel name) in one MCAP
    file, decoded by mcap_ros2 (an independent reader), in log-time order."""
    from mcap_ros2.reader import read_ros2_messages
    return [m for m in read_ros2_messages(str(path)) if m.channel.topic.endswith("/" + topic)]


def _env(install):
    env = dict(os.environ)
    site = [str(p) for p in (install / "fracdamp_ros" / "lib").glob("python*/site-packages")]
    env["PYTHONPATH"] = os.pathsep.join(site + [env.get("PYTHONPATH", "")])
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(install / "fracdamp_ros"), sys.prefix])
    env["PYTHONUNBUFFERED"] = "1"
    # the entry points on PATH, as after sourcing install/setup.bash
    env["PATH"] = os.pathsep.join([str(install / "fracdamp_ros" / "bin"), env.get("PATH", "")])
    return env


def start_node(install, tmp_path, *params, ns="/rig", params_files=(), remaps=(), exe="shaft_node",
               shipped=True):
    """The installed plant as a process: the shipped config/shaft.yaml
    (unless ``shipped`` is False), then ``params_files``, then ``params``."""
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / exe
    cfg = install / "fracdamp_ros" / "share" / "fracdamp_ros" / "config" / "shaft.yaml"
    args = [str(exe), "--ros-args"] + (["--params-file", str(cfg)] if shipped else [])
    for f in params_files:
        args += ["--params-file", str(f)]
    args += ["-r", f"__ns:={ns}", "-p", f"mcap.directory:={tmp_path}"]
    for r in remaps:
        args += ["-r", r]
    for p in params:
        args += ["-p", p]
    log = open(tmp_path / f"node{ns.replace('/', '_')}.log", "w")
    return subprocess.Popen(args, env=_env(install), stdout=log, stderr=subprocess.STDOUT)


def spin_until(node, pred, timeout=15.0):
    import rclpy
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
        if pred():
            return True
    return False


def call(node, srv_type, name, req=None, timeout=15.0):
    cli = node.create_client(srv_type, name)
    assert cli.wait_for_service(timeout_sec=timeout), f"{name} not available"
    fut = cli.call_async(req if req is not None else srv_type.Request())
    assert spin_until(node, fut.done, timeout)
    node.destroy_client(cli)
    return fut.result()




class Diag:
    """Latest /diagnostics values of one plant."""

    def __init__(self, ros, hw):
        from diagnostic_msgs.msg import DiagnosticArray
        self.values, self.level, self.message = {}, None, ""
        self.sub = ros.create_subscription(DiagnosticArray, "/diagnostics", self._cb, 10)
        self.hw = hw

    def _cb(self, m):
        for s in m.status:
            if s.hardware_id == self.hw:
                self.values = {kv.key: kv.value for kv in s.values}
                lvl = s.level
                self.level = lvl if isinstance(lvl, int) else ord(lvl)   # byte field
                self.message = s.message


def _wait_up(ros, ns, proc=None, timeout=60):
    """Until the plant in ``ns`` is on the graph, or ``proc`` has already
    finished (a short sim-time run can be over before discovery sees it)."""
    up = lambda: ("shaft", ns) in ros.get_node_names_and_namespaces()  # noqa: E731
    assert spin_until(ros, lambda: up() or (proc is not None and proc.poll() is not None), timeout), (
        f"the plant in {ns} is not on the graph after {timeout} s (hang?)")


def _stop(proc, sig=signal.SIGTERM):
    if proc.poll() is None:
        proc.send_signal(sig)
    return proc.wait(timeout=20)


def follow_runs(install, ros, runs, timeout=600):
    """Follow plants in sim time (``sync.mode: follow``), each driven by its
    `excite` in sim time, side by side, each pair on a clock of its own
    (/clock remapped into its namespace: sim-time clocks in one domain would
    mix); the plants stop themselves at run.duration.  ``runs``: (directory,
    namespace, plant parameters, excite parameters) each; returns their
    MCAP files.  ``timeout``: a deadline only a hang reaches."""
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "excite"
    procs = []
    try:
        for d, ns, plant, _excite in runs:
            procs.append(start_node(install, d, "sync.mode:=follow", "real_time_factor:=0.0", *plant, ns=ns,
                                    remaps=[f"/clock:={ns}/clock"]))
        for p, (_d, ns, _plant, _excite) in zip(procs, runs):
            _wait_up(ros, ns, p)
        excites = [subprocess.Popen([str(exe), "--ros-args", "-r", f"__ns:={ns}", "-r", f"/clock:={ns}/clock",
                                     "-p", "use_sim_time:=true"] + [a for x in excite for a in ("-p", x)],
                                    env=_env(install), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
                   for _d, ns, _plant, excite in runs]
        for e in excites:
            assert e.wait(timeout=timeout) == 0, e.stderr.read()
        for p in procs:
            p.wait(timeout=timeout)
    finally:
        rcs = [_stop(p) for p in procs]
    assert rcs == [0] * len(procs), rcs
    return [next(d.glob("*.mcap")) for d, _ns, _plant, _excite in runs]


def step_response(ros, ns, frame_id, force, n):
    """Send a held force to the plant in ``ns`` and return its end
    displacement at each of the n steps from the first one that saw it, as
    (j, value) for every sample received (keyed by the stamps, in ms)."""
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    samples = {}

    def on_end(m):
        samples[round((m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec) * 1000)] = m.point.y
    sub = ros.create_subscription(PointStamped, f"{ns}/end_displacement", on_end,
                                  QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE))
    pub = ros.create_publisher(WrenchStamped, f"{ns}/force", 10)
    assert spin_until(ros, lambda: pub.get_subscription_count() > 0 and len(samples) > 20, 20)
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    msg.wrench.force.y = force
    pub.publish(msg)
    assert spin_until(ros, lambda: any(v != 0.0 for v in samples.values()), 10)
    k1 = min(k for k, v in samples.items() if v != 0.0)
    assert spin_until(ros, lambda: max(samples) > k1 + n, 10)
    ros.destroy_subscription(sub)
    ros.destroy_publisher(pub)
    return [(j, samples[k1 + j]) for j in range(n) if (k1 + j) in samples]


@contextlib.contextmanager
def running_node(install, tmp_path, ros, *params, ns="/rig", stop_signal=signal.SIGTERM,
                 expect_rc=0, params_files=(), exe="shaft_node", shipped=True):
    """The installed plant in ``ns``, up on the graph; stopped on exit (its
    exit code checked against ``expect_rc``)."""
    proc = start_node(install, tmp_path, *params, ns=ns, params_files=params_files, exe=exe, shipped=shipped)
    try:
        _wait_up(ros, ns, proc)
        yield proc
    finally:
        rc = _stop(proc, stop_signal)
    assert rc == expect_rc, f"{ns}: exit code {rc}; log: {tmp_path}"
