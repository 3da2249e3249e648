"""Helpers for the tests that start the installed plant as a separate process."""
import os
import subprocess
import sys
import time

import rclpy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _env(install):
    env = dict(os.environ)
    site = [str(p) for p in (install / "fracdamp_ros" / "lib").glob("python*/site-packages")]
    env["PYTHONPATH"] = os.pathsep.join(site + [env.get("PYTHONPATH", "")])
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(install / "fracdamp_ros"), sys.prefix])
    env["PYTHONUNBUFFERED"] = "1"
    return env


def start_node(install, tmp_path, *params, ns="/rig"):
    exe = install / "fracdamp_ros" / "lib" / "fracdamp_ros" / "shaft_node"
    cfg = install / "fracdamp_ros" / "share" / "fracdamp_ros" / "config" / "shaft.yaml"
    args = [str(exe), "--ros-args", "--params-file", str(cfg), "-r", f"__ns:={ns}",
            "-p", f"mcap.directory:={tmp_path}"]
    for p in params:
        args += ["-p", p]
    log = open(tmp_path / f"node{ns.replace('/', '_')}.log", "w")
    return subprocess.Popen(args, env=_env(install), stdout=log, stderr=subprocess.STDOUT)


def spin_until(node, pred, timeout=15.0):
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


