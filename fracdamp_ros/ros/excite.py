"""`ros2 run fracdamp_ros excite`: an excitation for the plant.

    ros2 run fracdamp_ros excite --ros-args -p signal:=chirp -p target:=force -p node:=30 \\
        -p amplitude:=20.0 -p f0:=1.0 -p f1:=200.0 -p duration:=20.0 [-r __ns:=/rig1]

Publishes a signal (``fracdamp_ros.signals``) at ``rate`` on the relative
``force`` (frame ``node_<node>``), ``base_excitation_stamped`` (two-column
files: y_left, y_right) or, with ``bearings``, ``base_excitation_joints``
(a column per bearing, or one for all), each message stamped with the ROS time it must act
at and sent ``lead`` seconds ahead; the plant holds each value until the
next (its stamped-input semantics).  After the signal it sends zeros for
``settle`` seconds, the last one stamped at duration + settle: the input
returns to rest, and a plant in ``sync.mode: follow`` runs up to that
stamp (its last step then acts with the zero before it).

With ``use_sim_time`` it follows the plant's /clock: it starts at the
first clock value it receives (0 included: a follow or lockstep plant
waits at 0 for its inputs) and stays ``lead`` ahead of it, so a follow run
records the same thing on any machine.  Exits 0 when done, and quietly on
SIGINT or SIGTERM; a bad parameter exits 2 with a message.  Until a plant
subscribes it says what it waits for and sleeps (no busy wait); with none
after ``wait_timeout`` seconds it exits 2 saying so.  A progress line every
2 s.
"""
from __future__ import annotations

import os
import signal
import sys
import threading

from geometry_msgs.msg import Vector3Stamped, WrenchStamped
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ..signals import SIGNALS, samples
from .messages import stamp_msg

TARGETS = ("force", "base")

# name: (default, description, range or None)
PARAMS = {
    "signal": ("sine", f"one of {SIGNALS}", None),
    "target": ("force", f"one of {TARGETS}: force at node_<node>, or base_excitation_stamped", None),
    "node": (30, "node of the force (frame node_<node>)", (0, 100000)),
    "amplitude": (1.0, "amplitude (N, or m for the base); RMS for random", (-1e9, 1e9)),
    "f0": (1.0, "sine frequency, chirp start (Hz)", (1e-6, 1e6)),
    "f1": (100.0, "chirp end, random band edge (Hz)", (1e-6, 1e6)),
    "duration": (10.0, "length of the signal (s)", (1e-6, 1e7)),
    "rate": (1000.0, "samples per second (Hz)", (1e-3, 1e6)),
    "lead": (0.05, "sent this long ahead of the time it acts (s)", (0.0, 10.0)),
    "settle": (0.0, "zeros sent after the signal (s): a follow plant records the free decay", (0.0, 1e6)),
    "width": (0.001, "impulse width (s)", (1e-9, 1e6)),
    "period": (1.0, "impulse period (s)", (1e-9, 1e6)),
    "seed": (0, "random seed", (0, 2**31 - 1)),
    "file": ("", "CSV of t, value [, value] for signal file", None),
    "scale": (1.0, "factor on the file's values", (-1e9, 1e9)),
    "wait_timeout": (60.0, "give up (exit 2) when no plant subscribes to the target topic within this (s)",
                     (0.1, 1e7)),
    "bearings": ("", "target base: the plant's bearings, comma-separated (a,mid,b): base_excitation_joints, "
                 "each bearing moved alike (or by its column of a file); empty: base_excitation_stamped "
                 "(two bearings)", None),
}


def _descriptor(default, desc, rng) -> ParameterDescriptor:
    """Dynamically typed, so that a value of the wrong type reaches
    :func:`_checked` (a clear message) instead of an rclpy traceback."""
    kind = "double; an integer is accepted" if isinstance(default, float) else type(default).__name__
    span = f", {rng[0]:g} .. {rng[1]:g}" if rng is not None else ""
    return ParameterDescriptor(description=f"{desc} [{kind}{span}]", dynamic_typing=True)


def _checked(name: str, value):
    """``value`` of parameter ``name`` as its table type, or ValueError."""
    default, _desc, rng = PARAMS[name]
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, float) and number:
        value = float(value)
    elif isinstance(default, int) and not (isinstance(value, int) and not isinstance(value, bool)):
        raise ValueError(f"parameter {name} must be an integer, got {value!r}")
    elif isinstance(default, float) or not isinstance(value, type(default)):
        raise ValueError(f"parameter {name} must be a {'number' if isinstance(default, float) else 'string'}, "
                         f"got {value!r}")
    if rng is not None and not rng[0] <= value <= rng[1]:
        raise ValueError(f"parameter {name} must be within [{rng[0]:g}, {rng[1]:g}], got {value!r}")
    return value


