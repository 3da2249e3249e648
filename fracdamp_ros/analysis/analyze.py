"""Analysis of recorded runs: plots, spectra over windows, identified damped
frequencies and decay beside the modal frequencies the run logged, and a
summary (overshoot, settling, zero crossings, peak bearing force, rejected
inputs, real-time statistics).

Memory is bounded whatever the run length: time plots use a min/max
envelope of ``bins`` bins, spectra use at most ``max_window_samples``
samples per window, everything else is streamed (two passes).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import json
import math
import os
import sys

import numpy as np

from .reader import Progress, open_run

ENV_BINS = 2000


@dataclass
class _Envelope:
    t0: float
    t1: float
    bins: int = ENV_BINS
    lo: np.ndarray = None
    hi: np.ndarray = None

    def __post_init__(self):
        self.lo = np.full(self.bins, np.inf)
        self.hi = np.full(self.bins, -np.inf)

    def add(self, t, v):
        span = max(self.t1 - self.t0, 1e-12)
        i = min(self.bins - 1, max(0, int((t - self.t0) / span * self.bins)))
        if v < self.lo[i]:
            self.lo[i] = v
        if v > self.hi[i]:
            self.hi[i] = v

    def arrays(self):
        ok = np.isfinite(self.lo)
        t = self.t0 + (np.arange(self.bins) + 0.5) * (self.t1 - self.t0) / self.bins
        return t[ok], self.lo[ok], self.hi[ok]


@dataclass
class Peak:
    frequency_hz: float
    amplitude: float
    decay_rate: float          # 1/s, from the half-power bandwidth (estimate)
    fitted_frequency_hz: float | None = None   # time-domain fit (dominant peak only)
    fitted_decay_rate: float | None = None
    nearest_mode: int | None = None
    mode_frequency_hz: float | None = None     # the paper's ω_r / 2π of the nearest mode
    relative_difference: float | None = None
    pole_frequency_hz: float | None = None     # Im s_r / 2π, the true pole (recorded since format 2)
    pole_decay_rate: float | None = None       # -Re s_r
    follows: str | None = None                 # "true pole" or "omega_r": which the fit is nearer


def fit_damped_mode(t, x, f0, sigma0):
    """Least-squares fit of e^{-στ}(A cos 2πfτ + B sin 2πfτ) + C + Dτ (τ = t - t_0)
    around the spectral estimate (f0, σ0).  Returns (f, σ) or None."""
    from scipy.optimize import least_squares
    if x.size < 16:
        return None
    step = max(1, x.size // 20000)
    tau, y = t[::step] - t[0], x[::step]
    scale = max(np.max(np.abs(y - y.mean())), 1e-300)
    y = y / scale

    def basis(p):
        f, sg = p
        e = np.exp(-sg * tau)
        return np.column_stack((e * np.cos(2 * np.pi * f * tau), e * np.sin(2 * np.pi * f * tau),
                                np.ones_like(tau), tau))

    def resid(p):
        Bm = basis(p)
        coef, *_ = np.linalg.lstsq(Bm, y, rcond=None)
        return Bm @ coef - y
    try:
        sol = least_squares(resid, [f0, max(sigma0, 0.0)], bounds=([0.5 * f0, -1.0], [1.5 * f0, np.inf]))
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not sol.success:
        return None
    return float(sol.x[0]), float(sol.x[1])


@dataclass
class WindowSpectrum:
    t_start: float
    t_end: float
    samples: int
    dc_fraction: float         # share of power below the lowest resolved frequency
    peaks: list = field(default_factory=list)
    f: np.ndarray = None
    amp: np.ndarray = None


def spectrum(t: np.ndarray, x: np.ndarray, max_peaks: int = 5, pad: int = 8):
    """Amplitude spectrum (Hann window, zero padded) with interpolated peaks.

    Peak frequencies come from a parabola through the log amplitudes of the
    three highest bins; decay rates from the half-power width (σ = π Δf).
    The mean is kept, so a non-oscillatory (drifting) term shows at 0 Hz.
    """
    from scipy.signal import find_peaks
    n = x.size
    if n < 8:
        return np.zeros(1), np.zeros(1), [], 0.0
    dt = float(np.median(np.diff(t)))
    w = np.hanning(n)
    nfft = int(2 ** math.ceil(math.log2(n * pad)))
    nfft = min(nfft, 2 ** 23)
    X = np.fft.rfft(x * w, nfft)
    amp = 2 * np.abs(X) / w.sum()
    f = np.fft.rfftfreq(nfft, dt)
    df_res = 2.0 / (n * dt)            # Hann main-lobe half width
    power = amp ** 2
    dc = float(power[f < df_res].sum() / max(power.sum(), 1e-300))
    above = f > df_res
    if not np.any(above):
        return f, amp, [], dc
    idx, _ = find_peaks(amp, prominence=0.01 * amp[above].max())
    idx = [i for i in idx if f[i] > df_res]
    idx = sorted(idx, key=lambda i: -amp[i])[:max_peaks]
    peaks = []
    for i in sorted(idx):
        a, b, c = np.log(amp[i - 1:i + 2] + 1e-300)
        shift = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
        fp = f[i] + shift * (f[1] - f[0])
        half = amp[i] / math.sqrt(2)
        lo = i
        while lo > 0 and amp[lo] > half:
            lo -= 1
        hi = i
        while hi < amp.size - 1 and amp[hi] > half:
            hi += 1
        width = max(f[hi] - f[lo] - 1.44 / (n * dt), 0.0)   # remove the Hann window's own width
        peaks.append(Peak(float(fp), float(amp[i]), float(math.pi * width)))
    return f, amp, peaks, dc


def _bearing_label(j: int, n: int) -> str:
    return ("left", "right")[j] if n == 2 else f"bearing {j}"


def _distance(f_fit, decay_fit, f, decay):
    """Relative distance of a fitted (frequency, decay) from a model's."""
    return abs(f_fit - f) / f + abs(decay_fit - decay) / max(abs(decay), 1e-12)


