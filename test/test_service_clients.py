"""Why a burst of default-QoS service clients can miss answers, shown over
DDS: rmw_fastrtps delivers every response of a service to every client's
response reader, each keeping its newest `depth` (10 by default), so a
client that has not yet taken its answer loses it when enough other
clients' answers arrive.  The server cannot aim a response at one reader;
a client whose depth is at least the number of concurrent callers gets
its answer (the README says so)."""
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosutil import running_node, spin_until  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.xdist_group("service_clients")]


def _quiet_client_answered(ns, depth, others=10):
    """A client of ``depth`` calls and does not spin while ``others``
    default clients call and take their answers; then it spins."""
    quiet, busy = rclpy.create_node(f"quiet_{depth}"), rclpy.create_node(f"busy_{depth}")
    try:
        q = quiet.create_client(Trigger, f"{ns}/compute_poles",
                                qos_profile=QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE))
        cs = [busy.create_client(Trigger, f"{ns}/compute_poles") for _ in range(others)]
        assert q.wait_for_service(timeout_sec=30) and all(c.wait_for_service(timeout_sec=30) for c in cs)
        fq = q.call_async(Trigger.Request())
        # its answer comes into its reader (taken only when it spins); an
        # answer already sent cannot be recalled, so waiting is the condition
        time.sleep(0.5)
        fs = [c.call_async(Trigger.Request()) for c in cs]
        assert spin_until(busy, lambda: all(f.done() for f in fs), 30), "the others were not answered (hang?)"
        time.sleep(0.5)                                # their answers reach the quiet reader too
        return spin_until(quiet, fq.done, 5)
    finally:
        quiet.destroy_node()
        busy.destroy_node()


def test_a_shallow_client_loses_its_answer_to_others_and_a_deep_one_does_not(install, tmp_path, ros):
    with running_node(install, tmp_path, ros, "mcap.enabled:=false", ns="/svc"):
        assert not _quiet_client_answered("/svc", depth=2)
        assert _quiet_client_answered("/svc", depth=100)
