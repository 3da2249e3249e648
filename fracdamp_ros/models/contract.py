"""The contract between a model's plant and everything that drives it.

The node (``fracdamp_ros.ros``), the command line and the tests drive a
plant through these members only, and build every topic, service,
recording channel and drawing from its :class:`Description`; they know
nothing else of the model.  A plant keeps these rules:

1. ``describe()`` returns a :class:`Description` (named fields).  The node
   calls it once, after the build; what it lists is all the node offers:
   an input the description lacks has no topic, an output no publisher.
2. ``advance(n, at=())`` takes n steps of ``dt`` with the held inputs and
   returns an :class:`Advance`: every step's time, end displacement (one
   number per step, or x, y for a spinning model: the description's
   ``outputs`` says which shape) and bearing forces, and the state
   (``u_at``, ``v_at``) after each step number listed in ``at`` (1..n,
   increasing); with a ``probes`` output, the probes' rows too.  A step
   whose energy passes ``max_energy`` raises
   ``fracdamp_ros.core.newmark.NumericalDivergence`` (the node pauses the
   plant until a reset); nothing else may raise for inputs the caller
   validated.
3. Inputs are held until changed (zero-order hold) and act from the next
   step.  One setter per input the description lists: ``force`` →
   ``set_force(node, force, moment)``; ``base`` → ``set_base(*y)`` (one
   value per bearing); ``base_at`` → ``set_base_at(indices, values)``;
   ``joints`` → ``command_joints(indices, kinds, values)`` (``kinds``:
   "effort", or "velocity" for the ``velocity_joints``).  The caller has
   checked sizes, nodes and limits.
4. The present state: ``t`` (s), ``n_steps`` (since the last reset), ``u``
   and ``v`` (in ``joint_names`` order), ``end_displacement``,
   ``bearing_forces()`` (in ``force_labels`` or ``bearing_names`` order),
   and ``probe_readings()`` with a ``probes`` output.  ``substeps`` (the
   integrator's internal steps per step) and ``history_info()`` (a dict of
   the fractional history, for ``/diagnostics``; its ``"extra"``, if any,
   the model's own values there) describe how it steps;
   ``max_energy`` can be set.
5. ``reset()`` returns to rest with the history cleared and the inputs
   zeroed; with ``has_initial_deflection``, ``seismic_start(y)`` starts
   from the static deflection under ``y`` at the end and returns it.
6. Live parameters (names starting with one of ``live_params``):
   ``prepare_change(config)`` builds what the change needs (on a worker
   thread, reading the plant but changing nothing) and
   ``apply_change(prepared)`` swaps it in between steps (quickly: it runs
   under the simulation's lock).  State and history carry over.
7. With ``has_modes``: ``modes_system(config=None)`` (the system of the
   plant now, or of a configuration) and ``solve_modes(system, n,
   start=None)``, a result with ``FIELDS``, ``columns()``, ``omega`` and
   ``loss_factor`` (``fracdamp_ros.core.eigen``'s); with a ``modal``
   output, ``modal(u, v)`` → (q, q̇, energy) per mode; with
   ``modes_follow``, ``modes_point()`` and ``modes_outdated(point)`` say
   when the modes must be solved again (a rotor's speed).
8. Threads: every member is called from the simulation thread (under its
   lock) except ``prepare_change``, ``modes_system`` and ``solve_modes``,
   which run on worker threads and must only read the plant.
9. Optional: ``pace(real_time)``, called once after the build, says whether
   the node runs it freely in real time (where no step may wait: a plant
   may then prepare work off its thread, its results depending on when
   that work is done) or in a deterministic pacing (sim time, lockstep,
   follow), where it must not.

:class:`PlantBase` keeps rules 2–5 for any model stepped by one
``NewmarkGL`` (``fracdamp_ros.core.newmark``): a subclass sets
``end_dof``, holds ``force`` and ``base`` arrays, installs its integrator
with ``_set_integrator`` in ``reset``, and writes ``describe`` (the
oscillator, ``fracdamp_ros.core.plant.OscillatorPlant``, is the shortest
example).
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..core.plant import Advance, Description, Drawing, PlantBase

__all__ = ["Advance", "Description", "Drawing", "Plant", "PlantBase"]


@runtime_checkable
class Plant(Protocol):
    """What a plant is to the node (the rules above)."""

    substeps: int
    max_energy: float

    def describe(self) -> Description: ...
    def advance(self, n: int, at=()) -> Advance: ...
    def reset(self) -> None: ...
    def history_info(self) -> dict: ...
    def bearing_forces(self) -> np.ndarray: ...
    def prepare_change(self, config): ...
    def apply_change(self, prepared) -> None: ...
    def modes_system(self, config=None): ...

    @property
    def t(self) -> float: ...

    @property
    def n_steps(self) -> int: ...

    @property
    def u(self) -> np.ndarray: ...

    @property
    def v(self) -> np.ndarray: ...

    @property
    def end_displacement(self): ...
