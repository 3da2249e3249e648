"""The node's /diagnostics status (1 Hz, on the steady clock): one
DiagnosticStatus named ``fracdamp_ros`` + the node's full name, its level
and message from what is wrong, and the figures of the run as key/values."""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

PREFIX = "fracdamp_ros"   # status name: PREFIX + the node's full name


class Diagnostics:
    """Built on the executor from a snapshot of the simulation taken under its lock."""

    def __init__(self, sim, fqn: str):
        self.sim, self.fqn = sim, fqn
        self._t0, self._sim0, self._late = time.monotonic(), 0.0, 0
        self._start = time.monotonic()
        # a new pacing (a clock switch, a lifecycle transition) brings a new
        # schedule with its own counts: the run's counts are the ones before it
        # plus its own, so that they only grow over a run
        self._sched = None
        self._before = {"late_ticks": 0, "late_wakes": 0, "stall_s": 0.0}

    def restart(self) -> None:
        """The run starts now (run-average real-time factor from here)."""
        self._start = time.monotonic()

    def _snapshot(self):
        sim = self.sim
        with sim.lock:
            s = dict(sim.stats)
            sched = getattr(sim.pacing, "schedule", None)   # real time: its schedule counts the late ticks
            if sched is not self._sched:
                if self._sched is not None:
                    b, old = self._before, self._sched
                    b["late_ticks"] += old.late_ticks
                    b["late_wakes"] += old.late_wakes
                    b["stall_s"] = max(b["stall_s"], old.stall_s)
                self._sched = sched
            b = self._before
            s["late_ticks"] = b["late_ticks"] + (sched.late_ticks if sched is not None else 0)
            s["late_wakes"] = b["late_wakes"] + (sched.late_wakes if sched is not None else 0)
            s["stall_s"] = max(b["stall_s"], sched.stall_s if sched is not None else 0.0)
            s["behind"] = sched is not None and sched.behind(time.monotonic())
            s["inputs"] = dict(sim.inputs.counts)
            s["history"] = sim.plant.history_info()
            s["t"] = sim.clock.run_time(sim.plant.t)      # simulated seconds since the start
            s["stamp_t"] = sim.stamp_now()
            s["paused"] = sim.paused_reason
            s["waiting"] = getattr(sim.pacing, "waiting", "")
        return s

    def status(self, problems=()) -> tuple[float, DiagnosticStatus]:
        """(stamp, status); ``problems``: further warnings ('' entries ignored)."""
        s = self._snapshot()
        now = time.monotonic()
        wall, sim_dt = now - self._t0, s["t"] - self._sim0
        self._t0, self._sim0 = now, s["t"]
        new_late, self._late = s["late_ticks"] - self._late, s["late_ticks"]
        warn = [f"{new_late} late ticks in the last second"] if new_late else []
        warn += [f"catching up after a stall (longest {s['stall_s']:.3f} s)"] if s["behind"] else []
        warn += [p for p in problems if p]
        warn += [s["waiting"]] if s["waiting"] else []       # a clock that does not come, a source that died
        st = DiagnosticStatus(name=PREFIX + self.fqn, hardware_id=self.fqn)
        st.level = DiagnosticStatus.ERROR if s["paused"] else (DiagnosticStatus.WARN if warn else DiagnosticStatus.OK)
        st.message = s["paused"] or "; ".join(warn) or "running"
        run_wall = now - self._start
        ic, hist, rec = s["inputs"], s["history"], self.sim.out.recorder
        vals = {"sim_time_s": s["t"], "stamp_time_s": s["stamp_t"],
                "real_time_factor_measured": sim_dt / wall if wall > 0 else 0.0,
                "real_time_factor_run": s["t"] / run_wall if run_wall > 0 else 0.0,
                "late_ticks": s["late_ticks"], "late_wakes": s["late_wakes"], "stall_s": s["stall_s"],
                "ticks": s["ticks"], "steps": s["steps"], "step_cost_us": s["step_cost_us"],
                "bearing_swap_ms": s["swap_ms"], "inputs_rejected": s["rejected"], "divergences": s["divergences"],
                "inputs_applied": ic["applied"], "inputs_superseded": ic["superseded"], "inputs_lost": s["lost"],
                "late_inputs": ic["late"], "inputs_received": ic["received"],
                "sync_mode": self.sim.params["sync.mode"], "sync_timeouts": s["sync_timeouts"],
                "history_kind": hist["kind"], "history_size_per_bearing": hist["size_per_bearing"],
                "history_bytes": hist["bytes"], "history_error_bound_N": hist["error_bound_N"],
                "mcap_status": rec.status() if rec else "disabled",
                **hist.get("extra", {})}           # the model's own (a rotor's step maps)
        st.values = [KeyValue(key=k, value=str(v)) for k, v in vals.items()]
        return s["stamp_t"], st