def _logged_pole(modes, fields, r):
    """The true pole of mode r from a logged eigenmodes row (None in files
    before format 2, or for a mode without an oscillatory pole)."""
    if "pole_re" not in fields or "pole_oscillatory" not in fields:
        return None
    row = modes[r]
    if row[fields.index("pole_oscillatory")] != 1.0:
        return None
    return complex(row[fields.index("pole_re")], row[fields.index("pole_im")])


def _diag_float(diag: dict, *keys):
    """The first of ``keys`` in the recorded diagnostics as a float (None if
    absent: summary.json stays strict JSON, without NaN)."""
    for k in keys:
        if k in diag:
            return float(diag[k])
    return None


class _Pass1:
    """The first pass over a run: envelopes, crossings, peaks, the samples of
    the spectral windows, the latest modes and diagnostics, the inputs."""

    def __init__(self, t0, t1, windows, max_window_samples):
        self.t0, self.t1, self.windows, self.cap = t0, t1, windows, max_window_samples
        self.env_w = _Envelope(t0, t1)
        self.env_f = []                       # one envelope per bearing, as many as the run has
        self.win_t = [[] for _ in windows]
        self.win_x = [[] for _ in windows]
        self.n, self.w_first, self.crossings, self.last_sign, self.peak_abs = 0, None, 0, 0, 0.0
        self.peak_force, self.inputs, self.diag = [], 0, {}
        self.modes, self.mode_fields, self.modes_updates = None, [], 0

    def take(self, name, t, msg):
        if t > self.t1 and name != "eigenmodes":
            return                                    # beyond a gap
        {"end_displacement": self.end, "bearing_forces": self.forces, "eigenmodes": self.eigenmodes,
         "/diagnostics": self.diagnostics}.get(name, self.input)(t, msg)

    def end(self, t, msg):
        w = msg.point.y
        self.n += 1
        if self.w_first is None:
            self.w_first = w
        self.env_w.add(t, w)
        self.peak_abs = max(self.peak_abs, abs(w))
        # a crossing counts only between samples above the rounding level
        # (1e-6 of the running peak), not the noise around a settled zero
        s = 0 if abs(w) <= 1e-6 * self.peak_abs else (1 if w > 0 else -1)
        if s and self.last_sign and s != self.last_sign:
            self.crossings += 1
        if s:
            self.last_sign = s
        for k, (a, b) in enumerate(self.windows):
            if a <= t <= b and len(self.win_t[k]) < self.cap:
                self.win_t[k].append(t)
                self.win_x[k].append(w)

    def forces(self, t, msg):
        for j, fj in enumerate(msg.data):
            if j == len(self.env_f):
                self.env_f.append(_Envelope(self.t0, self.t1))
                self.peak_force.append(0.0)
            self.env_f[j].add(t, fj)
            self.peak_force[j] = max(self.peak_force[j], abs(fj))

    def eigenmodes(self, t, msg):
        nf = msg.layout.dim[1].size if len(msg.layout.dim) > 1 else 6
        label = msg.layout.dim[1].label if len(msg.layout.dim) > 1 else ""
        self.mode_fields = label.split(":", 1)[1].split(",") if ":" in label else []
        self.modes = np.asarray(msg.data, float).reshape(-1, nf)
        self.modes_updates += 1

    def diagnostics(self, t, msg):
        for st in msg.status:
            # "fracdamp_ros/shaft" (format 1), "fracdamp_ros/<ns>/shaft" since
            if st.name.startswith("fracdamp_ros/"):
                self.diag = {kv.key: kv.value for kv in st.values}

    def input(self, t, msg):
        self.inputs += 1


