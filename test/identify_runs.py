"""The identification runs the tests record: three rigs, a chirp from
`excite` on the plant's clock, the plant in ``sync.mode: follow`` (sim
time), so that every run is the same on any machine, however busy."""
import numpy as np
from rosutil import follow_runs
from rosutil import recorded as messages_of

from fracdamp_ros.core.shaft import ShaftGeometry

GEOM = ShaftGeometry()
MID = GEOM.elements // 2
SETTLE_S = 1.0

# name: (left (k, c, alpha), right, force node, chirp seconds).  One set of
# three parameters is well determined by a 6 s chirp (offline, over three
# noise draws at 1 %, its errors stayed within half the targets: 3.3 s a
# fit, against 8.6 s for 15 s); the unequal rig's six, and their intervals,
# need the 15 s.
CASES = {
    "soft": ((2e4, 300.0, 0.5), (2e4, 300.0, 0.5), MID, 6.0),
    "stiff_damped": ((1e4, 1000.0, 0.3), (1e4, 1000.0, 0.3), MID, 6.0),
    "unequal": ((2e4, 300.0, 0.5), (1e4, 1000.0, 0.3), 15, 15.0),
}


def record_runs(install, tmp_path_factory, ros, names):
    """The issue runs ``names`` (of CASES) recorded by the installed node,
    side by side in their own namespaces: a chirp 1-200 Hz, 20 N (its length
    in CASES), by `excite` on the plant's clock, then 1 s of rest; the plants follow its stamps (sim
    time) and stop themselves at the end."""
    runs = []
    for name in names:
        left, right, node, chirp_s = CASES[name]
        plant = ["end_displacement_rate:=1000.0", f"run.duration:={chirp_s + SETTLE_S}"] + [
            f"bearing_{side}.{q}:={float(v)}" for side, b in (("left", left), ("right", right))
            for q, v in zip(("k", "c", "alpha"), b)]
        excite = ["signal:=chirp", f"node:={node}", "amplitude:=20.0", "f0:=1.0", "f1:=200.0",
                  f"duration:={chirp_s}", f"settle:={SETTLE_S}", "lead:=0.2"]
        runs.append((tmp_path_factory.mktemp(name), f"/{name}", plant, excite))
    files = dict(zip(names, follow_runs(install, ros, runs)))
    for name, f in files.items():         # each one complete: every force of the chirp and its rest
        assert len(messages_of(f, "force")) == int(CASES[name][3] * 1000) + int(SETTLE_S * 1000) + 1, name
    return files


def noisy(data, fraction=0.01, seed=7):
    rng = np.random.default_rng(seed)
    data.y = data.y + fraction * np.sqrt(np.mean(data.y**2)) * rng.standard_normal(data.y.size)
    return data


def assert_targets(res, truth_left, truth_right):
    for side, truth in (("left", truth_left), ("right", truth_right)):
        b = res["bearings"][side]
        k, c, a = truth
        assert abs(b["alpha"] - a) <= 0.02, (side, b)
        assert abs(b["c"] / c - 1) <= 0.05, (side, b)
        assert abs(b["k"] / k - 1) <= 0.02, (side, b)