class Excite(Node):
    def __init__(self):
        super().__init__("excite", automatically_declare_parameters_from_overrides=False)
        p = {name: _checked(name, self.declare_parameter(name, default, _descriptor(default, desc, rng)).value)
             for name, (default, desc, rng) in PARAMS.items()}
        if p["target"] not in TARGETS:                 # (samples() names a bad signal itself)
            raise ValueError(f"target must be one of {TARGETS}, got {p['target']!r}")
        self.params = p
        self.tau, values = samples(p["signal"], float(p["rate"]), float(p["duration"]),
                                   amplitude=float(p["amplitude"]), f0=float(p["f0"]),
                                   f1=float(p["f1"]), width=float(p["width"]),
                                   period=float(p["period"]), seed=int(p["seed"]), path=p["file"],
                                   scale=float(p["scale"]))
        # zeros over the settle, up to the closing one at duration + settle
        n_zero = int(round(float(p["settle"]) * float(p["rate"]))) + 1
        self.tau = np.arange(self.tau.size + n_zero) / float(p["rate"])
        self.values = np.concatenate([values, np.zeros((n_zero,) + values.shape[1:])])
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_ALL)
        self.bearings = [b.strip() for b in p["bearings"].split(",") if b.strip()]
        if p["target"] == "force":
            self.pub = self.create_publisher(WrenchStamped, "force", qos)
        elif self.bearings:
            self.pub = self.create_publisher(JointState, "base_excitation_joints", qos)
        else:
            self.pub = self.create_publisher(Vector3Stamped, "base_excitation_stamped", qos)
        self.lead_ns = int(float(p["lead"]) * 1e9)   # sent this far ahead of the time it acts
        self.sent = 0
        self.t_start = None        # ROS time of τ = 0
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.clock_ns = None       # sim time: the newest /clock received (0 included)
        if self.sim_time:
            self.create_subscription(Clock, "/clock", self._on_clock, 10)

    def _on_clock(self, msg):
        self.clock_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def _now(self):
        """ROS time (ns), or None while a sim-time clock has not been seen."""
        if self.sim_time:
            return self.clock_ns
        return self.get_clock().now().nanoseconds

    def message(self, k: int, stamp_ns: int):
        v = self.values[k]
        if self.params["target"] == "force":
            m = WrenchStamped()
            m.header.frame_id = f"node_{int(self.params['node'])}"
            m.wrench.force.y = float(v)
        elif self.bearings:
            m = JointState()
            m.name = list(self.bearings)
            m.position = [float(x) for x in v] if getattr(v, "ndim", 0) else [float(v)] * len(self.bearings)
        else:
            m = Vector3Stamped()
            m.vector.x, m.vector.y = (float(v[0]), float(v[1])) if getattr(v, "ndim", 0) else (float(v), float(v))
        m.header.stamp = stamp_msg(stamp_ns)
        return m

    def waiting_for(self) -> str:
        """What the start waits for ('' once started)."""
        if self.t_start is not None:
            return ""
        if self.pub.get_subscription_count() == 0:
            return f"a plant subscribed to {self.pub.topic_name}"
        now = self._now()
        if now is None or (not self.sim_time and now == 0):
            return "/clock" if self.sim_time else "the ROS clock"
        return ""

    def next_due(self):
        """Seconds of ROS time until the next sample is due to be sent (0: now), or None (sim time)."""
        if self.t_start is None or self.sent >= self.tau.size or self.sim_time:
            return None
        stamp = self.t_start + int(round(self.tau[self.sent] * 1e9))
        return max(0.0, (stamp - self.lead_ns - self._now()) * 1e-9)

    def step(self) -> bool:
        """Send every sample due within ``lead``; False when all are sent."""
        now = self._now()
        if self.t_start is None:
            if self.waiting_for():
                return True                  # no clock yet, or no plant yet
            # sim time: from the plant's clock itself (it waits for us); real time: lead ahead of now
            self.t_start = now if self.sim_time else now + self.lead_ns
        while self.sent < self.tau.size:
            stamp = self.t_start + int(round(self.tau[self.sent] * 1e9))
            if stamp - self.lead_ns > now:
                break
            self.pub.publish(self.message(self.sent, stamp))
            self.sent += 1
        return self.sent < self.tau.size


def main(args=None):
    import time
    argv = list(sys.argv if args is None else args)
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if any(a in ("-h", "--help") for a in own):
        print(__doc__.strip())
        print("\nparameters:")
        for name, (default, desc, _rng) in PARAMS.items():
            print(f"  {name} (default {default!r}): {desc}")
        return 0
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node = None
    try:
        node = Excite()
        tty = sys.stdout.isatty()
        log = node.get_logger()
        t0 = last = time.monotonic()
        said = ""
        while not stop.is_set() and rclpy.ok() and node.step():
            waiting = node.waiting_for()
            if waiting:
                if waiting != said:
                    said = waiting
                    log.info(f"waiting for {waiting}")
                if time.monotonic() - t0 > float(node.params["wait_timeout"]):
                    print(f"excite: gave up waiting for {waiting} after wait_timeout = "
                          f"{node.params['wait_timeout']:g} s; is the plant running, in this namespace and "
                          "ROS_DOMAIN_ID?", file=sys.stderr)
                    return 2
                rclpy.spin_once(node, timeout_sec=0.05)          # no busy wait
                continue
            due = node.next_due()
            # asleep until the next sample is due (real time) or a /clock arrives (sim time)
            rclpy.spin_once(node, timeout_sec=0.01 if due is None else min(due, 0.01))
            if time.monotonic() - last >= 2.0:
                last = time.monotonic()
                line = f"excite {node.params['signal']}: {node.sent}/{node.tau.size} samples sent"
                if tty:
                    print(f"\r{line}", end="", flush=True)
                else:
                    log.info(line)
        # the reliable writer delivers the last ones before we go
        delivered = not stop.is_set() and node.pub.wait_for_all_acked(Duration(seconds=5))
        if tty:
            print(f"\rexcite {node.params['signal']}: {node.sent}/{node.tau.size} sent")
        if delivered:
            # Every sample is acknowledged by every plant: nothing is left to
            # do, so end here without destroying the node.  On a loaded
            # machine that destruction was seen to spin inside rclpy/Fast DDS
            # for minutes, holding the interpreter; the plants drop this
            # participant at the end of its lease instead.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)
    except ValueError as e:
        print(f"excite: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if rclpy.ok():     # its wait may hold the node's entities (see shaft_node.serve)
                rclpy.get_global_executor().shutdown()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