def _run_windows(run, windows):
    """(t0, t1, duration, the spectral windows in absolute time, the gap's text)."""
    t0, t1 = run.start_ns * 1e-9, run.end_ns * 1e-9
    gap = run.gap_text()
    if gap:               # a missing piece: only what comes before it, nothing across the gap
        t1 = run.gaps[0][0] * 1e-9
    D = max(t1 - t0, 1e-9)
    if windows is None:
        windows = [(t0, t0 + 0.2 * D), (t1 - 0.2 * D, t1)]
    else:  # given relative to the start of the run
        windows = [(t0 + a, t0 + b) for a, b in windows]
    return t0, t1, D, windows, gap


def _settling(run, t0, t1, w0, w_final, peak_abs):
    """Pass 2: the overshoot (m, towards the final value) and the last time
    outside the 2 % band about the final value."""
    span = abs(w_final - w0)
    band = 0.02 * max(span, peak_abs, 1e-300)
    direction = np.sign(w_final - w0) if span > 0 else 1.0
    over, settle = 0.0, t0
    for _n, t, msg in run.messages(["end_displacement"]):
        if t > t1:
            break
        e = msg.point.y - w_final
        over = max(over, e * direction)
        if abs(e) > band:
            settle = t
    return over, settle


def _name_peak(p, modes, fields):
    """The logged mode nearest a spectral peak, and whether the peak follows
    the mode's true pole or the paper's ω_r (when the file logs the pole)."""
    fid = p.fitted_frequency_hz or p.frequency_hz
    fm = modes[:, 0] / (2 * math.pi)
    r = int(np.argmin(np.abs(fm - fid)))
    p.nearest_mode, p.mode_frequency_hz = r + 1, float(fm[r])
    p.relative_difference = float((fid - fm[r]) / fm[r])
    pole = _logged_pole(modes, fields, r)
    if pole is not None:
        p.pole_frequency_hz, p.pole_decay_rate = pole.imag / (2 * math.pi), -pole.real
        # nearer in frequency and decay together (relative distances)
        dec = p.fitted_decay_rate if p.fitted_decay_rate is not None else p.decay_rate
        paper_decay = float(np.sqrt(complex(modes[r, 2], modes[r, 3])).imag)
        p.follows = ("true pole" if _distance(fid, dec, p.pole_frequency_hz, p.pole_decay_rate)
                     <= _distance(fid, dec, fm[r], paper_decay) else "omega_r")


