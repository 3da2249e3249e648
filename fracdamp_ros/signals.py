"""Excitation signals for `excite` (pure numpy/scipy, no rclpy).

Each is a function of time τ ≥ 0 since the start of the excitation, sampled
at the publishing rate and held between samples by the plant:

* ``sine``: A sin(2π f0 τ);
* ``chirp``: logarithmic sweep f0 → f1 over ``duration``,
  A sin(2π f0 T / ln(f1/f0) · (e^{τ ln(f1/f0)/T} − 1));
* ``impulse``: a pulse train, A during ``width`` at the start of every ``period``;
* ``random``: Gaussian noise (``seed``) low-pass filtered at f1 (4th-order
  Butterworth, zero phase), scaled to RMS A;
* ``file``: a CSV of t, value [, value] (a recorded ground motion, say),
  resampled linearly, times ``scale``.
"""
from __future__ import annotations

import math

import numpy as np

SIGNALS = ("sine", "chirp", "impulse", "random", "file")


def samples(kind: str, rate: float, duration: float, *, amplitude: float = 1.0, f0: float = 1.0,
            f1: float = 100.0, width: float = 0.001, period: float = 1.0, seed: int = 0,
            path: str = "", scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(τ, values): τ = k / rate for k = 0 .. duration·rate - 1; values of
    shape (n,) or, for a two-column file, (n, 2)."""
    if kind not in SIGNALS:
        raise ValueError(f"signal must be one of {SIGNALS}, got {kind!r}")
    if not (rate > 0 and duration > 0):
        raise ValueError("rate and duration must be positive")
    n = max(1, int(round(duration * rate)))
    tau = np.arange(n) / rate
    if kind == "sine":
        return tau, amplitude * np.sin(2 * math.pi * f0 * tau)
    if kind == "chirp":
        if not (f0 > 0 and f1 > 0 and f0 != f1):
            raise ValueError("a chirp needs positive f0 != f1")
        k = math.log(f1 / f0) / duration
        return tau, amplitude * np.sin(2 * math.pi * f0 / k * np.expm1(k * tau))
    if kind == "impulse":
        if not (0 < width <= period):
            raise ValueError("an impulse train needs 0 < width <= period")
        return tau, np.where(np.mod(tau + 1e-12, period) < width, amplitude, 0.0)
    if kind == "random":
        from scipy.signal import butter, sosfiltfilt
        if not 0 < f1 < rate / 2:
            raise ValueError(f"random: f1 must be in (0, rate/2 = {rate / 2:g}) Hz")
        x = np.random.default_rng(seed).standard_normal(n + 200)
        x = sosfiltfilt(butter(4, f1, fs=rate, output="sos"), x)[100:100 + n]
        return tau, amplitude * x / max(float(np.sqrt(np.mean(x**2))), 1e-300)
    data = np.loadtxt(path, delimiter=",", ndmin=2)
    if data.shape[1] not in (2, 3) or not np.all(np.isfinite(data)) or np.any(np.diff(data[:, 0]) <= 0):
        raise ValueError(f"{path}: expected finite rows t, value [, value] with increasing t")
    cols = [np.interp(tau + data[0, 0], data[:, 0], data[:, j]) for j in range(1, data.shape[1])]
    vals = scale * (cols[0] if len(cols) == 1 else np.column_stack(cols))
    return tau, vals
