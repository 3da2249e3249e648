"""`fracdamp analyze` and `fracdamp replay` subcommands."""
from __future__ import annotations


def _windows(text):
    """A:B[,C:D...]: seconds from the run's start, 0 <= A < B."""
    import argparse
    import math
    out = []
    for part in text.split(","):
        try:
            a, b = (float(x) for x in part.split(":"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part!r}: expected A:B (seconds from the run's start)") from None
        if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b):
            raise argparse.ArgumentTypeError(f"{part!r}: expected 0 <= A < B")
        out.append((a, b))
    return out


def cmd_analyze(a):
    from .analyze import analyze
    from .reader import NotAFracdampRun
    try:
        res = analyze(a.runs, a.out, windows=None if a.windows is None else a.windows,
                      progress=not a.quiet, frf=a.frf)
    except NotAFracdampRun as e:
        raise ValueError(str(e)) from None
    if a.json:
        return {"runs": res["runs"], "figures": res["figures"]}
    return res["text"] + "\n\nfigures: " + ", ".join(res["figures"])


def cmd_replay(a):
    from .reader import NotAFracdampRun
    from .replay import replay
    try:
        n = replay(a.run, rate=a.rate, topics=a.topics or None, publish_clock=a.clock,
                   prefix=a.prefix, progress=not a.quiet, delay=a.delay)
    except NotAFracdampRun as e:
        raise ValueError(str(e)) from None
    return f"replayed {n} messages from {a.run}"


def _fix(text):
    """--fix k=2e4 (every bearing) or --fix left.alpha=0.5 (one)."""
    name, sep, value = text.partition("=")
    if not sep:
        raise ValueError(f"--fix {text!r}: expected NAME=VALUE, e.g. k=2e4 or left.alpha=0.5")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise ValueError(f"--fix {text!r}: {value!r} is not a number") from None


def cmd_identify(a):
    import os

    from .identify import identify, load_run, plot_fit, public, summary_text
    from .reader import NotAFracdampRun
    if a.symmetric and a.per_bearing:
        raise ValueError("--symmetric and --per-bearing exclude each other")
    if len(a.run) != 1:
        raise ValueError(f"identify fits one run, got {len(a.run)} files ({', '.join(a.run[:3])}"
                         f"{', ...' if len(a.run) > 3 else ''}): name one (the node's log says 'recording to "
                         f"FILE'; runs/latest is the newest run)")
    a.run = a.run[0]
    try:
        fixed = dict(_fix(t) for t in a.fix)
        band = None
        if a.band:
            lo, _, hi = a.band.partition(":")
            band = (float(lo), float(hi))
            if not 0 <= band[0] < band[1]:
                raise ValueError(f"--band {a.band}: expected F0:F1 with 0 <= F0 < F1 (Hz)")
        data = load_run(a.run)
    except NotAFracdampRun as e:
        raise ValueError(str(e)) from None
    res = identify(data, symmetric=a.symmetric, per_bearing=a.per_bearing, fixed=fixed, band=band)
    out_dir = a.out or os.path.dirname(os.path.abspath(a.run))
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.splitext(os.path.basename(os.path.realpath(a.run)))[0]
    res["plot"] = plot_fit(res, data, os.path.join(out_dir, f"{stem}_identify.png"))
    if a.json:
        return public(res)
    return summary_text(res) + f"\nplot: {res['plot']}"


def cmd_paper(a):
    from .paper import make_paper
    res = make_paper(a.out, quick=a.quick, progress=not a.quiet)
    return f"wrote {res['report']} and {len(res['files'])} files in {a.out}"


def register(sub):
    p = sub.add_parser("paper", help="regenerate the paper's figures and a report")
    p.add_argument("--out", required=True)
    p.add_argument("--quick", action="store_true", help="small, fast version (used by the tests)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_paper)
    p = sub.add_parser("analyze", help="plots, spectra and a summary of recorded runs")
    p.add_argument("runs", nargs="+", help="MCAP files written by shaft_node")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--frf", action="store_true",
                   help="also the frequency response (H1, coherence) from the recorded force, with the model's")
    p.add_argument("--windows", type=_windows, default=None,
                   help="spectrum windows in seconds from the start of the run, e.g. 0:0.2,0.8:1.0 "
                        "(default: first and last 20%% of the run)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_analyze)
    p = sub.add_parser("identify", help="fit the bearings' k, c, alpha from a recorded run "
                                         "(applied_inputs and end_displacement)")
    p.add_argument("run", nargs="+", help="MCAP file of one excited run (e.g. by `excite`; runs/latest: "
                                          "the newest)")
    p.add_argument("--symmetric", action="store_true", help="one set (k, c, alpha) for every bearing")
    p.add_argument("--per-bearing", action="store_true",
                   help="fit each bearing even where the run cannot tell them apart")
    p.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a value: k=2e4 (every bearing) or left.alpha=0.5; repeatable")
    p.add_argument("--band", default=None, metavar="F0:F1",
                   help="frequency band of the fit in Hz (default: where the input carries 99%% of its power)")
    p.add_argument("--out", default=None, help="directory of the plot (default: beside the run)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_identify)
    p = sub.add_parser("replay", help="publish a recorded run back onto its topics")
    p.add_argument("run")
    p.add_argument("--rate", type=float, default=1.0, help="time scale (2 = twice as fast)")
    p.add_argument("--delay", type=float, default=0.0,
                   help="seconds to wait after creating the publishers (discovery), as ros2 bag play --delay")
    p.add_argument("--topics", nargs="*", default=None, help="only these (full) topic names")
    p.add_argument("--clock", action="store_true", help="also publish /clock from the log times")
    p.add_argument("--prefix", default="", help="prepend to every topic (avoid clashing with a live plant)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_replay)