def _window_spectra(first: _Pass1):
    """Each window's spectrum, its strongest peak fitted as a damped mode,
    every peak named after the nearest logged mode."""
    spectra = []
    floor = 1e-6 * max(first.peak_abs, 1e-300)   # ~ the integrator's rounding level
    for (a, b), tt, xx in zip(first.windows, first.win_t, first.win_x):
        tt, xx = np.asarray(tt), np.asarray(xx)
        f, amp, peaks, dc = spectrum(tt, xx)
        if xx.size and np.max(np.abs(xx - xx.mean())) < floor:
            peaks = []          # nothing left but rounding: no peaks to report
        if peaks:
            top = max(peaks, key=lambda p: p.amplitude)
            fit = fit_damped_mode(tt, xx, top.frequency_hz, top.decay_rate)
            if fit is not None:
                top.fitted_frequency_hz, top.fitted_decay_rate = fit
        if first.modes is not None and first.modes.size:
            for p in peaks:
                _name_peak(p, first.modes, first.mode_fields)
        spectra.append(WindowSpectrum(float(a), float(b), int(tt.size), dc, peaks, f, amp))
    return spectra


def _logged_modes(modes):
    if modes is None:
        return None
    lam = modes[:, 2] + 1j * modes[:, 3]
    return [{"mode": i + 1, "omega": float(m[0]), "frequency_hz": float(m[0] / 2 / math.pi),
             "loss_factor": float(m[1]), "decay_rate": float(np.sqrt(lam[i]).imag)} for i, m in enumerate(modes)]


