"""Analysis of a recorded rotor run (``model: rotor``): the orbit at each
probe node, the 1x order tracked against speed (the Bode plot of a run-up:
amplitude and phase of the synchronous response), a spectral map against
speed, and the run-up's peak speed beside the critical speeds of the
Campbell diagram of the same rotor (rebuilt from the run's parameters).

Order tracking: over blocks of ``REVS`` whole revolutions of the keyphasor
angle φ (unwrapped), the 1x phasor of a probe reading r is
A = 2 ⟨r e^{−iφ}⟩, so that r ≈ Re(A e^{iφ}) (amplitude |A|, zero to peak;
phase arg A, from the keyphasor's zero); the block's speed is its mean Ω.
"""
from __future__ import annotations

import math
import os
from typing import NamedTuple

import numpy as np

REVS = 4               # revolutions per order-tracking block
MIN_SPEED = 1.0        # rad/s: slower blocks are not tracked (a revolution would take > 6 s)


class RotorRecord(NamedTuple):
    t: np.ndarray              # (n,) s from the first sample
    names: tuple               # probe names
    readings: np.ndarray       # (n, P) m
    phi: np.ndarray            # (n,) keyphasor φ, unwrapped (rad)
    speed: np.ndarray          # (n,) Ω (rad/s), from shaft_state's spin velocity


def load(run) -> RotorRecord:
    """The probes, the keyphasor and the speed of a rotor run (``open_run``)."""
    t, rows, st, sw, names = [], [], [], [], None
    for name, _lt, msg in run.messages(["probes", "shaft_state"]):
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        if name == "probes":
            names = names or tuple(msg.name)
            t.append(stamp)
            rows.append(msg.position)
        elif msg.velocity:
            st.append(stamp)
            sw.append(msg.velocity[-1])           # spin: the last joint
    if not t or names is None or names[-1] != "keyphasor" or not st:
        raise ValueError(f"{run.path}: not a rotor run with probes (no probes or shaft_state messages)")
    if len(names) == 1:
        raise ValueError(f"{run.path}: the rotor had no probes (parameter probes): no orbit or 1x order to "
                         f"analyse; record it with probes, e.g. those of config/rotor.yaml")
    t, rows = np.array(t), np.array(rows, float)
    order = np.argsort(t, kind="stable")
    t, rows = t[order], rows[order]
    speed = np.interp(t, np.array(st), np.array(sw))
    return RotorRecord(t - t[0], names[:-1], rows[:, :-1], np.unwrap(rows[:, -1]), speed)


class Order(NamedTuple):
    t: np.ndarray              # block centres (s)
    speed: np.ndarray          # rad/s
    phasor: np.ndarray         # (blocks, P) complex: reading ≈ Re(A e^{iφ})


def track_1x(rec: RotorRecord, revs: int = REVS) -> Order:
    """The 1x phasor of every probe over blocks of ``revs`` revolutions."""
    rev = np.floor((rec.phi - rec.phi[0]) / (2 * math.pi * revs)).astype(int)
    edges = np.flatnonzero(np.diff(rev)) + 1
    t, w, A = [], [], []
    for a, b in zip(edges[:-1], edges[1:]):
        if b - a < 8 or rec.speed[a:b].mean() < MIN_SPEED:
            continue
        e = np.exp(-1j * rec.phi[a:b])
        t.append(rec.t[a:b].mean())
        w.append(rec.speed[a:b].mean())
        A.append(2 * (rec.readings[a:b] * e[:, None]).mean(axis=0))
    P = rec.readings.shape[1]
    return Order(np.array(t), np.array(w), np.array(A, complex).reshape(-1, P))


def orbit_pairs(probes) -> list:
    """Probe pairs at one node with axes apart (an x-y pair), as
    ((i, j), 2x2 matrix taking (X, Y) to the two readings)."""
    out = []
    for i, (_ni, node_i, ang_i) in enumerate(probes):
        for j in range(i + 1, len(probes)):
            _nj, node_j, ang_j = probes[j]
            if node_i == node_j and abs(math.sin(ang_j - ang_i)) > 0.5:
                out.append(((i, j), np.array([[math.cos(ang_i), math.sin(ang_i)],
                                              [math.cos(ang_j), math.sin(ang_j)]])))
    return out


