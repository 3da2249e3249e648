"""Identification without ROS: the stepped model against the integrator,
its derivatives, the one-set fallback, a decimated output.  Fits of runs
recorded by the installed node: test_identify_runs.py."""
import numpy as np
import pytest

from fracdamp_ros.analysis.identify import RunData, identify
from fracdamp_ros.core.shaft import Bearing, Shaft, ShaftGeometry
from fracdamp_ros.core.stepped import SteppedResponse
from fracdamp_ros.models.shaft import ShaftPlant

GEOM = ShaftGeometry()
MID = GEOM.elements // 2


def _plant_run(bearings, node, n, substeps, seed=3, base=False):
    """The integrator stepped one output step at a time under a random
    force at ``node`` (and base motion under the left bearing)."""
    p = ShaftPlant(GEOM, dt=1e-3, substeps=substeps, bearings=bearings)
    rng = np.random.default_rng(seed)
    f = 20 * rng.standard_normal(n)
    yb = 1e-4 * rng.standard_normal(n) if base else np.zeros(n)
    y = np.zeros(n)
    for i in range(n - 1):
        p.set_force(node, f[i])
        p.set_base(yb[i], *[0.0] * (len(bearings) - 1))
        p.advance(1)
        y[i + 1] = p.end_displacement
    return p, f, yb, y


@pytest.mark.parametrize("substeps", [1, 8])
def test_stepped_response_is_the_integrator(substeps):
    """The frequency-domain model of the stepped plant reproduces Newmark–GL
    (SOE history) stepped in the time domain, force and base inputs."""
    bearings = [(0, Bearing(2e4, 300, 0.5)), (GEOM.elements, Bearing(1e4, 1000, 0.3))]
    p, f, yb, y = _plant_run(bearings, MID, 1500, substeps, base=True)
    sh = p.shaft
    S = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, substeps, sh.end_dof,
                        [("dof", sh.node_dof(MID)), ("base", 0)], 2048)
    ym = S.response(sh.k, sh.c, sh.alpha, S.spectra(np.vstack([f, yb])), y.size)
    assert np.max(np.abs(ym - y)) < 2e-6 * np.max(np.abs(y))
    # and the substeps matter: the single-step model is far off the substepped plant
    if substeps > 1:
        S1 = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, 1, sh.end_dof,
                             [("dof", sh.node_dof(MID)), ("base", 0)], 2048)
        y1 = S1.response(sh.k, sh.c, sh.alpha, S1.spectra(np.vstack([f, yb])), y.size)
        assert np.max(np.abs(y1 - y)) > 1e-3 * np.max(np.abs(y))


def test_three_bearings_stepped_response_is_the_integrator():
    """Three bearings (the adjugate inverse of the B = 3 update) against the
    integrator, and that inverse against LAPACK's."""
    from fracdamp_ros.core.stepped import _inverse
    bearings = [(0, Bearing(2e4, 300, 0.5)), (MID, Bearing(5e4, 100, 0.7)), (GEOM.elements, Bearing(1e4, 1000, 0.3))]
    p, f, _yb, y = _plant_run(bearings, 15, 1500, 4)
    sh = p.shaft
    S = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, 4, sh.end_dof, [("dof", sh.node_dof(15))], 2048)
    ym = S.response(sh.k, sh.c, sh.alpha, S.spectra(f), y.size)
    assert np.max(np.abs(ym - y)) < 2e-6 * np.max(np.abs(y))
    rng = np.random.default_rng(5)
    A = rng.standard_normal((3, 3, 50)) + 1j * rng.standard_normal((3, 3, 50))
    inv = np.array(_inverse([[A[i, j] for j in range(3)] for i in range(3)]))
    assert np.allclose(np.moveaxis(inv, -1, 0), np.linalg.inv(np.moveaxis(A, -1, 0)), rtol=0, atol=1e-9)


