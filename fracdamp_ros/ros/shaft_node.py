"""`ros2 run fracdamp_ros shaft_node`: the real-time plant.

A thin adapter that knows nothing of the model it steps: the plant
describes itself (``core.plant.Description``: its inputs, outputs, joints,
markers, whether it has modes), and the node builds its subscriptions and
publishers from that and the two topic tables (``ros.channels``).  Where
things are:

* ``ros.simulation``: the plant, its inputs and run clock, stepped by one
  loop on the ``sim`` thread, paced by a strategy of ``fracdamp_ros.pacing``
  (real time, as fast as possible, an external /clock, lockstep, follow);
  the locks and hand-overs between threads are listed there;
* ``ros.outputs``: publishing and recording under the resolved names;
* ``ros.modes``: eigenmodes, poles and parameter changes, off the loop;
* ``ros.diagnostics``: the 1 Hz status; ``ros.parameters``: declaration;
* here: parameters, the clock source, services, the recorder, ``main``.

Threads: ``sim`` (the loop), the executor (``main``: services, parameters,
diagnostics), ``modes`` and ``system`` (``ros.modes``), ``mcap-writer``.
"""
from __future__ import annotations

import json
import os
import re
import signal
import threading
import time

from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from .. import __version__
from ..models import MODELS
from ..pacing import Held, choose
from ..params import validate_changes
from . import parameters
from .channels import INPUT_QOS, INPUTS
from .diagnostics import Diagnostics
from .inbox import Inbox
from .modes import Computations
from .outputs import Outputs
from .parameters import StartupError
from .simulation import Simulation, lost_counter, taker

# Services answer every request: a deep request queue (the default of 10
# drops all but ten of a burst of 50 concurrent calls).
SERVICE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def declare(node) -> dict:
    """The node's parameters, declared and checked (raises StartupError)."""
    params = parameters.declare(node)
    try:
        validate_changes(params, params, running=False)
    except ValueError as e:
        raise StartupError(str(e)) from None
    return params


