"""The node's /diagnostics status built from fakes (no DDS): the run's
counters only grow across a change of pacing (a clock switch, a lifecycle
transition brings a new schedule with counts of its own), and a pacing
that waits says what for."""
import threading
from types import SimpleNamespace

import pytest

pytest.importorskip("diagnostic_msgs")
from fracdamp_ros.ros.diagnostics import Diagnostics  # noqa: E402

STATS = {"ticks": 0, "steps": 0, "step_cost_us": 0.0, "swap_ms": 0.0, "rejected": 0, "divergences": 0,
         "lost": 0, "sync_timeouts": 0}


def _sim(pacing):
    return SimpleNamespace(
        lock=threading.Lock(), stats=dict(STATS), pacing=pacing, paused_reason="",
        inputs=SimpleNamespace(counts={"applied": 0, "superseded": 0, "late": 0, "received": 0}),
        plant=SimpleNamespace(t=0.0, history_info=lambda: {"kind": "soe", "size_per_bearing": 1, "bytes": 8,
                                                            "error_bound_N": 0.0}),
        clock=SimpleNamespace(run_time=lambda t: t), stamp_now=lambda: 0.0, params={"sync.mode": "free"},
        out=SimpleNamespace(recorder=None))


def _schedule(late, stall):
    return SimpleNamespace(late_ticks=late, late_wakes=late, stall_s=stall, behind=lambda now: False)


def _values(d):
    _t, st = d.status()
    return st, {kv.key: kv.value for kv in st.values}


def test_counters_only_grow_across_a_new_pacing():
    first = SimpleNamespace(schedule=_schedule(53, 0.4), waiting="")
    sim = _sim(first)
    d = Diagnostics(sim, "/uc/shaft")
    _st, v = _values(d)
    assert int(v["late_ticks"]) == 53
    sim.pacing = SimpleNamespace(schedule=_schedule(0, 0.0), waiting="")     # use_sim_time switched: a new schedule
    st, v = _values(d)
    assert int(v["late_ticks"]) == 53 and float(v["stall_s"]) == 0.4
    assert "-53" not in st.message and "late ticks" not in st.message          # nothing new, nothing negative
    sim.pacing.schedule.late_ticks = 4
    st, v = _values(d)
    assert int(v["late_ticks"]) == 57 and "4 late ticks in the last second" in st.message
    sim.pacing = SimpleNamespace(waiting="")                                   # held (lifecycle): no schedule
    _st, v = _values(d)
    assert int(v["late_ticks"]) == 57


def test_a_waiting_pacing_says_what_for():
    sim = _sim(SimpleNamespace(schedule=None, waiting="waiting for /clock (use_sim_time: true and no clock received)"))
    st, _v = _values(Diagnostics(sim, "/s/shaft"))
    assert st.level == st.WARN and "waiting for /clock" in st.message
