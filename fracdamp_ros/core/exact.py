"""Exact reference for the FE shaft on fractional bearings: the semi-discrete
system solved in the Laplace domain and inverted numerically, independent of
any time stepping (the tests measure Newmark–GL and its substeps against it).

Caputo dampers, base at rest.  With z_b = w at bearing b, D(s) = diag(c_b s^α_b)
and C_s = c_b s^(α_b - 1) z_b(0) (the initial-value term of the Caputo
transform, L{D^α z} = s^α Z - s^(α-1) z(0)):

    (M s² + K + Σ_b (k_b + c_b s^α_b) e_b e_bᵀ) X = M (s x0 + v0) + Σ_b C_s,b e_b + F(s).

In the undamped basis of (K + Σ k_b e_b e_bᵀ, M) (mass-normalised Φ, λ_i,
bearing rows U = Φ[bearings]ᵀ) the dampers are a rank-B term, and with
g = Σ_i u_i r_i/(s² + λ_i), H = Σ_i u_i u_iᵀ/(s² + λ_i) the bearing
displacements Z solve the B × B system

    (I + H D) Z = g + H C_s,      r_i = s q0_i + q̇0_i + φ_iᵀ F(s),

and any output x_o = g_o - H_o (D Z - C_s).  Modes above ``n_modes`` are
kept as residual flexibility (1/(s² + λ_i) → 1/λ_i): their free ringing is
left out, which ``modal_truncation`` quantifies (~2e-6 of the release for
the paper's shaft at 30 modes).

Inversion: the Bromwich line Re s = σ as a Fourier series (Crump 1976),
x(t) = e^{σt}/T [½ X(σ) + Σ_k Re X(σ + ikπ/T) e^{ikπt/T}], 0 < t < 2T, with
the jump x(0) subtracted (X - x0/s is O(s⁻³)), summed by one FFT.  Aliasing
is ≈ e^{-2σT}; two lines (different σ, T) must agree.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from .shaft import Shaft


@dataclass(frozen=True)
class ExactResponse:
    t: np.ndarray            # (n,) s
    x: np.ndarray            # (n,) displacement of the output dof (m)
    modal_truncation: float  # |Σ_{i>n_modes} φ_o,i q0_i|: initial content left out (m)


def _line_samples(shaft, s, q0, qd0, z0, f_modal, phi_out, u, lam, n_modes):
    """X_out(s) - x0_out,low / s for an array of s (the transform of x - x0)."""
    lo, hi = slice(0, n_modes), slice(n_modes, None)
    ul, uh = u[lo], u[hi]                         # (n, B)
    pl, ph = phi_out[lo], phi_out[hi]
    inv_h = 1.0 / lam[hi]
    H_res = (uh * inv_h[:, None]).T @ uh          # (B, B) residual flexibility
    Ho_res = (ph * inv_h) @ uh                    # (B,)
    c = shaft.c
    alpha = shaft.alpha
    a = 1.0 / (s[:, None] ** 2 + lam[lo][None, :])            # (S, n)
    r = s[:, None] * q0[lo] + qd0[lo]                          # (S, n)
    gf_res = 0.0
    go_res = 0.0
    if f_modal is not None:                                    # step force: φᵀF / s
        r = r + f_modal[lo][None, :] / s[:, None]
        gf_res = (f_modal[hi] * inv_h) @ uh / s[:, None]       # (S, B)
        go_res = (ph * inv_h) @ f_modal[hi] / s                # (S,)
    g = (a * r) @ ul + gf_res                                  # (S, B)
    go = (a * r) @ pl + go_res                                 # (S,)
    B = u.shape[1]
    H = (a @ (ul[:, :, None] * ul[:, None, :]).reshape(-1, B * B)).reshape(-1, B, B) + H_res
    Ho = (a * pl) @ ul + Ho_res                                # (S, B)
    with np.errstate(divide="ignore", invalid="ignore"):
        D = np.where(c > 0, c * s[:, None] ** alpha, 0.0)      # (S, B)
        Cs = np.where(c > 0, c * s[:, None] ** (alpha - 1.0) * z0, 0.0)
    A = np.eye(B)[None] + H * D[:, None, :]
    Z = np.linalg.solve(A, (g + np.einsum("sbc,sc->sb", H, Cs))[..., None])[..., 0]
    X = go - np.einsum("sb,sb->s", Ho, D * Z - Cs)
    x0_low = pl @ q0[lo]
    return X - x0_low / s, x0_low


def shaft_exact_response(shaft: Shaft, t_end: float, dt: float, *, x0=None, v0=None,
                         force=None, out_dof: int | None = None, n_modes: int = 30,
                         sigma_T: float = 12.0, T: float | None = None,
                         omega_max: float | None = None) -> ExactResponse:
    """Exact x_out(t) at t = dt, 2 dt, ..., t_end (Caputo dampers).

    Parameters
    ----------
    x0, v0 : (N,) initial state (default at rest).
    force : (N,) force vector switched on at t = 0 and held (a step).
    out_dof : output DOF (default: w of the right end).
    n_modes : modes kept dynamic; the rest as residual flexibility.
    sigma_T, T : the Bromwich line Re s = σ = sigma_T / T, period 2T
        (default T = 2 t_end): aliasing ≈ e^{-2 sigma_T}.
    omega_max : highest frequency on the line (default 2.5× the highest kept
        mode: X - x0/s is O(s⁻³) beyond it; 20× changes the paper's cases by < 1e-9).
    """
    N = shaft.N
    x0 = np.zeros(N) if x0 is None else np.asarray(x0, float)
    v0 = np.zeros(N) if v0 is None else np.asarray(v0, float)
    out = shaft.end_dof if out_dof is None else int(out_dof)
    lam, Phi = shaft.undamped_modes()
    if np.any(lam[:n_modes] <= 0):
        raise ValueError("exact reference needs a supported shaft (no rigid-body modes)")
    n_modes = min(int(n_modes), N)
    T = 2.0 * t_end if T is None else float(T)
    sigma = sigma_T / T
    omega_max = 2.5 * math.sqrt(lam[n_modes - 1]) if omega_max is None else float(omega_max)
    # FFT grid: time spacing 2T/K must divide dt, and Kπ/T must reach omega_max
    per_dt = max(1, int(math.ceil(omega_max * T / math.pi / (2 * T / dt))))
    K = int(round(2 * T / dt)) * per_dt
    q0, qd0 = Phi.T @ shaft.M @ x0, Phi.T @ shaft.M @ v0
    z0 = x0[shaft.bearing_dofs]
    f_modal = None if force is None else Phi.T @ np.asarray(force, float)
    u = Phi[shaft.bearing_dofs, :].T
    phi_out = Phi[out, :]
    Y = np.empty(K, complex)
    chunk = 1 << 15
    for k0 in range(0, K, chunk):
        k = np.arange(k0, min(K, k0 + chunk))
        Y[k], x0_low = _line_samples(shaft, sigma + 1j * math.pi * k / T, q0, qd0, z0, f_modal,
                                     phi_out, u, lam, n_modes)
    Y[0] *= 0.5
    series = (K * np.fft.ifft(Y)).real               # Σ_k Y_k e^{2πi kj/K}, t_j = 2T j / K
    n = int(round(t_end / dt))
    j = np.arange(1, n + 1) * per_dt
    t = j * (2 * T / K)
    x = np.exp(sigma * t) / T * series[j] + x0_low
    trunc = float(abs(phi_out[n_modes:] @ q0[n_modes:]))
    return ExactResponse(t, x, trunc)


def viscous_exact_response(shaft: Shaft, t_end: float, dt: float, *, x0=None, force=None,
                           out_dof: int | None = None) -> np.ndarray:
    """α = 1 everywhere: the exact solution of M ẍ + C ẋ + K x = F by the
    matrix exponential of the first-order system (an independent check of
    :func:`shaft_exact_response`)."""
    from scipy.linalg import expm
    if not np.all(shaft.alpha == 1.0):
        raise ValueError("viscous_exact_response needs alpha = 1 on every bearing")
    N = shaft.N
    x0 = np.zeros(N) if x0 is None else np.asarray(x0, float)
    F = np.zeros(N) if force is None else np.asarray(force, float)
    x_static = np.linalg.solve(shaft.stiffness(), F)     # steady state of the step force
    E = expm(shaft.viscous_state_matrix() * dt)
    y = np.concatenate((x0 - x_static, np.zeros(N)))
    out = shaft.end_dof if out_dof is None else int(out_dof)
    n = int(round(t_end / dt))
    res = np.empty(n)
    for i in range(n):
        y = E @ y
        res[i] = y[out] + x_static[out]
    return res