class Plant:
    """Everything the plant is in ROS, built on ``node`` (a plain Node or a
    LifecycleNode: its parameters already declared, ``params``): the model,
    its topics from the tables, the simulation thread, the services, the
    diagnostics and the recorder.  :meth:`activate` starts the clock, the
    stepping and the recording; :meth:`deactivate` holds the clock and
    refuses the inputs; :meth:`close` finishes the MCAP; :meth:`destroy`
    takes its entities off the node."""

    def __init__(self, node, params: dict):
        self.node, self.params, self.log = node, params, node.get_logger()
        p = params
        self.rtf = float(p["real_time_factor"])
        self.model = MODELS[p["model"]]
        cfg = self.model.config(p)
        self.plant = self.model.build(cfg)
        if hasattr(self.plant, "pace"):        # contract rule 9: may it work ahead, off the step's thread?
            self.plant.pace(self.rtf > 0 and p["sync.mode"] == "free")
        self.desc = self.plant.describe()
        for note in self.model.notes(cfg):
            self.log.info(note)
        self.use_sim_time = bool(node.get_parameter("use_sim_time").value)
        # /clock of its own (lockstep, or a real_time_factor other than 1) unless
        # told not to, or following the domain's; at real_time_factor 0 the
        # plant is the clock, and then cannot follow another
        follows = self.use_sim_time and not (self.rtf == 0 and p["clock.publish"])
        self.own_clock = p["clock.publish"] and not follows and (p["sync.mode"] == "lockstep" or self.rtf != 1.0)
        self.out = Outputs(node, self.desc, self.own_clock)
        self.inbox = Inbox(node)
        self.sim = Simulation(self.plant, self.desc, p, self.out, self.inbox, self._ros_now, self.log,
                              lambda: self.computed.wait_for_system())
        # the input table: the rows whose plant input this model has
        for row in INPUTS:
            if self.desc.has_input(row.sets):
                self.sim.input_names[row.role] = self.inbox.subscribe(
                    row.type, row.role, INPUT_QOS, taker(self.sim, row), lost_counter(self.sim, row.role))
        self.computed = Computations(node, self.sim)
        services = [("compute_eigenmodes", self.computed.srv_eigen), ("reset", self._srv_reset),
                    ("set_initial_deflection", self._srv_deflection)]
        if self.desc.has_output("poles"):            # the model's poles (ModelSpec.poles)
            services.insert(0, ("compute_poles", self.computed.srv_poles))
        self.services = [node.create_service(Trigger, name, cb, qos_profile=SERVICE_QOS) for name, cb in services]
        self.diagnostics = Diagnostics(self.sim, node.get_fully_qualified_name())
        # steady clock: with use_sim_time and no /clock a ROS-time timer never fires
        self.timer = node.create_timer(1.0, self.publish_diagnostics, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self._recorder_wanted = bool(p["mcap.enabled"])
        self._activated = False
        if p["seismic.start_on_launch"] and self.desc.has_initial_deflection:
            self.plant.seismic_start(float(p["seismic.end_displacement"]))
        # the latched outputs published before the loop anchors the run are
        # stamped with the ROS time now on the system clock (never the epoch)
        self.sim.clock_source = self._clock_source(self.use_sim_time)
        self.computed.start()                     # poles, and the first modes before the clock starts
        self._thread = threading.Thread(target=self.sim.loop, name="sim", daemon=True)
        self.log.info(f"fracdamp_ros {__version__}: model={self.desc.name} dt={self.sim.dt:g}s rtf={self.rtf:g} "
                      f"substeps={self.plant.substeps} history={p['history']} form={p['form']}")

    @property
    def finished(self):
        return self.sim.finished

    # ------------------------------------------------------------ the clock
    def _ros_now(self) -> float:
        """The node's ROS clock (s): the system time, or /clock with use_sim_time."""
        clock = self.node.get_clock()
        if not clock.ros_time_is_active:
            return time.time()
        return clock.now().nanoseconds * 1e-9

    def _clock_source(self, use_sim_time: bool) -> str:
        """Where the stamps' time comes from (see _set_pacing)."""
        if use_sim_time and not self.out.has("/clock"):
            return "external"
        return "own" if self.params["sync.mode"] == "lockstep" or self.rtf != 1.0 else "system"

    def _set_pacing(self, use_sim_time: bool) -> None:
        """Pace the run for ``use_sim_time``: the stamps' time comes from the
        domain's /clock ("external", run time 0 = its first value), the
        plant's own clock ("own": from 0, lockstep or real_time_factor ≠ 1),
        or the system time at the start plus the simulated time ("system")."""
        p = self.params
        follow_clock = use_sim_time and not self.out.has("/clock")
        source = self._clock_source(use_sim_time)
        pacing = choose(self.sim, mode=p["sync.mode"], follow_clock=follow_clock, dt=self.sim.dt, rtf=self.rtf,
                        steps_per_pub=self.sim.steps_per_pub, steps_per_end=self.sim.steps_per_end,
                        sync_timeout=float(p["sync.timeout"]), ros_now=self._ros_now, warn=self.log.warning)
        self.sim.set_pacing(pacing, source)

    def activate(self) -> None:
        """Start (or resume) the clock, the stepping, the publishing and the
        recording; a resumed run's clock counts from now."""
        if self._recorder_wanted and self.out.recorder is None:
            self._start_recorder()               # before the clock: no sample is taken unrecorded
        self.sim.accepting = True
        self._set_pacing(self.use_sim_time)
        if not self._activated:
            self._activated = True
            self.diagnostics.restart()
        if not self._thread.is_alive():
            self._thread.start()

    def hold(self) -> None:
        """Configured, not yet active (lifecycle): the simulation thread runs
        with the clock held, so that inputs are taken, refused and counted
        (an input sent now never acts at the activation)."""
        self.sim.accepting = False
        self.sim.set_pacing(Held(), self.sim.clock_source)
        if not self._thread.is_alive():
            self._thread.start()

    def deactivate(self) -> None:
        """Hold the clock: no steps, inputs refused (and counted)."""
        self.sim.accepting = False
        self.sim.set_pacing(Held(), self.sim.clock_source)

    def stop(self):
        self.sim.stop.set()
        self.inbox.wake()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        if not self._thread.is_alive():
            self.inbox.release()       # before the node destroys what it waited on

    # ----------------------------------------------------------- parameters
    def validate(self, params):
        for prm in params:
            if prm.name == "use_sim_time" and prm.value != self.use_sim_time:
                why = self._sim_time_refusal()
                if why:
                    return SetParametersResult(successful=False, reason=why)
        return validate_result(self.params, params)

    def _sim_time_refusal(self) -> str:
        """Why use_sim_time cannot change now ('' if it can)."""
        if self.out.has("/clock"):
            return ("this plant publishes /clock itself (real_time_factor 0, lockstep, or a real_time_factor "
                    "other than 1, with clock.publish true): it cannot follow another clock")
        if self.params["sync.mode"] != "free":
            return f"sync.mode {self.params['sync.mode']}: the plant is paced by its inputs' stamps"
        return ""

    def apply(self, params):
        changed = {prm.name: prm.value for prm in params if prm.name in self.params}
        with self.sim.lock:
            self.params.update(changed)
            if "limits.max_energy" in changed:
                self.plant.max_energy = changed["limits.max_energy"]
        self.computed.change(self.params, changed)
        for prm in params:
            if prm.name == "use_sim_time" and bool(prm.value) != self.use_sim_time:
                self.use_sim_time = bool(prm.value)
                if self.sim.accepting:
                    self._set_pacing(self.use_sim_time)
                self.log.info(f"use_sim_time {self.use_sim_time}: "
                              f"{'following /clock' if self.use_sim_time else 'on its own clock'}")
        if self.out.recorder is not None and changed:
            self.out.recorder.log_parameters(changed, int(round(self.sim.stamp_now() * 1e9)))

    # ------------------------------------------------------------- services
    def _srv_reset(self, req, resp):
        p = self.params
        if p["seismic.start_on_launch"] and self.desc.has_initial_deflection:   # the launch state
            self.sim.reset(lambda plant: plant.seismic_start(float(p["seismic.end_displacement"])))
        else:
            self.sim.reset(lambda plant: plant.reset())
        resp.success, resp.message = True, json.dumps({"reset": True, "t": self.plant.t})
        return resp

    def _srv_deflection(self, req, resp):
        if not self.desc.has_initial_deflection:
            resp.success, resp.message = False, json.dumps({"error": f"model {self.desc.name} has no "
                                                                     "initial deflection"})
            return resp
        d = float(self.params["seismic.end_displacement"])
        u0 = []
        self.sim.reset(lambda plant: u0.append(plant.seismic_start(d)))
        resp.success = True
        resp.message = json.dumps({"end_displacement": d, "w0": u0[0][0::2].tolist(), "theta0": u0[0][1::2].tolist()})
        return resp

    # -------------------------------------------------- diagnostics, record
    def publish_diagnostics(self):
        problems = [self._recorder_problem(), self.computed.error]
        problems += [] if self.sim.accepting else ["inactive: clock held, inputs refused"]
        t, status = self.diagnostics.status(problems)
        self.out.emit([(t, "/diagnostics", self.out.make("/diagnostics", t, status))])

    def _recorder_problem(self) -> str:
        """Why a recording that was asked for is not happening ('' if it is)."""
        if not self._recorder_wanted or not self._thread.is_alive():
            return ""
        if self.out.recorder is None:
            return "MCAP recording requested but not running"
        return self.out.recorder.problem()

    def _start_recorder(self):
        try:
            from ..mcap_log.recorder import Recorder
        except ImportError as e:
            self.log.error(f"MCAP logging unavailable: {e}")
            return
        # the run's metadata names each role's channel (remapping included)
        channels = {**self.out.names, **self.sim.input_names}
        p = self.params
        rec = Recorder.for_node(self.node, p["mcap.directory"], {**p, "channels": channels}, __version__,
                                latched_topics=self.out.latched(), max_duration_s=p["mcap.max_duration"],
                                max_size_bytes=int(p["mcap.max_size_mb"] * 1e6))
        self.out.recorder = rec
        if rec.path:
            self.log.info(f"recording to {rec.path}")
        self.computed.publish_latched()          # the modes and poles solved before, into the file

    def close(self):
        """Stop the thread and finish the MCAP (idempotent)."""
        self.stop()
        if hasattr(self.plant, "pace"):          # contract rule 9: its work ahead ends with the run
            self.plant.pace(False)
        self.sim.flush_applied()
        self.computed.close()
        if self.out.recorder is not None:
            self.out.recorder.close()
            self.log.info(f"MCAP closed: {self.out.recorder.status()}")

    def destroy(self):
        """Take the plant's publishers, subscriptions, services and timer off the node."""
        n = self.node
        for pub in self.out.pubs.values():
            n.destroy_publisher(pub)
        self.inbox.destroy()
        for srv in self.services:
            n.destroy_service(srv)
        n.destroy_timer(self.timer)
        self.computed.destroy()


def validate_result(current: dict, params) -> SetParametersResult:
    """ROS's verdict on a parameter change (unknown names are rclpy's to refuse)."""
    try:
        validate_changes(current, {prm.name: prm.value for prm in params if prm.name in current})
    except ValueError as e:
        return SetParametersResult(successful=False, reason=str(e))
    return SetParametersResult(successful=True)


class ShaftNode(Node):
    """`shaft_node`: the plant, running from the start."""

    def __init__(self, **kwargs):
        super().__init__("shaft", automatically_declare_parameters_from_overrides=False, **kwargs)
        self.plant = Plant(self, declare(self))       # raises StartupError
        self.add_on_set_parameters_callback(self.plant.validate)
        self.add_post_set_parameters_callback(self.plant.apply)
        self.finished = self.plant.finished


TEARDOWN_S = 20.0     # the longest a node's teardown may take once its recording is finished


USAGE = {
    "shaft_node": "the plant, started at once (free running, lockstep or follow; recording to MCAP)",
    "shaft_lifecycle_node": "the plant as a managed node: unconfigured until `configure`, silent until `activate`",
}


def usage(name: str) -> str:
    """What ``NAME --help`` prints: how it is started, and where its
    parameters are described (the ROS way: ``ros2 param describe``)."""
    return (f"usage: ros2 run fracdamp_ros {name} [--ros-args --params-file FILE -p NAME:=VALUE -r __ns:=/NS]\n\n"
            f"{USAGE.get(name, '')}\n"
            "Parameters: `ros2 param list /shaft` and `ros2 param describe /shaft NAME` once it runs;\n"
            "the table with defaults and ranges is fracdamp_ros/params.py; shipped files:\n"
            "share/fracdamp_ros/config/{shaft,oscillator,rotor}.yaml.  Topics and services: the README.")


def params_file_problem(argv) -> str:
    """A one-line reason why a ``--params-file`` of ``argv`` cannot be used
    (missing, unreadable, not YAML, not a mapping of node sections), or ''.
    rcl's own parse comes after, for what it alone knows."""
    files = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a == "--params-file"]
    for f in files:
        if not os.path.isfile(f):
            return f"parameter file {f}: no such file"
        try:
            import yaml
        except ImportError:
            return ""
        try:
            with open(f) as fh:
                doc = yaml.safe_load(fh)
        except OSError as e:
            return f"parameter file {f}: {e.strerror}"
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f" (line {mark.line + 1})" if mark is not None else ""
            return f"parameter file {f}: not valid YAML{where}: {getattr(e, 'problem', None) or e}"
        if not isinstance(doc, dict):
            return (f"parameter file {f}: expected a mapping of node sections (e.g. /**/shaft:), "
                    f"got {type(doc).__name__}")
    return ""


