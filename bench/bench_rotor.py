"""The spinning rotor against ROSS 2.3.0, in one run (never a test):
a Campbell diagram over 50 speeds (8 lateral modes each) and an unbalance
response over 200 speeds, on the same rotor (two disks, viscous bearings,
α = 1), medians of repeats; and the same with fractional bearings (which
ROSS cannot take).  Writes bench/results_rotor.json.

    python bench/bench_rotor.py [--elements 24] [--repeats 3]
    python bench/bench_rotor.py --compressor     ROSS's compressor_example(), imported
                                                 (bench/results_rotor_compressor.json)
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from bench_peers import _median_time as median_time  # noqa: E402  (bench/ is on the path: the script's folder)
from installed import provenance  # noqa: E402

from fracdamp_ros.core.shaft import ShaftGeometry  # noqa: E402
from fracdamp_ros.models.rotor.physics import Disk, Rotor, RotorBearing, campbell, unbalance_response  # noqa: E402

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results_rotor.json")
E, RHO, L, D = 211e9, 7810.0, 1.5, 0.05


def _median_fresh(make, run, repeats):
    """Median wall time of ``run(make())`` with a fresh object each repeat,
    the object's making not timed: ROSS caches ``run_modal`` on its rotor
    (methodtools.lru_cache), so repeats on one object time cache hits."""
    ts = []
    for _ in range(repeats):
        obj = make()
        t = time.perf_counter()
        run(obj)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def compressor(repeats: int) -> dict:
    """The Campbell diagram (50 speeds, 8 lateral modes) of ROSS's
    compressor_example() (91 Timoshenko elements, 12 speed-dependent seals):
    ours on the rotor file `fracdamp rotor import` makes of ROSS's TOML,
    against ROSS's run_campbell, a fresh rotor each repeat (neither's
    making timed), and how far apart their frequencies are."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import ross as rs
    from threadpoolctl import threadpool_limits

    from fracdamp_ros.models.rotor.ross_file import import_ross
    from fracdamp_ros.models.rotor.rotorfile import read_rotor
    src = os.path.join(os.path.dirname(rs.__file__), "tests", "data", "compressor_example.toml")
    doc = import_ross(src)
    speeds = np.linspace(0.0, 1500.0, 50)
    got = {}

    def ours(r):
        got["campbell"] = campbell(r, speeds, 8)

    t_ours = _median_fresh(lambda: read_rotor(doc).rotor, ours, repeats)
    ross_t = {}
    for threads in (None, 1):
        with threadpool_limits(limits=threads, user_api="blas"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ross_t[threads] = _median_fresh(rs.compressor_example,
                                            lambda rr: got.__setitem__("ross", rr.run_campbell(speeds, frequencies=24)),
                                            repeats)
    t_ross = min(ross_t.values())
    ours_w = np.array([[m.omega for m in ms.modes] for ms in got["campbell"].modes])
    return {**provenance(), "rotor": "ross.compressor_example() imported (fracdamp rotor import)", "repeats": repeats,
            "speeds": 50, "modes": 8, "ours_s": t_ours, "ross_s": t_ross, "ross_s_default_blas": ross_t[None],
            "ross_s_one_blas_thread": ross_t[1], "ross_over_ours": t_ross / t_ours,
            "complete": got["campbell"].complete, "ours_first_frequency_range_rad_s": [float(ours_w[:, 0].min()),
                                                                                      float(ours_w[:, 0].max())]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--elements", type=int, default=24)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--compressor", action="store_true", help="ROSS's compressor example only")
    a = ap.parse_args()
    if a.compressor:
        res = compressor(a.repeats)
        print(json.dumps(res, indent=1))
        with open(OUT.replace(".json", "_compressor.json"), "w") as f:
            json.dump(res, f, indent=1)
        return
    ne = a.elements
    disks = [(ne // 3, 10.0, 0.05, 0.1), (2 * ne // 3, 15.0, 0.08, 0.16)]
    geom = ShaftGeometry(length=L, diameter=D, youngs_modulus=E, density=RHO, elements=ne)
    viscous = RotorBearing(kxx=1e6, cxx=500.0, kyy=1.5e6, cyy=700.0)
    frac = RotorBearing(kxx=1e6, cxx=3000.0, alpha_x=0.5, kyy=1.5e6, cyy=4000.0, alpha_y=0.5)

    def ours_with(b):
        return lambda: Rotor(geom, [(0, b), (ne, b)], [(n, Disk(m, i, p)) for n, m, i, p in disks])

    speeds50 = np.linspace(0.0, 1500.0, 50)
    speeds200 = np.linspace(10.0, 600.0, 200)
    camp = {}

    def campbell_of(r):
        camp["last"] = campbell(r, speeds50, 8)

    t_campbell = _median_fresh(ours_with(viscous), campbell_of, a.repeats)
    residual_viscous = max(m.residual for ms in camp["last"].modes for m in ms.modes)
    complete_viscous = camp["last"].complete
    t_campbell_frac = _median_fresh(ours_with(frac), campbell_of, a.repeats)
    residual_frac = max(m.residual for ms in camp["last"].modes for m in ms.modes)
    complete_frac = camp["last"].complete
    ours = ours_with(viscous)()
    t_unb = median_time(lambda: unbalance_response(ours, [(disks[0][0], 1e-3, 0.0)], speeds200), a.repeats)
    res = {**provenance(), "elements": ne, "repeats": a.repeats,
           "ours": {"campbell_50_s": t_campbell, "campbell_50_fractional_s": t_campbell_frac,
                    "unbalance_200_s": t_unb,
                    "campbell_every_pole": {"viscous": {"complete": complete_viscous,
                                                        "max_residual": residual_viscous},
                                            "fractional": {"complete": complete_frac,
                                                           "max_residual": residual_frac}}}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter()
        import ross as rs
        res["ross_import_s"] = time.perf_counter() - t
    mat = rs.Material(name="steel_bench", rho=RHO, E=E, Poisson=0.3)

    def ross_rotor():
        return rs.Rotor([rs.ShaftElement(L / ne, idl=0.0, odl=D, material=mat, shear_effects=False,
                                         rotary_inertia=True, gyroscopic=True) for _ in range(ne)],
                        [rs.DiskElement(n=n, m=m, Id=i, Ip=p) for n, m, i, p in disks],
                        [rs.BearingElement(n=n, kxx=1e6, cxx=500.0, kyy=1.5e6, cyy=700.0) for n in (0, ne)])
    # ROSS's Campbell: run_campbell over the speeds (its own loop over run_modal), a fresh rotor each repeat
    from threadpoolctl import threadpool_limits
    ross_times = {}
    for threads in (None, 1):            # BLAS as it comes, and on one thread (ours runs on one)
        with threadpool_limits(limits=threads, user_api="blas"):
            ross_times[threads] = (
                _median_fresh(ross_rotor, lambda rr: rr.run_campbell(speeds50, frequencies=16), a.repeats),
                _median_fresh(ross_rotor, lambda rr: rr.run_unbalance_response(disks[0][0], 1e-3, 0.0,
                                                                               frequency=speeds200), a.repeats))
    t_r_campbell = min(t[0] for t in ross_times.values())          # ROSS at its best
    t_r_unb = min(t[1] for t in ross_times.values())
    res["ross"] = {"campbell_50_s": t_r_campbell, "unbalance_200_s": t_r_unb,
                   "campbell_50_s_default_blas": ross_times[None][0], "campbell_50_s_one_blas_thread": ross_times[1][0],
                   "note": "fresh rotor objects each repeat (run_modal is cached on the object); the faster of "
                           "default BLAS threads and one"}
    res["ratios"] = {"campbell_ross_over_ours": t_r_campbell / t_campbell,
                     "campbell_fractional_over_viscous": t_campbell_frac / t_campbell,
                     "unbalance_ross_over_ours": t_r_unb / t_unb}
    # agreement on this rotor, for the record
    rr = ross_rotor()
    got = unbalance_response(ours, [(disks[0][0], 1e-3, 0.0)], speeds200).response[:, 4 * disks[0][0]]
    ref = rr.run_unbalance_response(disks[0][0], 1e-3, 0.0, frequency=speeds200).forced_resp[6 * disks[0][0]]
    res["unbalance_max_rel_diff"] = float(np.max(np.abs(np.abs(got) / np.abs(ref) - 1)))
    print(json.dumps(res, indent=1))
    with open(OUT, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
