"""Every choice the package offers, defined once, and the shared validators
(the models are a registry of their own: ``fracdamp_ros.models.MODELS``).

The parameter table (``fracdamp_ros.params``), the command line and the
error messages all read these tuples (as scipy's ``METHODS`` feeds its
dispatcher and its messages), so a new choice is added here only.
"""
from __future__ import annotations

import math

GL_FORMS = ("caputo", "riemann_liouville")            # the GL derivative of a sampled signal
FORMS = GL_FORMS + ("paper_literal",)                 # the integrator's history: + eq. (22) as printed
HISTORIES = ("soe", "full")                           # bounded sum of exponentials | exact, growing
SCHEMES = ("newmark", "euler")                        # 1-DOF responses: implicit | the paper's explicit
EXCITATIONS = ("ic", "impulse", "step", "force")      # 1-DOF responses
# the node: against its clock | in step with a controller | behind an open-loop source's stamps
SYNC_MODES = ("free", "lockstep", "follow")
# the inputs lockstep and follow can wait for
SYNC_TOPICS = ("force", "base_excitation", "base_excitation_stamped", "base_excitation_joints", "joint_commands")


def check_choice(name: str, value, choices: tuple) -> str:
    """``value`` if it is one of ``choices``, else ValueError naming both."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")
    return value


def check_number(name: str, x, *, positive: bool = False, nonnegative: bool = False) -> float:
    """``x`` as a finite float (> 0 or ≥ 0 when asked), else ValueError naming it."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {x!r}") from None
    if not math.isfinite(v) or (positive and v <= 0) or (nonnegative and v < 0):
        kind = " positive" if positive else " non-negative" if nonnegative else ""
        raise ValueError(f"{name} must be a finite{kind} number, got {x!r}")
    return v
