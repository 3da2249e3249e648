"""Frequency response from a recorded run (`fracdamp analyze RUN --frf`).

H1 estimate H(f) = P_uy / P_uu (Welch) of the end displacement y against
the force u at its node, with the coherence, beside the model's FRF for the
recorded parameters,

    H(iω) = e_outᵀ [K_shaft − ω² M + Σ_b (k_b + c_b (iω)^α_b) e_b e_bᵀ]⁻¹ e_in.

The force is taken as it acted: from ``applied_inputs``, the step each
input acted at (on a busy machine many act after their stamps), held over
each step; the model is the stepped plant's own transfer function
(``core.stepped``).  A file without ``applied_inputs`` falls back to the
force held from its stamp and the continuous receptance times the hold
e^{-iωΔt/2} sinc(ωΔt/2), without which the comparison would be off by
ωΔt/2 (31 % at 100 Hz with Δt = 1 ms).
"""
from __future__ import annotations

import json
import math

import numpy as np

from ..core.shaft import Shaft


def model_frf(shaft: Shaft, f_hz: np.ndarray, in_dof: int, out_dof: int) -> np.ndarray:
    """The semi-discrete model's receptance (m/N) from ``in_dof`` to ``out_dof``."""
    out = np.empty(f_hz.size, complex)
    base = shaft.K_shaft.astype(complex)
    for i, f in enumerate(f_hz):
        w = 2 * math.pi * f
        A = base - w * w * shaft.M
        A[shaft.bearing_dofs, shaft.bearing_dofs] += [b.support_stiffness(w) for b in shaft.bearings]
        e = np.zeros(shaft.N)
        e[in_dof] = 1.0
        out[i] = np.linalg.solve(A, e)[out_dof]
    return out


def config_of_run(params: dict):
    """The PlantConfig a run recorded, through the node's own plant_config
    (keys an older file lacks take their defaults)."""
    from ..params import defaults, plant_config
    return plant_config({**defaults(), **params})


def _acting_force(run):
    """The force that acted over each run step, from ``applied_inputs`` (the
    step each input acted from, late or not; the superseded ones did not
    act), and its node; None for a file without those records."""
    recs = [rec for _name, _t, msg in run.messages(["applied_inputs"]) for rec in json.loads(msg.data)
            if rec["key"][0] == "force" and not rec["superseded"]]
    if not recs:
        return None
    origin = recs[0]["t"] - recs[0]["step"] * config_of_run(run.params).dt      # ROS time of run step 0
    return (np.array([r["step"] for r in recs]), np.array([r["value"][0] for r in recs]),
            int(recs[0]["key"][1]), origin)


