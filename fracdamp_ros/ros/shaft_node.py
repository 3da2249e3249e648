"""`ros2 run fracdamp_ros shaft_node`: the real-time plant.

A thin adapter: messages become plain values (``fracdamp_ros.inputs``), the
physics lives in ``fracdamp_ros.core``.  Threads:

* ``sim``: steps the plant against the wall clock (``real_time_factor`` > 0),
  as fast as possible (0, publishing /clock unless ``clock.publish`` is
  false), following an external /clock (``use_sim_time`` with
  ``clock.publish: false``), in lockstep with a controller, or behind the
  stamps of an open-loop source (``sync.mode: follow``); it publishes the
  outputs (from the state at t = 0 on), and takes the inputs
  (``ros.inbox``: between its steps, from a wait that also times its ticks);
* the executor (``main``): services, parameters, the 1 Hz diagnostics
  timer (on the steady clock, so it runs without any /clock);
* ``modes``: the complex eigenmodes, re-solved off both of the above when a
  bearing changes (:class:`fracdamp_ros.background.LatestJob`);
* ``system``: a bearing change's new propagator, built off the simulation
  and swapped in under the lock at a step boundary;
* ``mcap-writer``: the recorder (in log-time order, behind a bounded queue).

``self.lock`` guards the plant (its state, inputs and integrator: a step,
a swap of the system, a reset), the pending inputs (``self.inputs``), the
lockstep answers, the counters in ``self.stats`` and ``paused_reason``:
everything the sim thread mutates and another thread reads or changes.
The sim thread holds it for one advance and its publishing, and for one
input; the executor for one parameter change or service; the system thread
for a swap (~3 ms).  When the plant steps is decided by ``fracdamp_ros.scheduler``;
the output messages are built by ``ros.messages``.
"""
from __future__ import annotations

