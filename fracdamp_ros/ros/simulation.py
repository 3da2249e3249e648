"""The simulation thread: the plant, its pending inputs and its run clock,
stepped by one loop that asks a pacing strategy (``fracdamp_ros.pacing``)
when the next steps may run, and publishes what they produce through
``ros.outputs``.  Inputs are taken by this same thread between its steps
(``ros.inbox``), so the plant's state needs no hand-over.

Locks and hand-overs (everything shared between threads):

* ``lock`` (re-entrant) guards the plant (state, inputs, integrator: a
  step, a swap of the system, a reset), ``clock`` (the RunClock), ``inputs``
  (the InputSchedule), ``answers`` and ``follow``, ``stats``,
  ``paused_reason``, ``modes`` (the modes the modal quantities use),
  ``_applied`` and ``_request`` (a new pacing).  The sim thread holds it for
  one advance and its publishing, and for one input; the executor for one
  parameter change, service or diagnostics read; the system thread for a
  swap (~3 ms).
* ``stop``, ``restart`` and ``finished`` are Events (any thread sets them).
* ``accepting`` (a bool, written whole by the executor, read by the sim
  thread) says whether inputs are taken.
* ``now_input``, ``_respond``, ``_last_end`` and ``pacing`` are the sim
  thread's own (inputs are taken on it); another thread changes the
  pacing only through :meth:`set_pacing` (a hand-over under the lock).
"""
from __future__ import annotations

import math
import threading
import time

from ..core.newmark import NumericalDivergence
from ..inputs import InputRejected, InputSchedule, check_stamp
from ..mcap_log.schemas import Raw
from ..pacing import FAST_TICKS
from ..runclock import RunClock
from ..scheduler import Answers, Follow, steps_until
from . import messages
from .channels import SETTERS

MARKER_PERIOD = 0.1  # s of wall time between markers (10 Hz: what RViz shows, at any real_time_factor)
# modes that follow the state (a rotor's speed) are asked for at most this
# often, in plant time (deterministic): solved at every 1 % of a ramp they
# kept a core busy beside the stepping (a real-time run-up of the shipped
# rotor: 138-207 late ticks against 21 with modes held, bench/bench_runup.py)
MODES_EVERY = 0.2


def taker(sim, row):
    """The inbox handler of one input topic (a row of ``channels.INPUTS``):
    CDR bytes -> the row's reader and validator -> (key, value, stamp) ->
    queued by ``sim``; anything wrong is rejected and counted."""
    def handler(raw, info):
        try:
            key, value, stamp = row.check(sim, row.read(raw))
        except messages.CdrError as e:     # bytes that are not the topic's type
            return sim.reject(row.role, f"undecodable {row.type.__name__}: {e}")
        except InputRejected as e:
            return sim.reject(row.role, e)
        except Exception as e:             # never let an input stop the simulation thread
            return sim.reject(row.role, f"could not be read: {e!r}")
        sim.accept(row.role, Raw(row.type, raw), info, key, value, stamp)
    return handler


def lost_counter(sim, topic):
    """The inbox's handler of samples the middleware reports lost on ``topic``."""
    def count(n):
        with sim.lock:
            sim.stats["lost"] += int(n)
        sim.log.warning(f"{topic}: {n} input(s) lost before they arrived (the sender's queue dropped them)")
    return count


