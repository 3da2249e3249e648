"""Benchmark of live bearing changes on the running plant (a separate
process over DDS, default config, MCAP off): late ticks caused by bursts of
`bearing_left.{alpha,c}` changes, and how long the burst took to be
answered.  The new system is built off the simulation thread and swapped in
at a step boundary; `bearing_swap_ms` is the time the swap holds the lock.

    python bench/bench_bearing_changes.py       # writes bench/results_bearing_changes.json
"""
from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from installed import NODE_EXE, SHAFT_CONFIG, spin_for  # noqa: E402
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
import rclpy  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def burst(node, cli, vals, changes, gap):
    late0 = int(vals["late_ticks"])
    t0 = time.monotonic()
    for i in range(changes):
        name, v = ("bearing_left.alpha", 0.5 + 0.04 * (i % 10)) if i % 2 == 0 else ("bearing_left.c", 50.0 + 10 * i)
        req = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=v))])
        f = cli.call_async(req)
        while not f.done():
            rclpy.spin_once(node, timeout_sec=0.01)
        spin_for(node, gap, 0.01)
    answered = time.monotonic() - t0
    spin_for(node, 2.5)                     # the next diagnostics
    return {"changes": changes, "gap_s": gap, "late_ticks": int(vals["late_ticks"]) - late0,
            "answered_in_s": answered, "bearing_swap_ms": float(vals.get("bearing_swap_ms", "nan"))}


def quiet(node, vals, seconds):
    """Late ticks over ``seconds`` without a change: the machine's own rate,
    beside which a burst's count is read."""
    late0 = int(vals["late_ticks"])
    spin_for(node, seconds + 2.5)            # and the next diagnostics, as a burst waits
    return {"changes": 0, "seconds": seconds, "late_ticks": int(vals["late_ticks"]) - late0}


def storm(node, cli, n=200, seconds=2.0, invalid_every=10):
    """n sets in ``seconds`` from one deep client, each changing k, c and α
    of both bearings (every ``invalid_every``-th with α = 1.5, refused):
    when the last answer came after the last request, how many were
    answered, and the bearings' α against the last valid set's."""
    def value(x):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(x))
    futures, last_valid = [], None
    t0 = time.monotonic()
    for i in range(n):
        alpha = 1.5 if i % invalid_every == invalid_every - 1 else 0.5 + 0.002 * i
        if alpha <= 1.0:
            last_valid = alpha
        req = SetParameters.Request(parameters=[Parameter(name=f"bearing_{side}.{q}", value=value(v))
                                                for side in ("left", "right")
                                                for q, v in (("k", 1e4 + 10 * i), ("c", 50.0 + i), ("alpha", alpha))])
        futures.append(cli.call_async(req))
        end = t0 + (i + 1) * seconds / n
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=max(0.0, min(0.005, end - time.monotonic())))
    t_last_request = time.monotonic()
    deadline = t_last_request + 120
    while time.monotonic() < deadline and not all(f.done() for f in futures):
        rclpy.spin_once(node, timeout_sec=0.01)
    t_answers = time.monotonic() - t_last_request
    answered = sum(f.done() for f in futures)
    verdicts = [all(r.successful for r in f.result().results) for f in futures if f.done()]
    return {"sets": n, "over_s": seconds, "answered": answered, "last_answer_after_last_request_s": t_answers,
            "refused": verdicts.count(False), "expected_refused": n // invalid_every, "last_valid_alpha": last_valid}


def main():
    exe, cfg = NODE_EXE, SHAFT_CONFIG
    proc = subprocess.Popen([exe, "--ros-args", "--params-file", cfg, "-r", "__ns:=/bc", "-p", "mcap.enabled:=false"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node("bench_bearing_changes")
    vals = {}

    def on_diag(m):
        for s in m.status:
            if s.hardware_id == "/bc/shaft":
                vals.update({kv.key: kv.value for kv in s.values})
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    cli = node.create_client(SetParameters, "/bc/shaft/set_parameters",
                             qos_profile=QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    assert cli.wait_for_service(timeout_sec=30)
    spin_for(node, 5)
    res = {"date": time.strftime("%Y-%m-%d"), "runs": [burst(node, cli, vals, 10, 0.5)]}
    # the case, three times, each beside a quiet window of the same length
    tens, quiets = [], []
    for _ in range(3):
        tens.append(burst(node, cli, vals, 10, 0.3))
        quiets.append(quiet(node, vals, tens[-1]["answered_in_s"]))
    res["runs"] += tens + [burst(node, cli, vals, 50, 0.1)]
    res["ten_at_0.3s"] = {"late_ticks": [r["late_ticks"] for r in tens],
                          "quiet_late_ticks": [q["late_ticks"] for q in quiets],
                          "median": statistics.median(r["late_ticks"] for r in tens),
                          "quiet_median": statistics.median(q["late_ticks"] for q in quiets)}
    for r in res["runs"]:
        print(json.dumps(r), flush=True)
    print(json.dumps(res["ten_at_0.3s"]), flush=True)
    st = storm(node, cli)
    get = node.create_client(GetParameters, "/bc/shaft/get_parameters")
    assert get.wait_for_service(timeout_sec=30)
    f = get.call_async(GetParameters.Request(names=["bearing_left.alpha", "bearing_right.alpha"]))
    while not f.done():
        rclpy.spin_once(node, timeout_sec=0.01)
    st["final_alpha"] = [v.double_value for v in f.result().values]
    late0 = int(vals["late_ticks"])
    spin_for(node, 2.5)
    st["late_ticks_after"] = int(vals["late_ticks"]) - late0
    res["storm"] = st
    print(json.dumps(st), flush=True)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    with open(os.path.join(ROOT, "bench", "results_bearing_changes.json"), "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
