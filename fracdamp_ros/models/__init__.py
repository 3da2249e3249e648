"""The models the plant can run, by name: one registry.

A model is a :class:`ModelSpec`: its own parameters, how they become a
configuration, how a configuration becomes a plant (an object keeping the
contract of :mod:`fracdamp_ros.models.contract`), and what the tools can do
with its runs.  The node (``model: <name>``), the parameter table, the
command line and ``fracdamp analyze`` find every model here and have no
branch on a model's name.

Built in: ``shaft`` (the paper's FE shaft), ``oscillator`` (its 1-DOF
oscillator) and ``rotor`` (the spinning rotor).  A model from another
package is registered by its distribution through the entry point group
``fracdamp_ros.models``, each entry naming a ModelSpec (or a function of no
argument returning one); in its ``setup.py``::

    entry_points={"fracdamp_ros.models": ["twodof = twodof_model:SPEC"]}

Nothing here changes for it.  The README's "Add a model" is a worked example.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import importlib
import re
from typing import Callable, NamedTuple

ENTRY_POINT_GROUP = "fracdamp_ros.models"
DEFAULT_MODEL = "shaft"       # a node without ``model``, and a recording made before runs named theirs

# the models of this package, imported when first asked for
BUILTIN = {"shaft": "fracdamp_ros.models.shaft:SPEC",
           "oscillator": "fracdamp_ros.models.oscillator:SPEC",
           "rotor": "fracdamp_ros.models.rotor:SPEC"}


class Param(NamedTuple):
    """One parameter of the node."""

    default: object          # its type is the parameter's type (an int is accepted for a float)
    description: str
    range: tuple | None      # (low, high), inclusive
    read_only: bool          # fixed once the node runs


_NAME = re.compile(r"[a-z][a-z0-9_]{0,30}")


def check_names(param: str, names, allow_empty: bool = False) -> tuple:
    """A list parameter's names (``bearings``, ``disks``, ...): distinct,
    lower case (letters, digits, _); at least one unless ``allow_empty``."""
    if (not isinstance(names, (list, tuple)) or not (names or allow_empty)
            or not all(isinstance(n, str) for n in names)):
        raise ValueError(f"parameter {param} must list {'' if allow_empty else 'at least one '}name(s), got {names!r}")
    bad = [n for n in names if not _NAME.fullmatch(n)]
    if bad or len(set(names)) != len(names):
        raise ValueError(f"parameter {param}: names must be distinct, lower case, letters, digits and _ "
                         f"(got {list(names)})")
    return tuple(names)


def _no_notes(cfg) -> list:
    return []


class RunAnalysis(NamedTuple):
    """A model's own reading of its runs, for ``fracdamp analyze``:
    ``summarize(path)`` → a result whose ``["summary"]`` is a JSON-able
    dict (its ``"model"`` the model's name), ``plot(result, out_dir, stem)``
    → the figures' paths, ``text(summary)`` → the summary as text."""

    summarize: Callable
    plot: Callable
    text: Callable


@dataclass(frozen=True)
class ModelSpec:
    """One model, as everything outside it sees it.

    ``parameters(**lists)``: the model's own parameters, ``{name: (default,
    description, (low, high) or None, read_only)}``, for the named items of
    each list parameter in ``lists`` (a rotor's ``disks``, say; called with
    none, the defaults).  The node adds the common ones
    (``fracdamp_ros.params.COMMON``: the step, the clock, the recording, the
    limits, the integrator's choices).  ``defaults``: the common
    parameters whose default this model changes.

    ``config(values)``: every parameter's value → the plant's configuration
    (any object), ValueError naming the parameter if they make no plant;
    the node validates a change by building it, so it must build nothing
    expensive.  ``build(config)``: the plant (``models.contract.Plant``).
    ``check(values)``: rules across parameters beyond ``config`` (ValueError).
    ``poles(config)``: the ``poles`` output's document, for a plant whose
    description has that output.  ``notes(config)``: lines the node logs
    at start (where a position was snapped to a node, say).

    ``analyze``: how ``fracdamp analyze`` reads a run of this model:
    ``"planar"`` (the end displacement's windows, spectrum and decay: any
    model whose ``end_displacement`` is one number), or a
    :class:`RunAnalysis` of its own.  ``identify``: ``fracdamp identify``
    can fit its bearings from a run.

    The command line: ``commands(subparsers)`` adds the model's own verbs
    to ``fracdamp`` (the rotor's ``campbell`` and ``unbalance``);
    ``simulate_args(parser)`` its flags of ``fracdamp simulate`` and
    ``simulate(args)`` runs ``fracdamp simulate --model <name>`` (returning
    what the command prints: text, or a JSON-able document).  ``sweep``:
    what ``fracdamp_ros.sweep`` computes per point of a spec naming this
    model (``columns(spec)``, ``evaluate(point, spec)``, importable where a
    Dask worker runs)."""

    name: str
    summary: str
    parameters: Callable[..., dict]
    config: Callable[[dict], object]
    build: Callable[[object], object]
    lists: tuple = ()
    defaults: Mapping = field(default_factory=dict)
    check: Callable[[dict], None] | None = None
    poles: Callable[[object], dict] | None = None
    notes: Callable[[object], list] = _no_notes
    analyze: object = "planar"
    identify: bool = False
    commands: Callable | None = None
    simulate_args: Callable | None = None
    simulate: Callable | None = None
    sweep: object = None          # design maps: an object with columns(spec), evaluate(point, spec)


class Registry(Mapping):
    """``name → ModelSpec``: the built-in models and those of the installed
    distributions (entry point group ``fracdamp_ros.models``), found once.
    A plug-in that fails to load, or takes a built-in's name, is left out
    and its problem kept in :attr:`problems` (and named when it is asked for)."""

    def __init__(self, builtin: dict):
        self._builtin = dict(builtin)
        self._specs: dict | None = None
        self._loaded: dict = {}
        self.problems: dict = {}

    @staticmethod
    def _load(target: str):
        module, _, attr = target.partition(":")
        obj = getattr(importlib.import_module(module), attr)
        return obj() if callable(obj) and not isinstance(obj, ModelSpec) else obj

    def _all(self) -> dict:
        if self._specs is None:
            from importlib.metadata import entry_points
            specs = {name: self[name] for name in self._builtin}
            for ep in entry_points(group=ENTRY_POINT_GROUP):
                where = f"{ep.value} ({ep.dist.name if ep.dist else 'unknown distribution'})"
                if ep.name in specs:
                    self.problems[ep.name] = f"{where}: the name of a model already registered"
                    continue
                try:
                    spec = ep.load()
                    spec = spec() if callable(spec) and not isinstance(spec, ModelSpec) else spec
                except Exception as e:             # a broken plug-in leaves the others usable
                    self.problems[ep.name] = f"{where} failed to load: {type(e).__name__}: {e}"
                    continue
                if not isinstance(spec, ModelSpec) or spec.name != ep.name:
                    self.problems[ep.name] = f"{where} is not a ModelSpec named {ep.name!r}"
                    continue
                specs[ep.name] = spec
            self._specs = specs
        return self._specs

    def __getitem__(self, name: str) -> ModelSpec:
        if isinstance(name, str) and name in self._builtin:      # no plug-in imported for a built-in
            if name not in self._loaded:
                self._loaded[name] = self._load(self._builtin[name])
            return self._loaded[name]
        specs = self._all() if isinstance(name, str) else {}
        if name in specs:
            return specs[name]
        why = f": {self.problems[name]}" if name in self.problems else ""
        raise ValueError(f"model must be one of {tuple(self._all())} (or a model an installed package "
                         f"registers in {ENTRY_POINT_GROUP}), got {name!r}{why}")

    def __iter__(self):
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())

    def __contains__(self, name) -> bool:
        return name in self._all()


MODELS = Registry(BUILTIN)