def test_model_derivatives_match_differences():
    sh = Shaft(GEOM, bearings=[(0, Bearing()), (GEOM.elements, Bearing())])
    S = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, 4, sh.end_dof,
                        [("dof", sh.node_dof(15)), ("base", 0), ("base", 1)], 1024)
    x = np.array([2e4, 300, 0.5, 1e4, 1000, 0.3])
    H, dH = S.transfer(x[0::3], x[1::3], x[2::3], derivatives=True)
    for q in range(6):
        h = 1e-6 * x[q]
        up, dn = x.copy(), x.copy()
        up[q] += h
        dn[q] -= h
        fd = (S.transfer(up[0::3], up[1::3], up[2::3]) - S.transfer(dn[0::3], dn[1::3], dn[2::3])) / (2 * h)
        assert np.max(np.abs(fd - dH[:, q])) < 1e-6 * np.max(np.abs(dH[:, q]))


def test_confounded_bearings_fall_back_to_one_set():
    """Force and output at mid-span of a symmetric shaft: left and right
    bearings act identically, the per-bearing problem is singular; the tool
    sees it from its conditioning, fits one set (right), unless forced."""
    b = Bearing(2e4, 300, 0.5)
    sh = Shaft(GEOM, bearings=[(0, b), (GEOM.elements, b)])
    n = 4000
    u = 20 * np.random.default_rng(1).standard_normal(n)
    out = sh.node_dof(MID)
    S = SteppedResponse(sh.M, sh.K_shaft, sh.bearing_dofs, 1e-3, 4, out, [("dof", out)], 8192)
    y = S.response(sh.k, sh.c, sh.alpha, S.spectra(u), n)
    data = RunData(sh, ["left", "right"], 1e-3, 4, [("dof", out)], ["force"], u[None], np.arange(n), y,
                   out_dof=out)
    res = identify(data, band=(1.0, 200.0))
    assert res["fit"] == "one set" and "cannot be told apart" in res["note"]
    assert max(abs(v) for v in res["conditioning"]["pair_correlation"].values()) > 0.99
    for side in ("left", "right"):
        assert res["bearings"][side]["k"] == pytest.approx(2e4, rel=1e-4)
        assert res["bearings"][side]["c"] == pytest.approx(300, rel=1e-3)
        assert res["bearings"][side]["alpha"] == pytest.approx(0.5, abs=1e-4)
    forced = identify(data, band=(1.0, 200.0), per_bearing=True)
    assert forced["fit"] == "per bearing" and "forced" in forced["note"]


def test_identify_from_a_decimated_end_displacement():
    """end_displacement at 100 Hz of a 1 kHz plant (the default rates): the
    model is compared at the recorded steps only, the band stops below the
    output's Nyquist frequency."""
    from fracdamp_ros.signals import samples
    b = Bearing(1e4, 1000.0, 0.3)
    p = ShaftPlant(GEOM, dt=1e-3, substeps=4, bearings=[(0, b), (GEOM.elements, b)])
    _tau, f = samples("chirp", 1000.0, 10.0, amplitude=20.0, f0=1.0, f1=40.0)
    u = np.concatenate((np.zeros(200), f, np.zeros(500)))
    y = np.zeros(u.size)
    for i in range(u.size - 1):
        p.set_force(MID, u[i])
        p.advance(1)
        y[i + 1] = p.end_displacement
    steps = np.arange(0, u.size, 10)
    sh = Shaft(GEOM, bearings=[(0, Bearing()), (GEOM.elements, Bearing())])
    data = RunData(sh, ["left", "right"], 1e-3, 4, [("dof", sh.node_dof(MID))], ["force"], u[None], steps, y[steps])
    res = identify(data, symmetric=True)
    assert res["band_hz"][1] <= 45.0 and res["samples"] == steps.size
    for q, v in zip(("k", "c", "alpha"), (1e4, 1000.0, 0.3)):
        assert res["bearings"]["left"][q] == pytest.approx(v, rel=1e-5)
