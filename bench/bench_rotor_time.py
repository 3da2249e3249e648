"""The rotor in time (models.rotor.stepping), measured in one run against
baselines of the same run (medians of ``--repeats``):

* the rotor's bulk step (10 000 steps in one call) and single step (one
  call per step) against the planar shaft's at the same mesh (elements,
  bearings at the ends, bounded history, the same substeps);
* ROSS 2.3.0's Newmark time response per step against ours, on one rotor
  (ROSS: a Newton iteration per step; ours: one affine map);
* a run-up's cost per step (the speed changing at every step; step maps
  per speed band) and per map built.

    python bench/bench_rotor_time.py          # writes bench/results_rotor_time.json
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "bench"))
from bench_peers import _median_time as _median  # noqa: E402  (the benches' one median timer)

from fracdamp_ros.core.shaft import Bearing, ShaftGeometry  # noqa: E402
from fracdamp_ros.models.rotor.physics import Disk, Rotor, RotorBearing  # noqa: E402
from fracdamp_ros.models.rotor.stepping import ROTOR_SUBSTEPS, RotorPlant, SpeedProfile  # noqa: E402
from fracdamp_ros.models.shaft import ShaftPlant  # noqa: E402


def per_step(elements, substeps, repeats, n_bulk=10_000, n_single=1000):
    geom = ShaftGeometry(elements=elements)
    shaft = ShaftPlant(geom, Bearing(1e4, 50.0, 0.7), dt=1e-3, substeps=substeps)
    b = RotorBearing.isotropic(1e4, 50.0, 0.7)
    rotor = Rotor(geom, [(0, b), (-1, b)], [(elements // 2, Disk(5.0, 0.02, 0.04))])
    rp = RotorPlant(rotor, [(elements // 2, 1e-4, 0.0)], 200.0, dt=1e-3, substeps=substeps)
    shaft.set_force(elements // 2, 10.0)
    probe = [4 * (elements // 2), 4 * (elements // 2) + 1]
    shaft.advance(100)
    rp.advance(100, probe)
    res = {"elements": elements, "substeps": substeps}
    res["shaft_bulk_us"] = _median(lambda: shaft.advance(n_bulk), repeats) / n_bulk * 1e6
    res["rotor_bulk_us"] = _median(lambda: rp.advance(n_bulk, probe), repeats) / n_bulk * 1e6
    res["shaft_single_us"] = _median(lambda: [shaft.advance(1) for _ in range(n_single)], repeats) / n_single * 1e6
    res["rotor_single_us"] = _median(lambda: [rp.advance(1, probe) for _ in range(n_single)], repeats) / n_single * 1e6
    res["bulk_ratio"] = res["rotor_bulk_us"] / res["shaft_bulk_us"]
    res["single_ratio"] = res["rotor_single_us"] / res["shaft_single_us"]
    res["state_dim_shaft"] = shaft.integrator._propagator().dim
    res["state_dim_rotor"] = rp.ig._propagator().dim
    return res


def run_up(repeats, band=20.0):
    geom = ShaftGeometry(elements=12)
    b = RotorBearing(kxx=2e5, cxx=300.0, alpha_x=0.7, kyy=3e5)
    rotor = Rotor(geom, [(0, b), (-1, b)], [(6, Disk(5.0, 0.02, 0.04))])
    prof = SpeedProfile([(0.0, 0.0), (2.0, 300.0)])
    stats = {}

    def go():
        p = RotorPlant(rotor, [(6, 1e-4, 0.3)], prof, dt=1e-3, band=band)
        t0 = time.perf_counter()
        p.run(2.0, probes=[6])
        stats.update(maps=p.maps_built, wall=time.perf_counter() - t0)
    walls = []
    for _ in range(repeats):
        go()
        walls.append(stats["wall"])
    wall = statistics.median(walls)
    # a map alone: one more band's build
    p = RotorPlant(rotor, [(6, 1e-4, 0.3)], 100.0, dt=1e-3, band=band)
    t_map = _median(lambda: p._use(p._wb + 1000.0 * band * (1 + len(p._maps))), repeats)
    return {"band_rad_s": band, "steps": 2000, "maps_built": stats["maps"], "wall_s": wall,
            "per_step_us": wall / 2000 * 1e6, "per_map_ms": t_map * 1e3, "substeps": ROTOR_SUBSTEPS,
            "speed_range_rad_s": [0.0, 300.0], "accel_rad_s2": 150.0}


def vs_ross(repeats):
    try:
        import ross as rs
    except ImportError as e:
        return {"skipped": f"ross not installed: {e}"}
    L, d, ne, E, RHO = 1.5, 0.05, 12, 211e9, 7810.0
    mat = rs.Material(name="steel_bench", rho=RHO, E=E, Poisson=0.3)
    disks = [(4, 10.0, 0.05, 0.1), (8, 15.0, 0.08, 0.16)]
    brg = [(0, 1e6, 500.0, 1.5e6, 700.0), (12, 1e6, 500.0, 1.5e6, 700.0)]
    rr = rs.Rotor([rs.ShaftElement(L / ne, idl=0.0, odl=d, material=mat, shear_effects=False, rotary_inertia=True,
                                   gyroscopic=True) for _ in range(ne)],
                  [rs.DiskElement(n=n, m=m, Id=i, Ip=p) for n, m, i, p in disks],
                  [rs.BearingElement(n=n, kxx=kx, cxx=cx, kyy=ky, cyy=cy) for n, kx, cx, ky, cy in brg])
    ours = Rotor(ShaftGeometry(length=L, diameter=d, youngs_modulus=E, density=RHO, elements=ne),
                 [(n, RotorBearing(kxx=kx, cxx=cx, alpha_x=1.0, kyy=ky, cyy=cy)) for n, kx, cx, ky, cy in brg],
                 [(n, Disk(m, i, p)) for n, m, i, p in disks])
    W, dt, n = 300.0, 1e-4, 3000
    t = np.arange(n + 1) * dt
    F = np.zeros((t.size, rr.ndof))
    F[:, 48] = 1e-4 * W ** 2 * np.cos(W * t)
    F[:, 49] = 1e-4 * W ** 2 * np.sin(W * t)
    rr.run_time_response(W, F[:50], t[:50], method="newmark")        # its set-up, once
    t_ross = _median(lambda: rr.run_time_response(W, F, t, method="newmark"), repeats)
    plant = RotorPlant(ours, [(8, 1e-4, 0.0)], W, dt=dt, substeps=1)
    t_ours = _median(lambda: plant.advance(n, [32, 33]), repeats)
    return {"ross_version": rs.__version__, "steps": n, "dofs_ross": int(rr.ndof), "dofs_ours": int(ours.N),
            "ross_per_step_us": t_ross / (n + 1) * 1e6, "ours_per_step_us": t_ours / n * 1e6,
            "ross_over_ours": (t_ross / (n + 1)) / (t_ours / n)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    from threadpoolctl import threadpool_limits
    res = {"date": time.strftime("%Y-%m-%d"), "repeats": a.repeats}
    with threadpool_limits(limits=1, user_api="blas"):       # one core each, as a node steps
        res["per_step"] = [per_step(e, ROTOR_SUBSTEPS, a.repeats) for e in (12, 24, 60)]
        res["run_up"] = run_up(a.repeats)
        res["vs_ross"] = vs_ross(a.repeats)
    with open(os.path.join(ROOT, "bench", "results_rotor_time.json"), "w") as f:
        json.dump(res, f, indent=1)
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