import json
import signal
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from .. import __version__
from ..background import LatestJob
from ..core.eigen import complex_modes
from ..core.newmark import NumericalDivergence
from ..core.oscillator import poles
from ..core.shaft import Shaft
from ..inputs import InputRejected, InputSchedule, check_stamp, parse_base_excitation, parse_base_vector, parse_force
from ..mcap_log.schemas import Raw
from ..params import PARAMS, build_plant, plant_config, validate_changes
from ..scheduler import Answers, Follow, RealTime, steps_until
from . import messages, parameters
from .inbox import Inbox
from .parameters import StartupError

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
# Services answer every request: a deep request queue (the default of 10
# drops all but ten of a burst of 50 concurrent calls).
SERVICE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
# Inputs: reliable, 3000 deep (3 s at 1 kHz): a 1 kHz command stream is not
# cut when the executor falls behind (the simulation thread shares the
# interpreter; 1000 lost 5-15 % of one under load), and a flood stays
# bounded (KEEP_ALL queued ~50 000 of a 10 kHz flood, which then acted
# seconds late; 10 000 still left it draining after 5 s).
INPUT_QOS = QoSProfile(depth=3000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
MARKER_PERIOD = 0.1  # s of wall time between markers (10 Hz: what RViz shows, at any real_time_factor)
FAST_TICKS = 10     # sim-time mode: publish ticks per advance (per-tick cost 0.26 -> 0.15 ms in the core)
MODAL_FIELDS = ("omega", "loss_factor", "q", "q_dot", "energy")
# pole_re/pole_im: the true pole s_r when pole_oscillatory = 1; otherwise the
# first real pole found (rigid body: 0) and pole_im = 0.  Never NaN.
EIGEN_FIELDS = ("omega", "loss_factor", "lambda_re", "lambda_im", "iterations", "residual", "rigid_body",
                "pole_re", "pole_im", "pole_oscillatory")
DIAG_PREFIX = "fracdamp_ros"   # status name: DIAG_PREFIX + the node's full name


def _pole_columns(mode):
    """(pole_re, pole_im, pole_oscillatory) of an eigenmodes row."""
    if mode.pole is not None:
        return mode.pole.real, mode.pole.imag, 1.0
    return (mode.real_poles[0] if mode.real_poles else 0.0), 0.0, 0.0


def to_json(doc) -> str:
    """Strict JSON: a non-finite number raises ValueError instead of
    writing NaN/Infinity, which JSON does not have."""
    return json.dumps(doc, allow_nan=False)


def _ns(t: float) -> int:
    """A time in seconds (float) as integer nanoseconds."""
    return int(round(t * 1e9))


class _Yield:
    """Awaitable that gives the executor one turn: an rclpy task that yields
    is resumed at the executor's next wake-up (new work, a guard condition,
    or its spin timeout)."""

    def __await__(self):
        yield


class ShaftNode(Node):
    def __init__(self, **kwargs):
        super().__init__("shaft", automatically_declare_parameters_from_overrides=False, **kwargs)
        self.params = parameters.declare(self)      # raises StartupError
        try:
            validate_changes(self.params, self.params, running=False)
        except ValueError as e:
            raise StartupError(str(e)) from None
        self.lock = threading.RLock()
        self.dt = float(self.params["time_step"])
        self.rtf = float(self.params["real_time_factor"])
        self.steps_per_pub = max(1, int(round(1.0 / (self.params["publish_rate"] * self.dt))))
        edr = self.params["end_displacement_rate"]
        self.steps_per_end = self.steps_per_pub if edr <= 0 else max(1, int(round(1.0 / (edr * self.dt))))
        self.plant = build_plant(plant_config(self.params))
        self._schedule = None           # the real-time schedule (scheduler.RealTime), set by its loop
        self.stats = dict(rejected=0, late_ticks=0, late_wakes=0, ticks=0, steps=0, divergences=0,
                          step_cost_us=0.0, sync_timeouts=0)
        self.paused_reason = ""
        self.t_base = 0.0   # run time = t_base + plant time; never goes back on reset
        self._t_start = time.monotonic()
        self.modes = None
        self.modes_error = ""
        self._last_warn = 0.0
        self.inputs = InputSchedule(self.dt)   # accepted inputs waiting for the step they act from
        self._applied = []           # records of inputs that acted, for the next applied_inputs message
        self._respond_next = False   # free mode: publish the first step after an input
        self._now_input = False      # an unstamped input ("now") arrived: step at once
        self.lockstep = self.params["sync.mode"] == "lockstep"
        self.follow = self.params["sync.mode"] == "follow"
        self.sync_topics = tuple(self.params["sync.inputs"])
        # lockstep: who answered the pending sample; follow: how far the stamps let the plant run
        self._answers = Answers(self.sync_topics, self.dt, self.steps_per_end * self.dt)
        self._follow = Follow(self.sync_topics)
        self._last_end = None        # lockstep: the pending sample (Raw, stamp s), republished while waiting
        self._stop = threading.Event()
        self._restart_clock = False  # set by reset services: the sim loop restarts its clock
        self._diag_t0, self._diag_sim0, self._diag_late = time.monotonic(), 0.0, 0
        if self.plant.kind == "shaft":
            self._joint_names = [f"{q}_{i}" for i in range(self.plant.shaft.geom.elements + 1)
                                 for q in ("w", "theta")]
        else:
            self._joint_names = ["x"]
        self._joint_states = messages.JointStates(self._joint_names, "shaft")
        self._length = float(self.params["shaft.length"]) if self.plant.kind == "shaft" else 0.0
        self._next_markers = 0.0     # wall time (monotonic) of the next markers message
        if self.plant.kind == "shaft":
            g = self.plant.shaft.geom
            self._marker_msgs = messages.ShaftMarkers(g.nodes_x, g.diameter,
                                                      g.nodes_x[self.plant.shaft.bearing_nodes], "shaft")
        self.recorder = None
        self._recorder_wanted = bool(self.params["mcap.enabled"])
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        # sim time: the plant is the clock unless told not to be; with
        # use_sim_time and no clock of its own it follows the domain's /clock
        self.follow_clock = self.use_sim_time and not (self.rtf == 0 and self.params["clock.publish"])
        # Where the stamps' time comes from: "external" (the domain's /clock;
        # run time 0 = its first value), "own" (the plant's /clock, from 0:
        # lockstep or a real_time_factor other than 1), or "system" (free
        # mode at real_time_factor 1: the system time at the start plus the
        # simulated time).
        self.clock_source = ("external" if self.follow_clock else
                             "own" if self.lockstep or self.rtf != 1.0 else "system")
        self.publish_clock = self.clock_source == "own" and self.params["clock.publish"]
        # ROS time of run time 0: for "system" set again in start(), when the clock starts
        self.stamp_offset = self._ros_now() if self.clock_source == "system" else 0.0

        self.pub_end = self.create_publisher(PointStamped, "end_displacement", 10)
        self.pub_state = self.create_publisher(JointState, "shaft_state", 10)
        self.pub_forces = self.create_publisher(Float64MultiArray, "bearing_forces", 10)
        self.pub_modal = self.create_publisher(Float64MultiArray, "modal", 10)
        self.pub_eigen = self.create_publisher(Float64MultiArray, "eigenmodes", LATCHED)
        self.pub_poles = self.create_publisher(Float64MultiArray, "poles", LATCHED)
        self.pub_markers = self.create_publisher(MarkerArray, "markers", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pub_applied = self.create_publisher(String, "applied_inputs", 1000)
        self.pub_clock = self.create_publisher(Clock, "/clock", 10) if self.publish_clock else None

        # the inputs: taken by the simulation thread between its steps (ros.inbox)
        self.inbox = Inbox(self)
        for msg_type, topic, parse in ((Float64MultiArray, "base_excitation", self._on_base),
                                       (Vector3Stamped, "base_excitation_stamped", self._on_base_stamped),
                                       (WrenchStamped, "force", self._on_force)):
            self.inbox.subscribe(msg_type, topic, INPUT_QOS, self._taker(topic, msg_type, parse))
        for name, cb in (("compute_poles", self._srv_poles), ("compute_eigenmodes", self._srv_eigen),
                         ("reset", self._srv_reset), ("set_initial_deflection", self._srv_seismic)):
            self.create_service(Trigger, name, cb, qos_profile=SERVICE_QOS)
        self.add_on_set_parameters_callback(self._validate_params)
        self.add_post_set_parameters_callback(self._apply_params)
        # steady clock: with use_sim_time and no /clock a ROS-time timer never fires
        self.create_timer(1.0, self._publish_diagnostics, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        # the guard condition wakes the executor when modes are in, so that
        # waiting compute_eigenmodes requests resume at once
        self._modes_in = self.create_guard_condition(lambda: None)
        self._modes_job = LatestJob(self._solve_modes, self._modes_solved,
                                    on_ready=self._modes_in.trigger, name="modes")
        # a bearing change: the new system built here, swapped in by _system_built
        self._system_job = LatestJob(self._build_system, self._system_built, name="system")

        if self.params["mcap.enabled"]:
            self._start_recorder()
        if self.params["seismic.start_on_launch"] and self.plant.kind == "shaft":
            self.plant.seismic_start(float(self.params["seismic.end_displacement"]))
        self.finished = threading.Event()
        self._publish_poles()
        self._update_modes()
        if self.plant.kind == "shaft":
            self._modes_job.wait(self._modes_job.generation, timeout=30.0)  # the first set, before the clock starts
        self._thread = threading.Thread(target=self._sim_loop, name="sim", daemon=True)
        self.get_logger().info(
            f"fracdamp_ros {__version__}: model={self.params['model']} dt={self.dt:g}s rtf={self.rtf:g} "
            f"substeps={self.plant.integrator.substeps} history={self.params['history']} form={self.params['form']}")

    # ----------------------------------------------------------- parameters
    def _validate_params(self, params):
        changes = {prm.name: prm.value for prm in params}
        try:
            validate_changes(self.params, changes)
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _apply_params(self, params):
        changed = {prm.name: prm.value for prm in params if prm.name in PARAMS}
        with self.lock:
            self.params.update(changed)
            if "limits.max_energy" in changed:
                self.plant.max_energy = changed["limits.max_energy"]
            if self.params["model"] == "shaft":
                if any(k.startswith("bearing_") for k in changed):
                    # built off the simulation thread (the composed propagator
                    # takes ~0.1 s) and swapped in at a step boundary; a burst
                    # of changes coalesces to the last one.  The modes of the
                    # new bearings are solved meanwhile, on their own thread.
                    cfg = plant_config(self.params)
                    self._system_job.submit([b for _n, b in cfg.bearings])
                    self._update_modes(Shaft(cfg.geometry, bearings=list(cfg.bearings)))
            else:
                upd = {q: float(changed[f"oscillator.{q}"]) for q in ("c", "k", "alpha")
                       if f"oscillator.{q}" in changed}
                if upd:
                    self.plant.set_params(**upd)
        if any(k.startswith("oscillator.") for k in changed):
            self._publish_poles()
        if self.recorder is not None:
            self.recorder.log_parameters(changed, int(round(self._now_s() * 1e9)))

    # --------------------------------------------------------------- inputs
    def _reject(self, what, err):
        with self.lock:
            self.stats["rejected"] += 1
        self._warn(f"{what} rejected: {err}")

    def _warn(self, text):
        now = time.monotonic()
        if now - self._last_warn > 2.0:   # throttled
            self._last_warn = now
            self.get_logger().warning(f"{text} ({self.stats['rejected']} rejected so far)")

    def _taker(self, topic, msg_type, parse):
        """The inbox handler of one input topic: CDR bytes -> ``parse(bytes)``
        -> (key, value, stamp) -> queued; the bytes are what the recording
        keeps."""
        def handler(raw, info):
            try:
                key, value, stamp = parse(raw)
            except messages.CdrError as e:     # bytes that are not the topic's type
                return self._reject(topic, f"undecodable {msg_type.__name__}: {e}")
            except InputRejected as e:
                return self._reject(topic, e)
            except Exception as e:             # never let an input stop the simulation thread
                return self._reject(topic, f"could not be read: {e!r}")
            self._accept(topic, Raw(msg_type, raw), info, key, value, stamp)
        return handler

    def _on_base(self, raw):
        """Unstamped: acts from the next step ("now")."""
        y = parse_base_excitation(messages.read_float64_array(raw), self.plant.base.size,
                                  self.params["limits.max_base"])
        return ("base",), y, None

    def _on_base_stamped(self, raw):
        """x = y_left, y = y_right (m), acting from its stamp."""
        stamp, _frame, (x, y, z) = messages.read_vector3_stamped(raw)
        run = self._stamp_run(stamp)
        return ("base",), parse_base_vector(x, y, z, self.plant.base.size, self.params["limits.max_base"]), run

    def _on_force(self, raw):
        n_nodes = self.params["shaft.elements"] + 1 if self.plant.kind == "shaft" else 1
        default = self.params["force.node"] if self.params["force.node"] >= 0 else n_nodes - 1
        stamp, frame, (fx, fy, fz, tx, ty, tz) = messages.read_wrench_stamped(raw)
        run = self._stamp_run(stamp)
        f = parse_force(frame, fy, tz, default_node=default, n_nodes=n_nodes,
                        max_force=self.params["limits.max_force"], max_moment=self.params["limits.max_moment"],
                        other_components=(fx, fz, tx, ty))
        return ("force", f.node), (f.force, f.moment), run

    def _stamp_run(self, stamp):
        """A header stamp (sec, nanosec) as plant run time (s); None for a
        zero stamp ("now").  Raises InputRejected for a stamp far from both clocks."""
        s = stamp[0] + 1e-9 * stamp[1]
        if s == 0.0:
            return None
        check_stamp(s, (self._ros_now(), self._now_s()))
        return s - self.stamp_offset

    def _accept(self, topic, msg, info, key, value, stamp):
        """Queue an input for the step it acts from; a lockstep answer counts."""
        with self.lock:
            try:
                rec = self.inputs.add(topic, key, value, stamp,
                                      self._now_step() if stamp is None else self._next_step())
            except InputRejected as e:
                self.stats["rejected"] += 1
                self._warn(f"{topic} rejected: {e}")
                return
            if self.lockstep:
                self._answers.answer(topic, stamp)
            elif self.follow:
                self._follow.answer(topic, None if stamp is None else rec.step)
            self._now_input = self._now_input or stamp is None
        self._record_input(topic, msg, info)

    def _record_input(self, topic, msg, info=None):
        """Inputs: log time = the plant's ROS time at receipt, publish time =
        the sender's source timestamp where the middleware gives it."""
        if self.recorder is not None:
            # the plant's ROS time: the system clock in free real time, else its own clock
            log_ns = int(round((self._ros_now() if self.clock_source == "system" else self._now_s()) * 1e9))
            src = (info or {}).get("source_timestamp") or 0
            self.recorder.write(topic, msg, log_ns, publish_time_ns=src or log_ns)

    # ------------------------------------------------------------- sim loop
    def _now_s(self) -> float:
        """The plant's time as stamped on its outputs: run time (it does not
        go back on reset) plus the ROS time of its start under an external clock."""
        return self.stamp_offset + self.t_base + self.plant.t

    def _ros_now(self) -> float:
        """The node's ROS clock (s): system time, or /clock with use_sim_time
        (the system time read directly: what rclpy's clock reads, without
        building its Time objects, twice per input)."""
        clock = self.get_clock()
        if not clock.ros_time_is_active:
            return time.time()
        return clock.now().nanoseconds * 1e-9

    def _rebase(self):
        """Before a reset: keep the run clock running."""
        self.t_base += self.plant.t

    def start(self):
        self._t_start = time.monotonic()
        self._thread.start()          # a free real-time run anchors its stamps where its schedule starts

    def stop(self):
        self._stop.set()
        self.inbox.wake()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def _sim_loop(self):
        try:
            if self.lockstep:
                self._loop_lockstep()
            elif self.follow:
                self._loop_follow()
            elif self.follow_clock:
                self._loop_external_clock()
            elif self.rtf == 0:
                self._loop_fast()
            else:
                self._loop_realtime()
        except Exception as e:  # never die silently
            self.get_logger().error(f"simulation thread stopped: {e!r}")

    def _loop_realtime(self):
        """Steps owed = wall time elapsed × rtf / dt since the start (no drift,
        scheduler.RealTime).  Wakes at every tick, and when an input arrives:
        then it first completes the elapsed steps, each input from its step.
        An unstamped input ("now") then gets one step of its own, published
        at once (zero-order hold, lowest latency).  A stamped one waits for
        the tick: the simulation trails the clock by less than a tick, so it
        acts from its stamp's step all the same, and a 1 kHz controller does
        not cost a thousand small advances a second."""
        start = time.monotonic()
        if self.clock_source == "system":
            # stamps from the instant the schedule starts: anchored in start()
            # instead, a thread that began a few ms late (the first modes were
            # being solved) stamped every sample those ms before it was stepped
            with self.lock:
                self.stamp_offset = self._ros_now() - (self.t_base + self.plant.t)
        self._publish_sample()                 # the state at t = 0
        clock = self._schedule = RealTime(self.dt, self.rtf, self.steps_per_pub, self.steps_per_end, start)
        while not self._stop.is_set():
            timeout = clock.timeout(time.monotonic())
            if timeout > 0:
                self.inbox.wait(timeout)     # a tick, or an input (handled here, between steps)
            if self._stop.is_set():
                break
            now = time.monotonic()
            if clock.timeout(now) > 0 and not self._now_input and not self._restart_clock:
                continue                     # woken early by a stamped input: it acts from its step at the tick
            owed = clock.woke(now)
            if owed > 0:
                clock.took(self._run(owed))  # the time already elapsed, each input from its step
            if self._now_input and self._input_due_now() and clock.may_lead(now):
                # the first step with a new input, now: the simulation may
                # lead the wall clock by one step, never more (a flood of
                # inputs does not run it ahead; they act at the next tick)
                self._respond_next, self._now_input = True, False
                clock.took(self._run(1))
            clock.schedule(now)
            if self._restart_clock:
                self._restart_clock = False
                clock.restart(time.monotonic())

    def _next_step(self) -> int:
        """The run step the plant takes next (run steps do not restart on reset)."""
        return int(round((self.t_base + self.plant.t) / self.dt))

    def _now_step(self) -> int:
        """The run step an unstamped input ("now") acts from: the plant's next
        step, or in real time the step the wall clock has reached (the plant
        trails it by up to a tick: the elapsed steps are taken with the old
        input, then the new one gets a step of its own, published at once)."""
        k, clock = self._next_step(), self._schedule
        return k if clock is None else k + max(0, clock.owed(time.monotonic()))

    def _input_due_now(self) -> bool:
        with self.lock:
            k = self.inputs.next_step()
            return k is not None and k <= self._next_step()

    def _apply_due(self, step: int) -> None:
        """Hand the inputs acting from ``step`` to the plant (under the lock)
        and keep their records (times in ROS time) for ``applied_inputs``,
        published with the next publish tick."""
        for rec in self.inputs.due(step):
            if not rec.superseded:
                if rec.key[0] == "base":
                    self.plant.set_base(*rec.value)
                else:
                    self.plant.set_force(rec.key[1], *rec.value)
            self._applied.append(rec.as_dict(self.dt, self.stamp_offset))

    def _applied_msg(self, t):
        """The applied_inputs message of the records kept since the last one
        (a JSON list; one message per publish tick, not one per step: at a
        1 kHz command rate that was a thousand messages a second)."""
        docs, self._applied = self._applied, []
        return (t, self.pub_applied, "applied_inputs", messages.string(to_json(docs)))

    def _run(self, n: int) -> int:
        """Advance up to n steps, each input from the step it acts from;
        returns the steps taken (fewer when paused or at run.duration)."""
        done = 0
        while done < n:
            with self.lock:
                k = self._next_step()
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

    def _loop_external_clock(self):
        """Steps as the domain's /clock advances (use_sim_time, clock.publish
        false).  Plant time 0 is the first clock value seen, and the stamps
        are that clock: stamp = offset + run time, run time = steps × dt.
        A clock that goes back is waited for (and warned about)."""
        warned = started = False
        while not self._stop.is_set():
            self.inbox.wait(0.002)
            now = self._ros_now()
            if now <= 0.0:
                continue                       # no /clock yet
            with self.lock:
                if not started:
                    started, self.stamp_offset = True, now
                    self._publish_sample()     # the state at t = 0, stamped with the first clock
                run = self.t_base + self.plant.t
            owed = int((now - self.stamp_offset - run) / self.dt + 1e-9)
            if owed < -1 and not warned:
                warned = True
                self.get_logger().warning(f"/clock went back to {now:.3f} s (plant at "
                                          f"{self.stamp_offset + run:.3f} s): waiting for it")
            if owed > 0:
                self._run(owed)

    def _loop_fast(self):
        """As fast as the core goes: FAST_TICKS publish ticks per advance
        (the Python cost of an advance shared by them; inputs still act from
        their steps, and parameter changes, resets and signals are served
        between advances, every ~FAST_TICKS × 0.3 ms of wall time)."""
        self._publish_sample()                 # the state at t = 0
        while not self._stop.is_set():
            if not self._run(self.steps_per_pub * FAST_TICKS):
                self._stop.wait(0.01)      # paused, or at run.duration
            self.inbox.wait(0.0)           # the inputs that came meanwhile (and the executor gets the GIL)

    def _loop_follow(self):
        """Follow (an open-loop source: excite, a replay): the plant runs up
        to the newest stamp every sync.inputs topic has sent
        (scheduler.Follow), never past it, as fast as real_time_factor
        allows, so every input acts at its stamp's step however late it
        arrives.  /clock is published at the end of every advance (recorded
        only at the publish ticks, so two runs record the same), and while
        waiting the pending sample and /clock are republished every 0.5 s
        (not recorded), so that a source started later sees the clock."""
        self._publish_sample()                     # t = 0, before any input
        wall0, run0 = time.monotonic(), self._next_step()
        last = time.monotonic()
        wait = 0.05 if self.rtf == 0 else max(1e-3, min(0.05, self.steps_per_end * self.dt / self.rtf))
        while not self._stop.is_set():
            if self._restart_clock:                # reset / seismic start
                self._restart_clock = False
                self._publish_sample()
                wall0, run0 = time.monotonic(), self._next_step()
            with self.lock:
                limit, k = self._follow.limit(), self._next_step()
            allowed = 0 if limit is None else limit - k
            if allowed > 0 and self.rtf > 0:       # not faster than real_time_factor allows
                allowed = min(allowed, int((time.monotonic() - wall0) * self.rtf / self.dt + 1e-9) - (k - run0))
            if allowed > 0:
                if not self._run(min(allowed, self.steps_per_pub * FAST_TICKS)):
                    self._stop.wait(0.05)          # paused (divergence), or at run.duration
                    continue
                if self.pub_clock is not None:     # how far it got, for a source on sim time
                    self.pub_clock.publish(messages.clock(_ns(self._now_s())).data)
                last = time.monotonic()
                self.inbox.wait(0.0)               # the inputs that came meanwhile
                continue
            if time.monotonic() - last >= 0.5:
                last = time.monotonic()
                self._republish_pending()
            self.inbox.wait(wait)                  # inputs are taken here

    def _republish_pending(self):
        """The pending sample and /clock again (a peer that started late
        gets them), not recorded twice."""
        self.pub_end.publish(self._last_end[0].data)   # (_publish_sample or the last advance set it)
        if self.pub_clock is not None:
            self.pub_clock.publish(messages.clock(_ns(self._now_s())).data)

    def _loop_lockstep(self):
        """Sample n (every end_displacement period) is published, then held
        until every topic in sync.inputs has sent a message stamped within
        its period [t_n, t_n + period) (scheduler.Answers; or the timeout
        passes); the inputs then act from their stamps' steps.  With
        real_time_factor > 0 the loop is not let faster than that."""
        period = self.steps_per_end
        timeout = float(self.params["sync.timeout"])
        self._publish_sample()
        wall0, run0 = time.monotonic(), self._next_step()
        while not self._stop.is_set():
            if self._restart_clock:                    # reset / seismic start while waiting
                self._restart_clock = False
                self._publish_sample()
                wall0, run0 = time.monotonic(), self._next_step()
            t_n = self._next_step() * self.dt
            if not self._wait_for_answers(t_n, timeout):
                continue                               # stopped, or reset while waiting
            # a bearing change takes effect at the next sample: wait for its build
            self._system_job.wait(self._system_job.generation, timeout=30.0)
            if not self._run(period):
                self._stop.wait(0.05)                  # paused (divergence), or at run.duration
                continue
            if self.rtf > 0:
                ahead = (self._next_step() - run0) * self.dt / self.rtf - (time.monotonic() - wall0)
                if ahead > 0:
                    self._stop.wait(ahead)

    def _wait_for_answers(self, t_n: float, timeout: float) -> bool:
        """True once sample t_n is answered (or timed out); False if stopped
        or reset meanwhile.  Republishes the pending sample every 0.5 s."""
        start = last = time.monotonic()
        with self.lock:
            self._answers.expect(t_n)
        while not self._stop.is_set() and not self._restart_clock:
            with self.lock:
                if self._answers.answered():
                    return True
            now = time.monotonic()
            if self._answers.timed_out(now - start, timeout):
                with self.lock:
                    self.stats["sync_timeouts"] += 1
                return True                            # go on with the held inputs
            if now - last >= 0.5:                      # a controller that started late gets it
                last = now
                self._republish_pending()
            self.inbox.wait(0.05)                      # answers are taken here
        return False

    def _publish_sample(self):
        """The outputs at the current time, before any step (sample 0, or
        the state just set by a reset)."""
        with self.lock:
            t = self._now_s()
            if self.recorder is not None:
                self.recorder.set_origin(_ns(t))   # the run's t = 0 (the first call): pieces count from here
            end = self._end_msg(t, self.plant.end_displacement)
            self._last_end = (end, t)
            out = []
            if self.pub_clock is not None:
                out.append((t, self.pub_clock, "/clock", messages.clock(_ns(t))))
            out.append((t, self.pub_end, "end_displacement", end))
            out += self._state_msgs(t, self.plant.bearing_forces(), self.plant.u, self.plant.v)
            self._emit_all(out)

    def _step(self, n) -> int:
        """n steps with the plant's current inputs, and their outputs; returns
        the steps taken."""
        with self.lock:
            if self.paused_reason:
                return 0
            dur = self.params["run.duration"]
            n = steps_until(dur, self.t_base + self.plant.t, self.dt, n)
            if n <= 0:
                return 0
            t_start = time.perf_counter()
            steps_before = self.plant.n_steps
            # the advance's publish ticks (0-based steps of it: run step steps_before + i + 1)
            ticks = range((-steps_before - 1) % self.steps_per_pub, n, self.steps_per_pub)
            try:
                out = self.plant.advance(n, at=[i + 1 for i in ticks])
            except NumericalDivergence as e:
                self.stats["divergences"] += 1
                self.paused_reason = f"numerical divergence: {e}; plant paused, call reset"
                self.get_logger().error(self.paused_reason)
                return 0
            cost = (time.perf_counter() - t_start) / n * 1e6
            self.stats["step_cost_us"] = 0.9 * self.stats["step_cost_us"] + 0.1 * cost if self.stats["steps"] else cost
            self.stats["steps"] += n
            self.stats["ticks"] += 1
            self._publish_steps(out, out.t + (self.t_base + self.stamp_offset), steps_before, ticks)
            if dur > 0 and self.t_base + self.plant.t >= dur - 0.5 * self.dt:
                self.get_logger().info(f"run.duration {dur:g} s reached: stopping")
                self._stop.set()
                self.finished.set()
            return n

    # ----------------------------------------------------------- publishing
    def _publish_steps(self, out, stamps, steps_before, ticks):
        """The outputs of an advance (``stamps``: its steps' stamps, s), in
        stamp order: end_displacement at its rate, /clock at every tick and
        at the end, and at every publish tick the bearing forces, state,
        modal quantities (and markers) at the ``ticks`` (the states of
        ``out`` are theirs).  Step i of the advance is run step
        steps_before + i + 1."""
        n = stamps.size
        ends = range((-steps_before - 1) % self.steps_per_end, n, self.steps_per_end)
        if self._respond_next:           # free mode: the first step that saw a new input
            self._respond_next = False
            if not ends or ends[0] != 0:
                ends = [0, *ends]
        msgs = []
        for i in ends:
            t = float(stamps[i])
            end = self._end_msg(t, out.end_displacement[i])
            self._last_end = (end, t)
            msgs.append((t, self.pub_end, "end_displacement", end))
        if self.pub_clock is not None:
            # every tick, and the end of the advance (follow: the ticks only, the
            # end is published unrecorded by its loop: advances there depend on
            # when the inputs arrived, the recording does not)
            for i in ticks if self.follow or (ticks and ticks[-1] == n - 1) else [*ticks, n - 1]:
                msgs.append((float(stamps[i]), self.pub_clock, "/clock", messages.clock(_ns(stamps[i]))))
        if n == 1:      # a step of its own (1 kHz samples): the sample goes out before the tick's heavier messages
            self._emit_all(msgs)
            msgs = []
        for j, i in enumerate(ticks):
            msgs += self._state_msgs(float(stamps[i]), out.bearing_forces[i], out.u_at[j], out.v_at[j])
        if self._applied and ticks:
            msgs.append(self._applied_msg(float(stamps[ticks[-1]])))
        if msgs:
            self._emit_all(msgs)

    def _emit_all(self, msgs):
        """The one output path: publish and record (t, publisher, topic,
        message) in stamp order (stable: at one stamp, in the order given),
        log time = the stamp t (s); a message object or a Raw (its bytes
        published as they are)."""
        msgs = sorted(msgs, key=lambda m: m[0])
        for _t, pub, _topic, msg in msgs:
            pub.publish(msg.data if isinstance(msg, Raw) else msg)
        if self.recorder is not None:
            self.recorder.write_many([(topic, msg, _ns(t)) for t, _pub, topic, msg in msgs])

    def _emit(self, pub, topic, msg, t):
        self._emit_all([(t, pub, topic, msg)])

    def _end_msg(self, t, w):
        return messages.point_stamped(_ns(t), "shaft", self._length, float(w))

    def _state_msgs(self, t, forces, u, v):
        """The messages of one publish tick at stamp t: bearing forces, the
        state (u, v), the modal quantities, and the markers at MARKER_PERIOD."""
        msgs = [(t, self.pub_forces, "bearing_forces", messages.table([("bearing", len(forces))], forces)),
                (t, self.pub_state, "shaft_state", self._joint_states.build(_ns(t), u, v))]
        if self.plant.kind == "shaft" and self.modes is not None:
            q, qd, e = self.plant.modal(u, v)
            n = q.size
            rows = np.column_stack((self.modes.omega[:n], self.modes.loss_factor[:n], q, qd, e))
            msgs.append((t, self.pub_modal, "modal", messages.table(
                [("mode", n), ("quantity:" + ",".join(MODAL_FIELDS), len(MODAL_FIELDS))], rows)))
            now = time.monotonic()
            if now >= self._next_markers:       # RViz's rate, in wall time
                self._next_markers = now + MARKER_PERIOD
                msgs.append((t, self.pub_markers, "markers", self._markers(t, u)))
        return msgs

    def _markers(self, t, u):
        """The markers at stamp t: the deflection w, scaled to 0.1 m at most
        (at most 100x), drawn along the shaft."""
        w = u[0::2]
        peak = float(np.max(np.abs(w)))
        scale = min(0.1 / max(peak, 1e-6), 100.0) if peak > 0 else 1.0
        return self._marker_msgs.build(_ns(t), w * scale)

    def _publish_diagnostics(self):
        with self.lock:
            s = dict(self.stats)
            sched = self._schedule
            if sched is not None:                  # real time: the schedule counts the late ticks
                s["late_ticks"], s["late_wakes"] = sched.late_ticks, sched.late_wakes
            stall_s = sched.stall_s if sched is not None else 0.0
            behind = sched is not None and sched.behind(time.monotonic())
            ic = dict(self.inputs.counts)
            hist = self.plant.history_info()
            t = self.t_base + self.plant.t          # run time: simulated seconds since the start
            stamp_t = self._now_s()
        wall = time.monotonic() - self._diag_t0
        sim_dt = t - self._diag_sim0
        self._diag_t0, self._diag_sim0 = time.monotonic(), t
        rtf = sim_dt / wall if wall > 0 else 0.0
        fqn = self.get_fully_qualified_name()
        # unique per plant in a shared domain: fracdamp_ros/shaft, fracdamp_ros/rig1/shaft
        st = DiagnosticStatus(name=DIAG_PREFIX + fqn, hardware_id=fqn)
        new_late = s["late_ticks"] - self._diag_late
        self._diag_late = s["late_ticks"]
        rec_problem = self._recorder_problem()
        warn = [f"{new_late} late ticks in the last second"] if new_late else []
        warn += [f"catching up after a stall (longest {stall_s:.3f} s)"] if behind else []
        warn += [rec_problem] if rec_problem else []
        warn += [self.modes_error] if self.modes_error else []
        st.level = DiagnosticStatus.ERROR if self.paused_reason else (
            DiagnosticStatus.WARN if warn else DiagnosticStatus.OK)
        st.message = self.paused_reason or "; ".join(warn) or "running"
        run_wall = time.monotonic() - self._t_start
        vals = {"sim_time_s": t, "stamp_time_s": stamp_t, "real_time_factor_measured": rtf,
                "real_time_factor_run": t / run_wall if run_wall > 0 else 0.0,
                "late_ticks": s["late_ticks"], "late_wakes": s["late_wakes"], "stall_s": stall_s,
                "ticks": s["ticks"], "steps": s["steps"], "step_cost_us": s["step_cost_us"],
                "bearing_swap_ms": s.get("swap_ms", 0.0),
                "inputs_rejected": s["rejected"], "divergences": s["divergences"],
                "inputs_applied": ic["applied"], "inputs_superseded": ic["superseded"],
                "late_inputs": ic["late"], "inputs_received": ic["received"],
                "sync_mode": self.params["sync.mode"], "sync_timeouts": s["sync_timeouts"],
                "history_kind": hist["kind"], "history_size_per_bearing": hist["size_per_bearing"],
                "history_bytes": hist["bytes"], "history_error_bound_N": hist["error_bound_N"],
                "mcap_status": self.recorder.status() if self.recorder else "disabled"}
        st.values = [KeyValue(key=k, value=str(v)) for k, v in vals.items()]
        da = DiagnosticArray(status=[st])
        da.header.stamp = messages.stamp_msg(_ns(stamp_t))
        self._emit(self.pub_diag, "/diagnostics", da, stamp_t)

    def _recorder_problem(self) -> str:
        """Why a recording that was asked for is not happening ('' if it is)."""
        if not self._recorder_wanted:
            return ""
        if self.recorder is None:
            return "MCAP recording requested but not running"
        return self.recorder.problem()

    def _publish_poles(self):
        doc = self._poles_doc()
        if doc is None:
            return
        vals = [doc["poles"][0][0], doc["poles"][0][1], doc["poles"][1][0], doc["poles"][1][1],
                doc["omega_d"], doc["decay_rate"], doc["residual"]]
        self._emit(self.pub_poles, "poles", messages.table(
            [("re1,im1,re2,im2,omega_d,decay_rate,residual", len(vals))], vals), self._now_s())

    def _poles_doc(self):
        try:
            return poles(plant_config(self.params).oscillator).as_dict()
        except (ValueError, ArithmeticError) as e:
            self.get_logger().error(f"poles: {e}")
            return None

    def _update_modes(self, shaft=None):
        """Queue the eigen solve for ``shaft`` (default: the plant's) and return at once."""
        if self.plant.kind != "shaft":
            return
        if shaft is None:
            with self.lock:
                shaft = self.plant.shaft
        self._modes_job.submit(shaft)

    def _build_system(self, bearings):        # on the system thread
        # One BLAS thread while it builds: a second one would take the core
        # the simulation runs on (measured: 10 bearing changes cost 22 late
        # ticks with two BLAS threads, 10 with one).  Process-wide, for the
        # ~0.1 s of the build only: a single-threaded node is 1.8x slower.
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:                      # optional: then the build shares the cores
            return bearings, self.plant.integrator_with(bearings)
        with threadpool_limits(limits=1, user_api="blas"):
            return bearings, self.plant.integrator_with(bearings)

    def _system_built(self, gen, result, err):   # on the system thread
        if err is not None:          # validated before it was accepted: should not happen
            self.get_logger().error(f"bearing change could not be built: {err}")
            return
        bearings, prepared = result
        with self.lock:              # at a step boundary: the sim thread holds the lock while it steps
            t = time.perf_counter()
            self.plant.set_bearings(bearings, prepared)
            self.stats["swap_ms"] = (time.perf_counter() - t) * 1e3

    def _solve_modes(self, shaft):            # on the modes thread
        return complex_modes(shaft, self.params["modal.modes"], start=self.modes)

    def _modes_solved(self, gen, modes, err):   # on the modes thread
        if err is not None:
            self.modes_error = f"eigenmodes: {err}"
            self.get_logger().error(self.modes_error)
            return
        self.modes, self.modes_error = modes, ""
        rows = np.array([[m.omega, m.loss_factor, m.lam.real, m.lam.imag, m.iterations, m.residual,
                          float(m.rigid_body), *_pole_columns(m)] for m in modes.modes], float)
        self._emit(self.pub_eigen, "eigenmodes", messages.table(
            [("mode", len(rows)), ("quantity:" + ",".join(EIGEN_FIELDS), len(EIGEN_FIELDS))], rows),
            self._now_s())

    # ------------------------------------------------------------- services
    @staticmethod
    def _answer(resp, doc, ok=True):
        """Every Trigger answer: strict JSON, or a refusal that says why."""
        try:
            resp.message = to_json(doc)
            resp.success = ok
        except (TypeError, ValueError) as e:
            resp.success = False
            resp.message = to_json({"error": f"result not representable in JSON: {e}"})
        return resp

    def _srv_poles(self, req, resp):
        doc = self._poles_doc()
        if doc is None:
            return self._answer(resp, {"error": "invalid oscillator parameters"}, ok=False)
        return self._answer(resp, doc)

    async def _srv_eigen(self, req, resp):
        """Answers with the modes of the parameters current at the request.
        A coroutine: while the modes thread is still solving after a bearing
        change, it yields, and the executor serves everything else."""
        if self.plant.kind != "shaft":
            return self._answer(resp, {"error": "model is oscillator: use compute_poles"}, ok=False)
        gen = self._modes_job.generation
        while not self._modes_job.ready(gen):
            await _Yield()
        modes, err = self._modes_job.result()
        if err is not None:
            return self._answer(resp, {"error": f"eigenmodes: {err}"}, ok=False)
        return self._answer(resp, modes.as_dict(shapes=True))

    def _srv_reset(self, req, resp):
        with self.lock:
            self._rebase()
            self.inputs.clear()
            if self.params["seismic.start_on_launch"] and self.plant.kind == "shaft":
                self.plant.seismic_start(float(self.params["seismic.end_displacement"]))  # the launch state
            else:
                self.plant.reset()
            self.paused_reason = ""
            self._restart_clock = True
            t = self.plant.t
        self.inbox.wake()                # the sim thread restarts its clock now, not at its next tick
        resp.success, resp.message = True, json.dumps({"reset": True, "t": t})
        return resp

    def _srv_seismic(self, req, resp):
        if self.plant.kind != "shaft":
            resp.success, resp.message = False, json.dumps({"error": "model is oscillator"})
            return resp
        d = float(self.params["seismic.end_displacement"])
        with self.lock:
            self._rebase()
            self.inputs.clear()
            u0 = self.plant.seismic_start(d)
            self.paused_reason = ""
            self._restart_clock = True
        self.inbox.wake()
        resp.success = True
        resp.message = json.dumps({"end_displacement": d, "w0": u0[0::2].tolist(),
                                   "theta0": u0[1::2].tolist()})
        return resp

    # ------------------------------------------------------------ recording
    def _start_recorder(self):
        try:
            from ..mcap_log.recorder import Recorder
        except ImportError as e:
            self.get_logger().error(f"MCAP logging unavailable: {e}")
            return
        latched = {pub.topic_name for pub in self.publishers
                   if pub.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL}
        self.recorder = Recorder.for_node(self, self.params["mcap.directory"], dict(self.params), __version__,
                                          latched_topics=latched,
                                          max_duration_s=self.params["mcap.max_duration"],
                                          max_size_bytes=int(self.params["mcap.max_size_mb"] * 1e6))
        if self.recorder.path:
            self.get_logger().info(f"recording to {self.recorder.path}")

    def close(self):
        self.stop()
        with self.lock:
            if self._applied:             # what acted since the last publish tick
                self._emit_all([self._applied_msg(self._now_s())])
        self._system_job.close()
        self._modes_job.close()
        if self.recorder is not None:
            self.recorder.close()
            self.get_logger().info(f"MCAP closed: {self.recorder.status()}")


def main(args=None):
    import sys
    # Three threads share the GIL (executor, simulation, MCAP writer); with
    # the default 5 ms switch interval the simulation thread, woken by its
    # tick or an input, could wait up to 5 ms for the writer to let it run.
    sys.setswitchinterval(1e-4)
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = None
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()
    # SIGHUP too: a closed terminal or ssh session must still finish the MCAP
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    try:
        node = ShaftNode()
        node.start()
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and not node.finished.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        node._publish_diagnostics()   # final figures into the log
    except StartupError as e:
        import sys
        print(f"shaft_node: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    import sys
    sys.exit(main())
