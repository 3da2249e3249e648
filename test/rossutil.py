"""Comparisons with ROSS 2.3.0 (a test dependency only), shared by the
rotor tests: its lateral modes at a speed, and the check that ours equal
them (damped frequency 1e-6 relative, log decrement 1e-4 absolute)."""
import warnings

import numpy as np


def ross_lateral_modes(ross_rotor, speed, n):
    """ROSS's run_modal at ``speed`` and the indices of its first ``n``
    lateral modes (its axial and torsional ones have whirl "None")."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        modal = ross_rotor.run_modal(speed, num_modes=2 * n + 60, sparse=False)
    whirl = np.asarray(modal.whirl_direction())
    return modal, [i for i, w in enumerate(whirl) if w != "None"][:n]


def assert_modes_equal_ross(ours, ross_rotor, speeds, n):
    """Our first ``n`` modes (a Rotor's) against ROSS's at each speed;
    yields (speed, our modes, ROSS's modal, its lateral indices) for more checks."""
    for speed in speeds:
        modal, lateral = ross_lateral_modes(ross_rotor, speed, n)
        ms = ours.modes(speed, n)
        np.testing.assert_allclose(ms.omega, modal.wd[lateral], rtol=1e-6, err_msg=f"{speed} rad/s")
        np.testing.assert_allclose(ms.log_dec, modal.log_dec[lateral], rtol=0, atol=1e-4, err_msg=f"{speed} rad/s")
        yield speed, ms, modal, lateral