def major_axis(X, Y):
    """Semi-major axis of the orbit x + iy of complex amplitudes X, Y."""
    return 0.5 * (np.abs(X + 1j * Y) + np.abs(X - 1j * Y))


def rotor_of(params: dict):
    """The run's rotor and its configuration, from its recorded parameters."""
    from ...params import defaults, layout, plant_config
    from .params import rotor_of as built
    cfg = plant_config({**defaults(**layout(params)), **params})
    return built(cfg), cfg.rotor


def analyze_rotor_run(path: str, progress=None) -> dict:
    """A rotor run's order tracking, orbits, spectral map and critical speeds."""
    from ...analysis.reader import open_run
    from .physics import campbell, unbalance_response
    run = open_run(path)
    rec = load(run)
    rotor, rc = rotor_of(run.params)
    order = track_1x(rec)
    probes = [(p.name, p.node, p.angle) for p in rc.probes]
    lo, hi = float(rec.speed.min()), float(rec.speed.max())
    speeds = np.linspace(max(lo, 0.0), max(hi, lo + 1.0), 25)
    camp = campbell(rotor, speeds, n=4)
    model = unbalance_response(rotor, rc.unbalances, order.speed) if order.speed.size else None
    summary = {"file": os.path.basename(path), "model": "rotor", "duration_s": float(rec.t[-1]),
               "samples": int(rec.t.size), "speed_range_rad_s": [lo, hi], "probes": {},
               "critical_speeds_rad_s": camp.critical_speeds,
               "criticals": [c.as_dict() for c in camp.criticals], "gap": run.gap_text()}
    for k, (name, node, ang) in enumerate(probes):
        amp = np.abs(order.phasor[:, k]) if order.speed.size else np.zeros(0)
        i = int(np.argmax(amp)) if amp.size else None
        summary["probes"][name] = {"node": node, "angle_rad": ang,
                                   "peak_1x_m": None if i is None else float(amp[i]),
                                   "peak_speed_rad_s": None if i is None else float(order.speed[i])}
    pairs = orbit_pairs(probes)
    if pairs and order.speed.size:
        (i, j), T = pairs[0]
        XY = np.linalg.solve(T, order.phasor[:, [i, j]].T)
        ax = major_axis(XY[0], XY[1])
        k = int(np.argmax(ax))
        summary["peak_speed_rad_s"] = float(order.speed[k])
        summary["peak_major_axis_m"] = float(ax[k])
    else:
        first = next(iter(summary["probes"].values()), {})
        summary["peak_speed_rad_s"] = first.get("peak_speed_rad_s")
    # an unbalance drives the forward whirl: the run-up's peak is compared with
    # the mostly forward critical speeds (all of them if there is none)
    crit = [c.speed for c in camp.criticals if c.forward >= 0.5] or camp.critical_speeds
    if crit and summary.get("peak_speed_rad_s") is not None:
        c = min(crit, key=lambda c: abs(c - summary["peak_speed_rad_s"]))
        summary["nearest_critical_rad_s"] = c
        summary["peak_vs_critical"] = summary["peak_speed_rad_s"] / c - 1.0
    return {"summary": summary, "record": rec, "order": order, "campbell": camp, "model": model,
            "probes": probes, "pairs": pairs}


def summary_text(s: dict) -> str:
    lines = [f"rotor run {s['file']}"]
    if s.get("gap"):
        lines.append(f"  WARNING: {s['gap']}")
    lo, hi = s["speed_range_rad_s"]
    lines.append(f"  duration {s['duration_s']:.3f} s, {s['samples']} probe samples, speed {lo:.1f}-{hi:.1f} rad/s")
    for name, p in s["probes"].items():
        if p["peak_1x_m"] is not None:
            lines.append(f"  probe {name} (node {p['node']}): peak 1x {p['peak_1x_m']:.4e} m at "
                         f"{p['peak_speed_rad_s']:.1f} rad/s")
    if s.get("peak_speed_rad_s") is not None:
        lines.append(f"  run-up peak at {s['peak_speed_rad_s']:.1f} rad/s")
    lines.append("  critical speeds (Campbell): " + (
        ", ".join(f"{c['speed']:.1f} rad/s ({c['whirl']})" for c in s["criticals"])
        or "none in the run's speed range"))
    if s.get("peak_vs_critical") is not None:
        lines.append(f"  peak vs nearest critical {s['nearest_critical_rad_s']:.1f} rad/s: "
                     f"{s['peak_vs_critical']:+.2%}")
    return "\n".join(lines)


