"""The command lines' shared argument types: finite numbers and counts
within the node's own parameter ranges (one set of limits for the node and
every command line), the parser that takes ``--k -1e4`` as a value, and the
shaft's geometry flags, which every model's verbs that build a beam use."""
from __future__ import annotations

import argparse

from .core.choices import check_number


def finite(name, param: str | None = None):
    """A finite number for ``--name``; with ``param`` (a node parameter),
    within that parameter's range: one set of limits for the node and the
    command line (a length of 1500 m, mm typed as m, is refused by both)."""
    def conv(text):
        try:
            v = check_number(f"--{name}", text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        if param is not None:
            from .params import PARAMS
            lo, hi = PARAMS[param].range
            if not lo <= v <= hi:
                raise argparse.ArgumentTypeError(f"--{name} must be within [{lo:g}, {hi:g}] "
                                                 f"(the node's {param}), got {text}")
        return v
    return conv


def count(name, param: str):
    """An integer for ``--name`` within node parameter ``param``'s range."""
    def conv(text):
        from .params import PARAMS
        lo, hi = PARAMS[param].range
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--{name} must be an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"--{name} must be within [{lo}, {hi}] (the node's {param}), got {v}")
        return v
    return conv


class Parser(argparse.ArgumentParser):
    """No abbreviated options (``--mod`` is not ``--modes``), and negative
    numbers in any notation are values (``--k -1e4``), not options."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        import re
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-inf$|^-nan$")


def geometry_args(p):
    """The shaft's geometry and the end bearings' k, c, α: the flags of
    `modes`, `simulate`, `campbell` and `unbalance`."""
    p.add_argument("--length", type=finite("length", "shaft.length"), default=1.0, help="m")
    p.add_argument("--diameter", type=finite("diameter", "shaft.diameter"), default=0.04, help="m")
    p.add_argument("--youngs-modulus", type=finite("youngs-modulus", "shaft.youngs_modulus"), default=210e9,
                   help="Pa")
    p.add_argument("--density", type=finite("density", "shaft.density"), default=7900.0, help="kg/m^3")
    p.add_argument("--elements", type=count("elements", "shaft.elements"), default=60)
    p.add_argument("--k", type=finite("k", "bearing_left.k"), default=1e4, help="both end bearings: k (N/m)")
    p.add_argument("--c", type=finite("c", "bearing_left.c"), default=50.0, help="both end bearings: c (N s^α/m)")
    p.add_argument("--alpha", type=finite("alpha", "bearing_left.alpha"), default=1.0, help="both end bearings: α")


def geometry_from(a):
    """The ShaftGeometry of :func:`geometry_args`' flags."""
    from .core.shaft import ShaftGeometry
    return ShaftGeometry(a.length, a.diameter, a.youngs_modulus, a.density, a.elements)


def sweep_run_args(p, batch: int, where_example: str) -> None:
    """How a sweep runs and reports (``fracdamp sweep``, ``fracdamp rotor
    sweep``: ``fracdamp_ros.sweep.run_and_report`` reads these)."""
    p.add_argument("--out", required=True, help="results directory (a sweep resumes there)")
    p.add_argument("--workers", type=int, default=None,
                   help="local cluster workers (default: one per core; 0: in this process)")
    p.add_argument("--scheduler", default=None, help="an existing Dask scheduler, tcp://HOST:PORT")
    p.add_argument("--batch", type=int, default=batch, help="points per task")
    p.add_argument("--where", default=None, help=f'the region to find, e.g. "{where_example}"')
    p.add_argument("--plot", nargs="*", default=None, metavar="COLUMN", help="heat maps of these columns")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--json", action="store_true")
