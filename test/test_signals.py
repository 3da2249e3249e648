"""Excitation signals (no ROS): each against its definition."""
import math

import numpy as np
import pytest

from fracdamp_ros.signals import samples


def test_chirp_sweeps_logarithmically_from_f0_to_f1():
    t, x = samples("chirp", 10000.0, 4.0, amplitude=2.0, f0=5.0, f1=80.0)
    k = math.log(80.0 / 5.0) / 4.0
    phase = 2 * math.pi * 5.0 / k * np.expm1(k * t)
    np.testing.assert_allclose(x, 2.0 * np.sin(phase), atol=1e-12)
    inst = np.gradient(np.unwrap(phase), t) / (2 * math.pi)   # instantaneous frequency
    assert inst[0] == pytest.approx(5.0, rel=1e-3) and inst[-1] == pytest.approx(80.0, rel=1e-2)


def test_impulse_train_random_and_file():
    t, x = samples("impulse", 1000.0, 2.0, amplitude=3.0, width=0.005, period=0.5)
    assert np.count_nonzero(x) == 4 * 5 and set(np.unique(x)) == {0.0, 3.0}
    t, x = samples("random", 1000.0, 10.0, amplitude=0.5, f1=50.0, seed=3)
    assert np.sqrt(np.mean(x**2)) == pytest.approx(0.5)
    spec = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(x.size, 1e-3)
    assert spec[f > 150].sum() < 1e-3 * spec.sum()            # band-limited at f1
    assert np.array_equal(x, samples("random", 1000.0, 10.0, amplitude=0.5, f1=50.0, seed=3)[1])
    with pytest.raises(ValueError):
        samples("random", 1000.0, 1.0, f1=600.0)


def test_file_is_resampled_linearly_and_scaled(tmp_path):
    p = tmp_path / "ground.csv"
    p.write_text("0.0,0.0,1.0\n0.1,1.0,1.0\n0.2,0.0,1.0\n")
    t, x = samples("file", 100.0, 0.2, path=str(p), scale=2e-3)
    np.testing.assert_allclose(x[:, 0], 2e-3 * np.interp(t, [0, 0.1, 0.2], [0, 1, 0]), atol=1e-15)
    assert np.all(x[:, 1] == 2e-3)
    p.write_text("0.0,1.0\n0.0,2.0\n")
    with pytest.raises(ValueError, match="increasing"):
        samples("file", 100.0, 0.2, path=str(p))
