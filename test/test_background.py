"""The background job that keeps the eigenmodes current (no ROS needed)."""
import threading

from fracdamp_ros.background import LatestJob


def test_burst_coalesces_to_the_last_submission_and_waiters_see_it():
    gate, started = threading.Event(), threading.Event()
    seen = []

    def work(x):
        started.set()
        gate.wait(5)
        seen.append(x)
        if x == "bad":
            raise ValueError("no modes")
        return x * 2

    job = LatestJob(work)
    job.submit(1)                    # starts at once, held at the gate
    assert started.wait(5)
    for x in range(2, 10):
        gen = job.submit(x)          # queued: each replaces the one before
    assert not job.ready(gen)
    gate.set()
    assert job.wait(gen, timeout=5)
    assert seen == [1, 9] and job.result() == (18, None)
    gen = job.submit("bad")
    assert job.wait(gen, timeout=5)
    value, err = job.result()
    assert value is None and isinstance(err, ValueError)
    job.close()
