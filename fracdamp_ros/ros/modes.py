"""What the node computes beside the stepping, each on a thread of its own
(:class:`fracdamp_ros.background.LatestJob`: a burst of requests coalesces
to the newest):

* ``modes``: the complex eigenmodes of the plant (when its description has
  modes), solved at the start and after every change; published latched on
  ``eigenmodes`` and handed to the simulation (under its lock) for the
  modal quantities; ``compute_eigenmodes`` answers with them;
* ``system``: a change of the live parameters (bearings, the oscillator's
  c, k, α) built off the simulation thread (the composed propagator takes
  ~0.1 s) and swapped in under the simulation's lock at a step boundary;
* the model's poles (``ModelSpec.poles``; the shaft's and the
  oscillator's: of the ``oscillator.*`` parameters, closed form, at once):
  ``poles`` and ``compute_poles``, published again when a change moves them.

``error`` (the last modes error, '' if none) is written on the modes
thread and read by the diagnostics: a str assignment, handed over whole.
"""
from __future__ import annotations

import time

from ..background import LatestJob
from ..models import MODELS
from ..params import plant_config
from .channels import to_json


class _Yield:
    """Awaitable that gives the executor one turn: an rclpy task that yields
    is resumed at the executor's next wake-up (new work, a guard condition,
    or its spin timeout)."""

    def __await__(self):
        yield


def answer(resp, doc, ok=True):
    """Every Trigger answer: strict JSON, or a refusal that says why."""
    try:
        resp.message = to_json(doc)
        resp.success = ok
    except (TypeError, ValueError) as e:
        resp.success = False
        resp.message = to_json({"error": f"result not representable in JSON: {e}"})
    return resp


class Computations:
    def __init__(self, node, sim):
        self.node, self.sim, self.log = node, sim, node.get_logger()
        self.error = ""
        self._poles_sent = None          # the last poles document published (executor thread only)
        # the guard condition wakes the executor when modes are in, so that
        # waiting compute_eigenmodes requests resume at once
        self._modes_in = node.create_guard_condition(lambda: None)
        self.modes = LatestJob(self._solve_modes, self._modes_solved, on_ready=self._modes_in.trigger, name="modes")
        self.system = LatestJob(self._build_system, self._system_built, name="system")
        try:        # the BLAS libraries found once: a scan reads /proc/self/maps holding the interpreter ~10 ms
            from threadpoolctl import ThreadpoolController
            self._blas = ThreadpoolController()
        except ImportError:
            self._blas = None

    def start(self) -> None:
        """The poles, and the first modes before the clock starts."""
        self.publish_poles()
        sim = self.sim
        if sim.desc.has_modes:
            if sim.desc.modes_follow:               # solved again as the state moves on (a rotor's speed)
                sim.modes_due = lambda: self.modes.submit(None)
                sim.modes_asked = sim.plant.modes_point()
            self.modes.submit(None)                 # the plant's own system
            self.modes.wait(self.modes.generation, timeout=30.0)

    def change(self, params: dict, changed: dict) -> None:
        """Parameters changed (validated): rebuild what they change."""
        desc = self.sim.desc
        if any(k.startswith(desc.live_params) for k in changed):
            gen = self.system.submit(plant_config(params))
            if desc.has_modes:
                # solved once that system is in: one build at a time beside the
                # loop (a build and a solve at once took both cores from it)
                self.modes.submit(gen)
        self.publish_poles(changed_only=True)

    def publish_latched(self) -> None:
        """The poles and the newest modes again (a recording started after
        they were solved gets them)."""
        self.publish_poles()
        sim = self.sim
        with sim.lock:
            modes = sim.modes
        if modes is not None:
            t = sim.stamp_now()
            sim.out.emit([(t, "eigenmodes", sim.out.make("eigenmodes", t, modes))])

    def destroy(self) -> None:
        self.node.destroy_guard_condition(self._modes_in)

    def wait_for_system(self) -> None:
        """Until the newest change is swapped in (lockstep: it acts from the next sample)."""
        self.system.wait(self.system.generation, timeout=30.0)

    def close(self) -> None:
        self.system.close()
        self.modes.close()

    # ---------------------------------------------------------------- poles
    def poles_doc(self):
        try:
            return MODELS[self.sim.params["model"]].poles(plant_config(self.sim.params))
        except (ValueError, ArithmeticError) as e:
            self.log.error(f"poles: {e}")
            return None

    def publish_poles(self, changed_only: bool = False) -> None:
        """The poles, latched (``changed_only``: when they differ from the last published)."""
        if not self.sim.out.has("poles"):      # a model without a poles output (the rotor)
            return
        doc = self.poles_doc()
        if changed_only and doc == self._poles_sent:
            return
        self._poles_sent = doc
        if doc is not None:
            t = self.sim.stamp_now()
            self.sim.out.emit([(t, "poles", self.sim.out.make("poles", t, doc))])

    def srv_poles(self, req, resp):
        doc = self.poles_doc()
        if doc is None:
            return answer(resp, {"error": "invalid oscillator parameters"}, ok=False)
        return answer(resp, doc)

    # --------------------------------------------------------------- system
    def _build_system(self, cfg):        # on the system thread
        # One BLAS thread while it builds: a second one would take the core
        # the simulation runs on (10 bearing changes cost 22 late ticks with
        # two BLAS threads, 10 with one), for the ~0.2 s of the build only.
        if self._blas is None:                   # threadpoolctl is optional: then the build shares the cores
            return self.sim.plant.prepare_change(cfg)
        with self._blas.limit(limits=1, user_api="blas"):
            return self.sim.plant.prepare_change(cfg)

    def _system_built(self, gen, prepared, err):   # on the system thread
        if err is not None:          # validated before it was accepted: should not happen
            self.log.error(f"the change could not be built: {err}")
            return
        sim = self.sim
        with sim.lock:               # at a step boundary: the sim thread holds the lock while it steps
            t = time.perf_counter()
            sim.plant.apply_change(prepared)
            sim.stats["swap_ms"] = (time.perf_counter() - t) * 1e3

    # ---------------------------------------------------------------- modes
    def _solve_modes(self, after):       # on the modes thread
        """The modes of the plant's present system; ``after``: a system
        generation to wait for first (None: the system as it is)."""
        if after is not None:
            self.system.wait(after, timeout=30.0)
        with self.sim.lock:
            start = self.sim.modes
            system = self.sim.plant.modes_system(None)
        return self.sim.plant.solve_modes(system, self.sim.params["modal.modes"], start)

    def _modes_solved(self, gen, modes, err):   # on the modes thread
        if err is not None:
            self.error = f"eigenmodes: {err}"
            self.log.error(self.error)
            return
        sim = self.sim
        with sim.lock:
            sim.modes = modes
        self.error = ""
        t = sim.stamp_now()
        sim.out.emit([(t, "eigenmodes", sim.out.make("eigenmodes", t, modes))])

    async def srv_eigen(self, req, resp):
        """Answers with the modes of the parameters current at the request.
        A coroutine: while the modes thread is still solving after a change,
        it yields, and the executor serves everything else."""
        if not self.sim.desc.has_modes:
            return answer(resp, {"error": f"model {self.sim.desc.name} has no eigenmodes: use compute_poles"},
                          ok=False)
        gen = self.modes.generation
        while not self.modes.ready(gen):
            await _Yield()
        modes, err = self.modes.result()
        if err is not None:
            return answer(resp, {"error": f"eigenmodes: {err}"}, ok=False)
        return answer(resp, modes.as_dict(shapes=True))