def one_blas_thread():
    """One BLAS thread for the whole plant process, where it steps and
    builds (a rotor's speed bands, a bearing change's maps, the modes).
    Multithreaded OpenBLAS on the simulation thread stalled a rotor's
    150 -> 250 rad/s ramp for 18-32 s (1.5 s with one thread): its threads
    spin-wait for work and take the cores from the loop and the executor.
    threadpoolctl when installed (a runtime requirement); else nothing."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return None
    return threadpool_limits(limits=1, user_api="blas")


def init_error_text(e: Exception) -> str:
    """rcl's init error in one line: the file and rcl's reason, without its source locations."""
    text = str(e).replace("failed to initialize rcl: ", "")
    text = re.sub(r", at /[^,]*", "", text).strip()
    m = re.match(r"Couldn't parse params file: '--params-file (.*?)'\. Error: (.*)", text)
    return f"parameter file {m.group(1)}: {m.group(2)}" if m else text


def serve(name: str, make, start, finish, args=None) -> int:
    """The process of a plant node: ``make()`` the node (StartupError: exit
    2 with the message), ``start(node)``, spin until a signal (SIGINT,
    SIGTERM, SIGHUP: a closed terminal must still finish the MCAP) or the
    run's end, then ``finish(node)`` in any case."""
    import faulthandler
    import sys
    # Three threads share the GIL (executor, simulation, MCAP writer); with
    # the default 5 ms switch interval the simulation thread, woken by its
    # tick or an input, could wait up to 5 ms for the writer to let it run.
    sys.setswitchinterval(1e-4)
    argv = list(sys.argv if args is None else args)
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if any(a in ("-h", "--help") for a in own):
        print(usage(name))
        return 0
    problem = params_file_problem(argv)
    if problem:
        print(f"{name}: {problem}", file=sys.stderr)
        return 2
    blas = one_blas_thread()      # noqa: F841  (held for the process's life)
    try:
        rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    except Exception as e:          # rclpy's RCLError: arguments or a parameter file rcl cannot parse
        print(f"{name}: {init_error_text(e)}", file=sys.stderr)
        return 2
    node = executor = None
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, lambda signum, frame: stop.set())
    try:
        node = make()
        start(node)
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and not node.finished.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except StartupError as e:
        print(f"{name}: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()      # before the node: its wait may still hold the node's entities
        if node is not None:
            finish(node)             # the MCAP file is finished: nothing recorded can be lost from here
            # Once, at the end of a follow run on a loaded machine, destroy_node
            # never returned (100 % CPU inside rclpy, holding the interpreter);
            # then the process ends after TEARDOWN_S with every thread's stack
            # on stderr and exit status 1, instead of never ending.
            faulthandler.dump_traceback_later(TEARDOWN_S, exit=True)
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        faulthandler.cancel_dump_traceback_later()
    return 0


def _finish(node):
    node.plant.publish_diagnostics()   # final figures into the log
    node.plant.close()


def main(args=None):
    return serve("shaft_node", ShaftNode, lambda node: node.plant.activate(), _finish, args)


if __name__ == "__main__":
    import sys
    sys.exit(main())