class Simulation:
    def __init__(self, plant, desc, params, outputs, inbox, ros_now, logger, system_ready):
        self.plant, self.desc, self.params, self.out, self.inbox = plant, desc, params, outputs, inbox
        self.ros_now, self.log, self.wait_for_system = ros_now, logger, system_ready
        self.dt = float(params["time_step"])
        self.steps_per_pub = max(1, int(round(1.0 / (params["publish_rate"] * self.dt))))
        edr = params["end_displacement_rate"]
        self.steps_per_end = self.steps_per_pub if edr <= 0 else max(1, int(round(1.0 / (edr * self.dt))))
        self.lock = threading.RLock()
        self.clock = RunClock(self.dt)
        self.clock_source = "own"
        self.inputs = InputSchedule(self.dt)   # accepted inputs waiting for the step they act from
        topics = tuple(params["sync.inputs"])
        self.answers = Answers(topics, self.dt, self.steps_per_end * self.dt)
        self.follow = Follow(topics)
        self.stats = dict(rejected=0, ticks=0, steps=0, divergences=0, step_cost_us=0.0, sync_timeouts=0,
                          swap_ms=0.0, lost=0)
        self.paused_reason = ""
        self.modes = None
        # modes that follow the running state (a rotor's speed): the point the
        # newest request was made at (None: they do not follow), and the request
        self.modes_asked = None
        self.modes_due = None
        self._modes_t = -math.inf      # plant time of the newest request
        self.input_names = {}          # role -> resolved topic name (recording)
        self.joint_index = {name: j for j, name in enumerate(desc.joint_names)}
        self.stop, self.restart, self.finished = threading.Event(), threading.Event(), threading.Event()
        self.pacing = self._request = None
        self.accepting = False         # True once active; before and while inactive: inputs refused, counted
        self.now_input = False         # an unstamped input ("now") arrived: step at once
        self._respond = False          # real time: publish the first step after such an input
        self._applied = []             # records of inputs that acted, for the next applied_inputs message
        self._last_end = None          # the newest sample (Raw), republished while waiting
        self._next_markers = 0.0
        self._last_warn = 0.0

    # ------------------------------------------------------------ the clock
    def run_step(self) -> int:
        """The run step the plant takes next."""
        return self.clock.run_step(self.plant.n_steps)

    def stamp_now(self) -> float:
        """The stamp of the plant's present (ROS time, s).  Before the loop
        has anchored a run on the system clock (the latched poles and modes
        published as the node starts), the ROS time now: never the epoch."""
        if not self.clock.anchored:
            req = self._request
            if (req[1] if req is not None else self.clock_source) == "system":
                return self.ros_now()
        return self.clock.stamp(self.plant.t)

    def anchor(self, ros_now: float) -> None:
        with self.lock:
            self.clock.anchor(ros_now, self.plant.t)

    def stamp_run(self, stamp):
        """A header stamp (sec, nanosec) as run time (s); None for a zero
        stamp ("now").  InputRejected for a stamp far from both clocks."""
        s = stamp[0] + 1e-9 * stamp[1]
        if s == 0.0:
            return None
        check_stamp(s, (self.ros_now(), self.stamp_now()))
        return self.clock.to_run(s)

    def set_pacing(self, pacing, clock_source: str) -> None:
        """Hand a pacing strategy (and where the stamps' time comes from:
        "system", "own" or "external") to the loop, which takes it at its next turn."""
        with self.lock:
            self._request = (pacing, clock_source)
        self.inbox.wake()

    # ---------------------------------------------------------------- inputs
    def reject(self, what, err) -> None:
        with self.lock:
            self.stats["rejected"] += 1
        now = time.monotonic()
        if now - self._last_warn > 2.0:   # throttled
            self._last_warn = now
            self.log.warning(f"{what} rejected: {err} ({self.stats['rejected']} rejected so far)")

    def accept(self, topic, msg, info, key, value, stamp) -> None:
        """Queue an input for the step it acts from; a lockstep answer counts."""
        if not self.accepting:
            return self.reject(topic, "the plant is inactive (lifecycle): input refused")
        with self.lock:
            k = self.run_step()
            if stamp is None and self.pacing is not None:   # "now": the step the clock has reached
                k += self.pacing.owed(time.monotonic())
            try:
                rec = self.inputs.add(topic, key, value, stamp, k)
            except InputRejected as e:
                return self.reject(topic, e)
            self.answers.answer(topic, stamp)
            self.follow.answer(topic, None if stamp is None else rec.step)
            self.now_input = self.now_input or stamp is None
        if self.out.recorder is not None:
            # log time: the plant's ROS time at receipt; publish time: the sender's source time
            log_s = self.ros_now() if self.clock_source == "system" else self.stamp_now()
            src = (info or {}).get("source_timestamp") or 0
            log_ns = int(round(log_s * 1e9))
            self.out.recorder.write(self.input_names.get(topic, topic), msg, log_ns, publish_time_ns=src or log_ns)

    def input_due_now(self) -> bool:
        with self.lock:
            k = self.inputs.next_step()
            return k is not None and k <= self.run_step()

    def respond_next(self) -> None:
        self._respond, self.now_input = True, False

    # pacing's questions (lockstep, follow)
    def expect(self, t_n):
        with self.lock:
            self.answers.expect(t_n)

    def answered(self) -> bool:
        with self.lock:
            return self.answers.answered()

    def answers_timed_out(self, waited, timeout) -> bool:
        return self.answers.timed_out(waited, timeout)

    def count_sync_timeout(self) -> None:
        with self.lock:
            self.stats["sync_timeouts"] += 1

    def follow_limit(self):
        with self.lock:
            return self.follow.limit()

    # -------------------------------------------------------------- the loop
    def loop(self) -> None:
        try:
            while not self.stop.is_set():
                self._take_request()
                n = self.pacing.steps(time.monotonic())
                if n > 0:
                    self.pacing.took(self.run(n), time.monotonic())
                    self.inbox.wait(0.0)           # the inputs that came meanwhile
                    continue
                self.inbox.wait(self.pacing.wait(time.monotonic()))   # inputs are taken here
        except Exception as e:  # never die silently: said in the log and, as an ERROR, on /diagnostics
            with self.lock:
                self.paused_reason = f"simulation thread stopped: {e!r}"
            self.log.error(self.paused_reason)

    def _take_request(self) -> None:
        with self.lock:
            req, self._request = self._request, None
        if req is not None:
            self.pacing, self.clock_source = req
            if self.clock_source == "system" and not self.pacing.holds:   # stamps from the instant it starts
                self.anchor(self.ros_now())
            self.restart.clear()
            self.pacing.start(time.monotonic())
        elif self.restart.is_set():                 # a reset: the pacing counts from now
            self.restart.clear()
            self.pacing.start(time.monotonic())

    def reset(self, initial) -> None:
        """Reset the plant with ``initial(plant)``; the run clock goes on."""
        with self.lock:
            self.clock.reset(self.plant.n_steps)
            self.inputs.clear()
            initial(self.plant)
            self.paused_reason = ""
        self.restart.set()
        self.inbox.wake()               # the loop restarts its pacing now, not at its next tick

    def run(self, n: int) -> int:
        """Advance up to n steps, each input from the step it acts from;
        returns the steps taken (fewer when paused or at run.duration)."""
        done = 0
        while done < n and not self.stop.is_set():
            with self.lock:
                k = self.run_step()
                nxt = self.inputs.next_step()
                if nxt is not None and nxt <= k:
                    self._apply_due(k)
                    nxt = self.inputs.next_step()
            m = n - done if nxt is None else max(1, min(n - done, nxt - k))
            # at most FAST_TICKS publish ticks per advance: a catch-up after a
            # stall lets the executor (diagnostics, services) in between
            taken = self._step(min(m, self.steps_per_pub * FAST_TICKS))
            if not taken:
                break
            done += taken
        return done

    def _apply_due(self, step: int) -> None:
        """Hand the inputs acting from ``step`` to the plant (under the lock)
        and keep their records for ``applied_inputs``."""
        for rec in self.inputs.due(step):
            if not rec.superseded:
                SETTERS[rec.key[0]](self.plant, rec.key, rec.value)
            self._applied.append(rec.as_dict(self.dt, self.clock.offset))

    def _step(self, n) -> int:
        """n steps with the plant's current inputs, and their outputs."""
        with self.lock:
            if self.paused_reason:
                return 0
            dur = self.params["run.duration"]
            n = steps_until(dur, self.clock.run_time(self.plant.t), self.dt, n)
            if n <= 0:
                return 0
            t_start = time.perf_counter()
            before = self.plant.n_steps
            # the advance's publish ticks (0-based steps of it: run step before + i + 1)
            ticks = range((-self.clock.run_step(before) - 1) % self.steps_per_pub, n, self.steps_per_pub)
            try:
                out = self.plant.advance(n, at=[i + 1 for i in ticks])
            except NumericalDivergence as e:
                self.stats["divergences"] += 1
                self.paused_reason = f"numerical divergence: {e}; plant paused, call reset"
                self.log.error(self.paused_reason)
                return 0
            cost = (time.perf_counter() - t_start) / n * 1e6
            s = self.stats
            s["step_cost_us"] = 0.9 * s["step_cost_us"] + 0.1 * cost if s["steps"] else cost
            s["steps"] += n
            s["ticks"] += 1
            self._publish_steps(out, self.clock.stamp(out.t), self.clock.run_step(before), ticks)
            if (self.modes_asked is not None and self.plant.t - self._modes_t >= MODES_EVERY - 0.5 * self.dt
                    and self.plant.modes_outdated(self.modes_asked)):
                self.modes_asked, self._modes_t = self.plant.modes_point(), self.plant.t
                self.modes_due()          # solved off this thread (ros.modes), asked once per change
            if dur > 0 and self.clock.run_time(self.plant.t) >= dur - 0.5 * self.dt:
                self.log.info(f"run.duration {dur:g} s reached: stopping")
                self.stop.set()
                self.finished.set()
            return n

    # ------------------------------------------------------------ publishing
    def publish_sample(self) -> None:
        """The outputs at the current time, before any step (sample 0, or
        the state just set by a reset)."""
        with self.lock:
            t, p = self.stamp_now(), self.plant
            if self.out.recorder is not None:
                self.out.recorder.set_origin(int(round(t * 1e9)))   # the run's t = 0: pieces count from here
            self._last_end = self.out.make("end_displacement", t, p.end_displacement)
            items = [(t, "/clock", self.out.make("/clock", t))] if self.out.has("/clock") else []
            items.append((t, "end_displacement", self._last_end))
            if self.out.has("probes"):
                items.append((t, "probes", self.out.make("probes", t, *p.probe_readings())))
            self.out.emit(items + self._tick_items(t, p.bearing_forces(), p.u, p.v))

    def republish_pending(self) -> None:
        """The pending sample and /clock again (a peer that started late
        gets them), not recorded twice."""
        self.out.publish_only("end_displacement", self._last_end)
        self.publish_clock()

    def publish_clock(self) -> None:
        if self.out.has("/clock"):
            self.out.publish_only("/clock", self.out.make("/clock", self.stamp_now()))

    def _publish_steps(self, out, stamps, run_before, ticks) -> None:
        """The outputs of an advance (``stamps``: its steps' stamps), in stamp
        order: end_displacement at its rate, /clock at every tick and at the
        end, and at every publish tick the tick's topics, from the states of
        ``out`` at the ``ticks``.  Step i of the advance is run step run_before + i + 1."""
        n = stamps.size
        ends = range((-run_before - 1) % self.steps_per_end, n, self.steps_per_end)
        if self._respond:             # real time: the first step that saw a new input
            self._respond = False
            if not ends or ends[0] != 0:
                ends = [0, *ends]
        items = []
        probes = self.out.has("probes")
        for i in ends:
            self._last_end = self.out.make("end_displacement", float(stamps[i]), out.end_displacement[i])
            items.append((float(stamps[i]), "end_displacement", self._last_end))
            if probes:
                items.append((float(stamps[i]), "probes", self.out.make("probes", float(stamps[i]), out.probes[i],
                                                                         out.orbits[i])))
        if self.out.has("/clock"):
            # every tick and the end of the advance; follow: the ticks only (its
            # loop publishes the end unrecorded: advances there depend on when
            # inputs arrived, the recording must not)
            follow = self.params["sync.mode"] == "follow"
            at = ticks if follow or (ticks and ticks[-1] == n - 1) else [*ticks, n - 1]
            items += [(float(stamps[i]), "/clock", self.out.make("/clock", float(stamps[i]))) for i in at]
        if n == 1:      # a step of its own (1 kHz samples): the sample goes before the tick's heavier messages
            self.out.emit(items)
            items = []
        for j, i in enumerate(ticks):
            items += self._tick_items(float(stamps[i]), out.bearing_forces[i], out.u_at[j], out.v_at[j])
        if self._applied and ticks:
            items.append(self.applied_item(float(stamps[ticks[-1]])))
        if items:
            self.out.emit(items)

    def applied_item(self, t):
        """The applied_inputs message of the records kept since the last one
        (one per publish tick, not one per step)."""
        docs, self._applied = self._applied, []
        return (t, "applied_inputs", self.out.make("applied_inputs", t, docs))

    def flush_applied(self) -> None:
        with self.lock:
            if self._applied:             # what acted since the last publish tick
                self.out.emit([self.applied_item(self.stamp_now())])

    def _tick_items(self, t, forces, u, v):
        """One publish tick at stamp t: bearing forces, the state, the modal
        quantities and (every MARKER_PERIOD of wall time) the markers."""
        out = self.out
        state = out.make("shaft_state", t, u, v)
        items = [(t, "bearing_forces", out.make("bearing_forces", t, forces)), (t, "shaft_state", state)]
        if out.has("joint_states"):
            items.append((t, "joint_states", state))      # one message, both names
        if self.modes is not None and out.has("modal"):
            items.append((t, "modal", out.make("modal", t, self.modes, *self.plant.modal(u, v))))
        if out.has("markers"):
            now = time.monotonic()
            if now >= self._next_markers:
                self._next_markers = now + MARKER_PERIOD
                items.append((t, "markers", out.make("markers", t, u)))
        return items