def analyze_run(path: str, windows=None, max_window_samples: int = 2 ** 20,
                progress: bool | None = None) -> dict:
    """Analyse one run; returns a JSON-ready dict (plus arrays for plots):
    its windows, a first pass (envelopes, crossings, window samples, modes,
    diagnostics), the settling pass, the window spectra, the summary."""
    run = open_run(path)
    t0, t1, D, windows, gap = _run_windows(run, windows)
    first = _Pass1(t0, t1, windows, max_window_samples)
    total = sum(run.counts.get(run.topic(s) or "", 0) for s in ("end_displacement", "bearing_forces"))
    bar = Progress(total, f"analyze {os.path.basename(path)} pass 1", progress)
    for name, t, msg in run.messages(["end_displacement", "bearing_forces", "eigenmodes",
                                      "/diagnostics", "force", "base_excitation"], bar):
        first.take(name, t, msg)
    bar.close()
    if first.n == 0:
        raise ValueError(f"{path}: the run has no end_displacement messages")
    late = np.asarray(first.win_x[-1]) if first.win_x[-1] else np.asarray([first.w_first])
    w_final = float(np.mean(late[-max(1, late.size // 10):]))
    w0 = float(first.w_first)
    span = abs(w_final - w0)
    over, settle = _settling(run, t0, t1, w0, w_final, first.peak_abs)
    spectra = _window_spectra(first)
    diag = first.diag
    summary = {
        "file": path, "duration_s": D, "samples": first.n,
        "gap": gap or None, "missing_pieces": list(run.missing),
        "parameters": {k: run.params[k] for k in sorted(run.params)
                       if k.startswith(("bearing_", "model", "shaft.", "oscillator.", "time_step", "form",
                                        "history"))},
        "w_initial_m": w0, "w_final_m": w_final, "peak_abs_w_m": first.peak_abs,
        "overshoot": over / span if span > 1e-15 else None,
        "overshoot_m": over,
        "settling_time_s": settle - t0, "settling_band": "2% of max(|final - initial|, peak)",
        "zero_crossings": first.crossings,
        "peak_bearing_force_N": first.peak_force,
        "inputs_recorded": first.inputs,
        "inputs_rejected": int(diag.get("inputs_rejected", 0)) if diag else None,
        "late_ticks": int(diag.get("late_ticks", 0)) if diag else None,
        "real_time_factor_measured": _diag_float(diag, "real_time_factor_run", "real_time_factor_measured"),
        "step_cost_us": _diag_float(diag, "step_cost_us"),
        "logged_modes": _logged_modes(first.modes), "modes_updates": first.modes_updates,
        "windows": [{"t_start": s.t_start - t0, "t_end": s.t_end - t0, "samples": s.samples,
                     "dc_fraction": s.dc_fraction,
                     "peaks": [p.__dict__ for p in s.peaks]} for s in spectra],
    }
    arrays = {"env_w": first.env_w.arrays(), "env_f": [e.arrays() for e in first.env_f], "spectra": spectra,
              "t0": t0}
    return {"summary": summary, "arrays": arrays}


def _plot_run(res, out_dir, stem):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    s, a = res["summary"], res["arrays"]
    t0 = a["t0"]
    files = []
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t, lo, hi = a["env_w"]
    ax[0].fill_between(t - t0, lo * 1e3, hi * 1e3, color="C0", lw=0.8, step="mid")
    ax[0].plot(t - t0, 0.5 * (lo + hi) * 1e3, color="C0", lw=0.8)
    ax[0].set_ylabel("end displacement (mm)")
    ax[0].grid(alpha=0.3)
    for j, (tf, lf, hf) in enumerate(a["env_f"]):
        if tf.size:
            ax[1].fill_between(tf - t0, lf, hf, color=f"C{j + 1}", alpha=0.6, step="mid",
                               label=_bearing_label(j, len(a["env_f"])))
    ax[1].set_ylabel("bearing force (N)")
    ax[1].set_xlabel("run time (s)")
    if any(tf.size for tf, _, _ in a["env_f"]):
        ax[1].legend()
    ax[1].grid(alpha=0.3)
    fig.suptitle(os.path.basename(s["file"]))
    fig.tight_layout()
    p = os.path.join(out_dir, f"{stem}_time.png")
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p)
    fig, ax = plt.subplots(figsize=(9, 4))
    for k, sp in enumerate(a["spectra"]):
        if sp.f is None or sp.f.size < 2:
            continue
        ax.semilogy(sp.f, sp.amp + 1e-300, lw=0.9, label=f"window {sp.t_start - t0:.2f}-{sp.t_end - t0:.2f} s")
        for pk in sp.peaks:
            ax.plot(pk.frequency_hz, pk.amplitude, "v", color=f"C{k}")
    if s["logged_modes"]:
        for m in s["logged_modes"][:6]:
            ax.axvline(m["frequency_hz"], color="gray", ls=":", lw=0.8)
    fmax = max((pk.frequency_hz for sp in a["spectra"] for pk in sp.peaks), default=10.0)
    ax.set_xlim(0, 3 * fmax)
    ax.set_xlabel("frequency (Hz)  (dotted: logged modal frequencies)")
    ax.set_ylabel("|W(f)| (m)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    p = os.path.join(out_dir, f"{stem}_spectrum.png")
    fig.savefig(p, dpi=110)
    plt.close(fig)
    files.append(p)
    return files


def _plot_comparison(results, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 4))
    for res in results:
        t, lo, hi = res["arrays"]["env_w"]
        prm = res["summary"]["parameters"]
        lab = (f"α={prm.get('bearing_left.alpha', prm.get('oscillator.alpha'))} "
               f"c={prm.get('bearing_left.c', prm.get('oscillator.c'))}")
        ax.plot(t - res["arrays"]["t0"], 0.5 * (lo + hi) * 1e3, lw=0.9, label=lab)
    ax.set_xlabel("run time (s)")
    ax.set_ylabel("end displacement (mm)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    p = os.path.join(out_dir, "comparison.png")
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def summary_table(s: dict) -> str:
    def fmt(x, spec="{:.4g}"):
        return "-" if x is None else spec.format(x)
    lines = [f"run {s['file']}"]
    if s.get("gap"):
        lines.append(f"  WARNING: {s['gap']}: analysed up to the gap only")
    lines += [f"  duration {s['duration_s']:.3f} s, {s['samples']} end-displacement samples",
             f"  initial {s['w_initial_m']:.4e} m, final {s['w_final_m']:.4e} m, peak |w| {s['peak_abs_w_m']:.4e} m",
             f"  overshoot {fmt(s['overshoot'])}, settling time {s['settling_time_s']:.4g} s, "
             f"zero crossings {s['zero_crossings']}",
             "  peak bearing force " + ", ".join(
                 f"{_bearing_label(j, len(s['peak_bearing_force_N']))} {x:.4g} N"
                 for j, x in enumerate(s["peak_bearing_force_N"])),
             f"  inputs recorded {s['inputs_recorded']}, rejected {fmt(s['inputs_rejected'], '{}')}, "
             f"late ticks {fmt(s['late_ticks'], '{}')}, measured RTF {fmt(s['real_time_factor_measured'])}"]
    for w in s["windows"]:
        lines.append(f"  window {w['t_start']:.3f}-{w['t_end']:.3f} s ({w['samples']} samples, "
                     f"zero-frequency share {w['dc_fraction']:.2f}):")
        lines.append(f"    {'f (Hz)':>10} {'decay (1/s)':>12} {'fit f (Hz)':>11} {'fit decay':>10} "
                     f"{'mode':>5} {'f_mode (Hz)':>12} {'diff':>9}")
        for p in w["peaks"]:
            lines.append(f"    {p['frequency_hz']:10.4f} {p['decay_rate']:12.4g} "
                         f"{fmt(p['fitted_frequency_hz'], '{:.4f}'):>11} {fmt(p['fitted_decay_rate'], '{:.4g}'):>10} "
                         f"{fmt(p['nearest_mode'], '{}'):>5} "
                         f"{fmt(p['mode_frequency_hz'], '{:.4f}'):>12} {fmt(p['relative_difference'], '{:+.2%}'):>9}")
            if p.get("pole_frequency_hz") is not None:
                lines.append(f"    {'':10} true pole of mode {p['nearest_mode']}: {p['pole_frequency_hz']:.4f} Hz, "
                             f"decay {p['pole_decay_rate']:.4g}/s; the run follows the {p['follows']}")
    if s["logged_modes"]:
        lines.append("  logged modes: " + ", ".join(
            f"{m['mode']}: {m['frequency_hz']:.3f} Hz (eta {m['loss_factor']:.3g}, decay {m['decay_rate']:.3g}/s)"
            for m in s["logged_modes"][:5]))
    return "\n".join(lines)


def analyze(paths, out_dir: str, windows=None, progress: bool | None = None, frf: bool = False) -> dict:
    """Analyse runs, write PNGs, ``summary.json`` and ``summary.txt`` to ``out_dir``;
    with ``frf``, also the frequency response from the recorded force.  A
    file it refuses leaves nothing behind (the folder is made only once the
    first run has been read)."""
    from ..models import DEFAULT_MODEL, MODELS
    results, files = [], []
    for p in paths:              # every file is checked before anything is written
        run = open_run(p)
        own = MODELS[run.params.get("model", DEFAULT_MODEL)].analyze     # a model it cannot find is named here
        if windows and own == "planar":
            D = (run.end_ns - run.start_ns) * 1e-9
            out = [f"{a:g}:{b:g}" for a, b in windows if b > D + 1e-9]
            if out:
                raise ValueError(f"{p}: --windows {','.join(out)} beyond the run's {D:.3f} s")
    for p in paths:
        stem = os.path.splitext(os.path.basename(os.path.realpath(p)))[0]     # latest: its run's name
        model = open_run(p).params.get("model", DEFAULT_MODEL)
        own = MODELS[model].analyze
        if own != "planar":           # the model's own reading (a rotor's orbits, 1x order, critical speeds)
            if frf or windows:
                print(f"{p}: a {model} run: --frf and --windows apply to planar runs, not used", file=sys.stderr)
            res = own.summarize(p)
            os.makedirs(out_dir, exist_ok=True)
            files += own.plot(res, out_dir, stem)
            results.append(res)
            continue
        res = analyze_run(p, windows, progress=progress)
        res["summary"]["model"] = model
        os.makedirs(out_dir, exist_ok=True)
        files += _plot_run(res, out_dir, stem)
        if frf:
            from .frf import frf_summary, plot_frf, run_frf
            fr = run_frf(open_run(p))
            res["summary"]["frf"] = frf_summary(fr)
            files.append(plot_frf(fr, os.path.join(out_dir, f"{stem}_frf.png")))
        results.append(res)
    planar = [r for r in results if MODELS[r["summary"]["model"]].analyze == "planar"]
    if len(planar) > 1:
        files.append(_plot_comparison(planar, out_dir))
    summaries = [r["summary"] for r in results]
    with open(os.path.join(out_dir, "summary.json"), "w") as f:
        json.dump({"runs": summaries, "figures": files}, f, indent=1, default=float)
    text = "\n\n".join(summary_table(s) if MODELS[s["model"]].analyze == "planar" else
                        MODELS[s["model"]].analyze.text(s) for s in summaries)
    with open(os.path.join(out_dir, "summary.txt"), "w") as f:
        f.write(text + "\n")
    return {"runs": summaries, "figures": files, "text": text}