def run_frf(run, nperseg: int = 4096, min_coherence: float = 0.9) -> dict:
    """The H1 estimate of a run (from :func:`fracdamp_ros.analysis.reader.open_run`)
    and the model's FRF at the same frequencies.

    The force is the one that acted at each step (``applied_inputs``: a late
    input from the step it really acted at, not from its stamp), and the
    model is the stepped plant's own transfer function (``core.stepped``:
    Newmark–GL at the recorded step and substeps, the input held over each
    step).  Files without ``applied_inputs`` fall back to the force held
    from its stamp against the continuous receptance times the hold."""
    from scipy.signal import coherence, csd, welch
    ts, ys = [], []
    for _name, t, msg in run.messages(["end_displacement"]):
        ts.append(t)
        ys.append(msg.point.y)
    acted = _acting_force(run)
    forces, node = [], None
    if acted is None:
        for _name, t, msg in run.messages(["force"]):
            st = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            if msg.header.frame_id and node is None:
                node = int(msg.header.frame_id.split("_")[1])
            forces.append((st if st > 0 else t, msg.wrench.force.y))
    if len(ts) < 256 or (acted is None and not forces):
        raise ValueError("--frf needs a run with end_displacement samples and recorded force inputs")
    t, y = np.asarray(ts), np.asarray(ys)
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    if acted is not None:
        steps, values, node, origin = acted
        k = np.rint((t - origin) / dt).astype(int)                # the run step of each sample
        # u[i]: the force over the step that starts at sample i (y[i + 1] is the first to see it)
        idx = np.searchsorted(steps, k, side="right") - 1
        u = np.where(idx >= 0, values[np.clip(idx, 0, None)], 0.0)
    else:
        ft = np.array([f[0] for f in forces])
        fv = np.array([f[1] for f in forces])
        order = np.argsort(ft, kind="stable")
        ft, fv = ft[order], fv[order]
        # the force acting over the step that ends at t_i: the last one stamped before t_i - dt/2
        idx = np.searchsorted(ft, t - 0.5 * dt, side="right") - 1
        u = np.where(idx >= 0, fv[np.clip(idx, 0, None)], 0.0)
    n = min(nperseg, y.size)
    f, Puu = welch(u, fs=fs, nperseg=n)
    _, Puy = csd(u, y, fs=fs, nperseg=n)
    _, coh = coherence(u, y, fs=fs, nperseg=n)
    keep = f > 0
    f, H, coh = f[keep], (Puy / Puu)[keep], coh[keep]
    cfg = config_of_run(run.params)
    shaft = Shaft(cfg.geometry, bearings=list(cfg.bearings))
    node = shaft.geom.elements if node is None else node
    if acted is not None:
        Hm = stepped_frf(shaft, cfg.stepped_substeps, f, shaft.node_dof(node), shaft.end_dof, dt)
    else:
        # the zero-order hold over each step adds e^{-iωΔt/2} sinc(ωΔt/2) to the continuous receptance
        x = np.pi * f * dt
        Hm = model_frf(shaft, f, shaft.node_dof(node), shaft.end_dof) * np.exp(1j * x) * np.sinc(f * dt)
    good = coh >= min_coherence
    band = [float(f[good].min()), float(f[good].max())] if good.any() else None
    err = np.abs(H - Hm) / np.abs(Hm)
    return {"input_node": node, "sample_rate_hz": fs, "frequency_hz": f, "H": H, "coherence": coh,
            "model": Hm, "band_hz": band, "force_from": "applied_inputs" if acted is not None else "stamps",
            "max_rel_error_in_band": float(err[good].max()) if good.any() else None,
            "median_rel_error_in_band": float(np.median(err[good])) if good.any() else None}


def stepped_frf(shaft: Shaft, substeps: int, f_hz: np.ndarray, in_dof: int, out_dof: int, dt: float) -> np.ndarray:
    """The plant's own transfer function as it steps (``core.stepped``) at
    the recorded step and substeps, from the force held over a step to the
    next sample."""
    from ..core.stepped import SteppedResponse
    S = SteppedResponse(shaft.M, shaft.K_shaft, shaft.bearing_dofs, dt, substeps, out_dof, [("dof", in_dof)],
                        None, omega=2 * np.pi * np.asarray(f_hz, float))
    return S.transfer(shaft.k, shaft.c, shaft.alpha)[0]


def plot_frf(res: dict, path: str) -> str:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    f = res["frequency_hz"]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].loglog(f, np.abs(res["H"]), label="H1 from the run")
    ax[0].loglog(f, np.abs(res["model"]), "--", label="model (recorded parameters)")
    ax[0].set_ylabel("|H| (m/N)")
    ax[0].legend()
    ax[1].semilogx(f, np.degrees(np.angle(res["H"])), f, np.degrees(np.angle(res["model"])), "--")
    ax[1].set_ylabel("phase (deg)")
    ax[2].semilogx(f, res["coherence"])
    ax[2].set_ylabel("coherence")
    ax[2].set_xlabel("frequency (Hz)")
    for a in ax:
        a.grid(alpha=0.3, which="both")
    fig.suptitle(f"end displacement / force at node {res['input_node']}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def frf_summary(res: dict) -> dict:
    """The JSON part (numbers for summary.json)."""
    f = res["frequency_hz"]
    return {"input_node": res["input_node"], "band_hz": res["band_hz"],
            "max_rel_error_in_band": res["max_rel_error_in_band"],
            "median_rel_error_in_band": res["median_rel_error_in_band"],
            "frequency_hz": f.tolist(), "H_abs": np.abs(res["H"]).tolist(),
            "H_phase": np.angle(res["H"]).tolist(), "coherence": res["coherence"].tolist(),
            "model_abs": np.abs(res["model"]).tolist(), "model_phase": np.angle(res["model"]).tolist()}