def plot_rotor_run(res, out_dir: str, stem: str) -> list:
    """Orbits, the Bode plot of the 1x order, and the spectral map against speed."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rec, order, files = res["record"], res["order"], []
    # orbits: the last second at each x-y probe pair
    if res["pairs"]:
        fig, axes = plt.subplots(1, len(res["pairs"]), figsize=(4.5 * len(res["pairs"]), 4.5), squeeze=False)
        keep = rec.t >= rec.t[-1] - 1.0
        for ax, ((i, j), T) in zip(axes[0], res["pairs"]):
            xy = np.linalg.solve(T, rec.readings[keep][:, [i, j]].T) * 1e6
            ax.plot(xy[0], xy[1], lw=0.8)
            ax.set_aspect("equal")
            ax.set_xlabel("x (µm)")
            ax.set_ylabel("y (µm)")
            ax.set_title(f"orbit at {rec.names[i]}/{rec.names[j]}, last 1 s")
        p = os.path.join(out_dir, f"{stem}_orbit.png")
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    if order.speed.size:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        rotor_probes = res["probes"]
        for k, name in enumerate(rec.names):
            a1.plot(order.speed, np.abs(order.phasor[:, k]) * 1e6, ".", ms=3, label=f"{name} (run)")
            a2.plot(order.speed, np.degrees(np.angle(order.phasor[:, k])), ".", ms=3)
            if res["model"] is not None:
                _n, node, ang = rotor_probes[k]
                R = res["model"].response
                m = math.cos(ang) * R[:, 4 * node] + math.sin(ang) * R[:, 4 * node + 1]
                srt = np.argsort(order.speed)
                a1.plot(order.speed[srt], np.abs(m[srt]) * 1e6, "-", lw=0.8, label=f"{name} (steady, model)")
        for c in res["campbell"].critical_speeds:
            a1.axvline(c, color="k", ls=":", lw=0.8)
        a1.set_ylabel("1x amplitude (µm)")
        a1.legend(fontsize=7)
        a1.set_title("1x order against speed (dotted: Campbell critical speeds)")
        a2.set_ylabel("1x phase (deg)")
        a2.set_xlabel("speed (rad/s)")
        p = os.path.join(out_dir, f"{stem}_bode.png")
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)
    files.append(_spectral_map(res, out_dir, stem, plt))
    return files


def _spectral_map(res, out_dir, stem, plt):
    """The first probe's spectrum in 0.512 s segments (7/8 overlapping), each at its mean speed."""
    from scipy.signal import spectrogram
    rec = res["record"]
    fs = 1.0 / float(np.median(np.diff(rec.t)))
    nper = min(512, rec.t.size)
    f, tc, S = spectrogram(rec.readings[:, 0], fs=fs, nperseg=nper, noverlap=nper * 7 // 8, mode="magnitude")
    w = np.interp(tc, rec.t, rec.speed)
    fig, ax = plt.subplots(figsize=(8, 5))
    W, F = np.meshgrid(w, f)
    sc = ax.scatter(W.ravel(), F.ravel(), c=20 * np.log10(S.ravel() + 1e-30), s=6, marker="s", cmap="viridis",
                    vmin=20 * np.log10(S.max() + 1e-30) - 60, linewidths=0)
    fig.colorbar(sc, label="dB")
    ws = res["campbell"].speeds
    for j in range(min((len(m.modes) for m in res["campbell"].modes), default=0)):
        ax.plot(ws, [m.modes[j].omega / (2 * math.pi) for m in res["campbell"].modes], color="tab:orange",
                lw=1.2, zorder=3)
    ax.plot(ws, ws / (2 * math.pi), "r--", lw=1.0, label="1x", zorder=3)
    ax.set_ylim(0, min(f.max(), 2 * max(ws.max(), 1.0) / (2 * math.pi)))
    ax.set_xlabel("speed (rad/s)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"spectral map of {rec.names[0]} (orange: Campbell modes)")
    ax.legend(fontsize=7)
    p = os.path.join(out_dir, f"{stem}_spectral_map.png")
    fig.tight_layout()
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p
