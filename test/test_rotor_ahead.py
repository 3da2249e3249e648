"""Step maps built ahead (models.rotor.stepping: MapWorker, build_ahead),
so that a real-time run-up never waits for one: a map built in a worker
process is the map the plant builds itself, and a run-up whose maps come
late (a worker that delivers each only after some steps) stays on the
orbit of the run-up that builds each map when it needs it, with no map
built on the plant's thread after the first."""
import time

import numpy as np

from fracdamp_ros.core.shaft import ShaftGeometry
from fracdamp_ros.models.rotor.physics import Disk, Rotor, RotorBearing
from fracdamp_ros.models.rotor.stepping import LiveSpeed, MapWorker, RotorPlant, build_band_map

GEOM = ShaftGeometry(length=1.0, diameter=0.05, elements=8)
UNB = [(4, 1e-4, 0.0)]


def _rotor():
    b = RotorBearing(kxx=1e6, cxx=500.0, alpha_x=0.7, kyy=1.3e6)
    return Rotor(GEOM, [(0, b), (-1, b)], [(4, Disk(10.0, 0.05, 0.1))])


class LateWorker:
    """A worker that builds in this process and hands each map over only
    after it has been asked for ``late`` times (the steps a real worker
    would take to deliver it): deterministic, for the test."""

    broken = False

    def __init__(self, late):
        self.late, self.jobs, self.asks = late, {}, 0

    def asked(self, key):
        return key in self.jobs

    def ask(self, key, spec):
        self.asks += 1
        if key not in self.jobs:
            self.jobs[key] = [build_band_map(spec), 0]

    def forget(self, key):
        self.jobs.pop(key, None)

    def take(self, key):
        job = self.jobs.get(key)
        if job is None:
            return None
        job[1] += 1
        if job[1] < self.late:
            return None
        return self.jobs.pop(key)[0]


def _run_up(worker=None):
    spin = LiveSpeed(150.0, max_accel=100.0, max_speed=1000.0)
    plant = RotorPlant(_rotor(), UNB, spin, dt=1e-3, substeps=32)
    dofs = [16, 17]                                   # the disk's x, y
    if worker is not None:
        plant.build_ahead(worker, dofs)
    xs = []
    for k in range(6000):
        if k == 500:
            spin.command_speed(plant.t, 350.0)
        if k == 3000:
            spin.command_speed(plant.t, 150.0)
        xs.append(plant.record(1, dofs).u[-1])
    return np.array(xs), plant


def test_a_map_built_in_a_worker_is_the_plants_own():
    plant = RotorPlant(_rotor(), UNB, LiveSpeed(150.0), dt=1e-3, substeps=32)
    w = 260.0
    plant._use(w)
    own = plant._maps[w]
    worker = MapWorker()
    try:
        worker.ask(w, plant._spec(w))
        end = time.monotonic() + 120
        got = None
        while got is None and time.monotonic() < end and not worker.broken:
            got = worker.take(w)
            time.sleep(0.05)
    finally:
        worker.close()
    assert got is not None, "the worker gave no map"
    np.testing.assert_allclose(got["T"], own.T, rtol=0, atol=1e-13 * np.abs(own.T).max())
    np.testing.assert_allclose(got["Bw"], own.Bw, rtol=0, atol=1e-13 * np.abs(own.Bw).max())


def test_a_run_up_with_late_maps_stays_on_the_orbit():
    """150 → 350 → 150 rad/s at 100 rad/s²: each band's map handed over 50
    steps (50 ms) after it was first asked for. The orbit stays within
    1e-3 of the largest amplitude of the run-up that builds its maps as it
    goes (measured 1e-4; 3e-4 with maps 200 ms late) and settles on its
    orbit, and no map but the first is built on the plant's thread."""
    ref, p_ref = _run_up()
    got, p = _run_up(LateWorker(late=50))
    assert p_ref.maps_built > 10                        # the bands of the ramp, both ways
    assert p.maps_built - p.maps_ahead == 1 and p.maps_ahead >= 10
    err = np.abs(got - ref).max() / np.abs(ref).max()
    assert err < 1e-3, err
    assert np.abs(got[-500:] - ref[-500:]).max() < 1e-5 * np.abs(ref).max()     # settled: the same orbit


class DeadWorker:
    """A worker whose process could not start (or died): it says so."""

    broken = True

    def asked(self, key):
        return False

    def ask(self, key, spec):
        pass

    def forget(self, key):
        pass

    def take(self, key):
        return None


def test_a_dead_worker_leaves_the_plant_building_its_own_maps():
    """No map ever comes: the plant notices, builds each map itself from then
    on, and its run is the run without a worker, bit for bit."""
    ref, p_ref = _run_up()
    got, p = _run_up(DeadWorker())
    assert p.ahead is None and p.maps_ahead == 0 and p.maps_built == p_ref.maps_built
    np.testing.assert_array_equal(got, ref)
