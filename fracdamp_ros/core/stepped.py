"""The frequency response of the plant *as it steps*: Newmark–GL at the
internal step h = Δt/s, inputs held over each output step Δt, outputs taken
every Δt.  This is what a recorded run is a sample of, and what
identification must fit: the continuous receptance with a zero-order hold
is off by the discretisation (at Δt = 1 ms and s = 1, a fit of
(k, c, α) = (1e4, 1000, 0.3) through it lands at c +19 %, α -0.029).

At the internal step the scheme is linear and time-invariant.  In the
z-domain (ζ = e^{iωh}) with zero initial state:

* Newmark average acceleration is the trapezoidal rule: v = s_T u and
  a = s_T v with s_T = (2/h)(ζ - 1)/(ζ + 1);
* the Grünwald–Letnikov damper of (22), with Δt ż_{n+1} taken as h v_{n+1}
  for the shaft and as y_{n+1} - y_n for the base, is

      f_d = c h^-α [ (h s_T + ζ^-1 - 1 + W) w - W y ],   W = (1 - ζ^-1)^α,

  so the support's dynamic stiffness is k + c D_u on the shaft's side and
  k + c D_y on the base's, D_u = h^-α (h s_T + ζ^-1 - 1 + W), D_y = h^-α W;

and the internal-step receptance is

    H_h(ζ) = [M s_T² + K_shaft + Σ_j (k_j + c_j D_u,j) e_j e_jᵀ]⁻¹.

It is evaluated through the undamped free-free modes of (M, K_shaft), which
do not depend on the bearings, and a B × B update (Woodbury), so a new set
of bearings costs O(B³) per frequency.

The output step.  An input value held over the s internal steps of one
output step, and an output read every s internal steps, make the
output-step response an alias sum over the s internal-step frequencies
ω_k = ω + 2πk/Δt:

    H_Δ(ω) = Σ_{k<s} c_k H_h(e^{iω_k h}),   c_k = (1 - e^{-iωΔt}) / (s (e^{iω_k h} - 1)),

exactly (the held input is a sum of s exponentials at the internal rate;
decimation folds them back onto ω).  An input acting over [t_n, t_n+1)
reaches the output from t_n+1 on (strictly causal).

The plant's bounded (SOE) history approximates W's weights beyond its exact
window to its stated error; this module uses the exact W.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg


class SteppedResponse:
    """Output-step transfer functions of the stepped plant at the bins of
    a real FFT of length ``n_fft`` (the Δt grid; evaluated at z = r e^{iωΔt},
    see TAIL), or at given frequencies ``omega`` (rad/s), for any bearings.

    ``M``, ``K_shaft``: the free-free shaft (its first two modes are the
    rigid-body ones).  ``inputs``: the input channels, each ``("dof", i)`` (a force or moment
    at DOF i) or ``("base", j)`` (the base displacement under bearing j).
    ``out_dof``: the recorded DOF.
    """

    TAIL = 1e-8

    def __init__(self, M, K_shaft, bearing_dofs, dt: float, substeps: int, out_dof: int,
                 inputs, n_fft: int | None, omega=None):
        self.dt, self.s = float(dt), int(substeps)
        self.h = self.dt / self.s
        self.n_fft = None if n_fft is None else int(n_fft)
        self.inputs = [tuple(c) for c in inputs]
        self.E = np.asarray(bearing_dofs, dtype=int)
        self.B = self.E.size
        self.out = int(out_dof)
        w2, Phi = scipy.linalg.eigh(np.asarray(K_shaft, float), np.asarray(M, float))   # Φᵀ M Φ = I, Φᵀ K Φ = diag(ω²)
        # the free-free shaft's two rigid-body modes (translation, rotation) have
        # ω² = 0 exactly; LAPACK returns them as ±eps·‖K‖/‖M‖ (1e-4 here, its
        # sign and size depending on the machine's kernels), which at the
        # lowest FFT bins put the model 3e-6 off the integrator on one machine
        # and 1e-7 on another
        w2 = w2.copy()
        w2[:2] = 0.0
        # z = r e^{iωΔt}, r^-n_fft = TAIL: the FFT's wrap-around of a slowly
        # decaying (fractional, power-law) response is damped by TAIL
        if omega is None:
            self.sigma = -np.log(self.TAIL) / (self.n_fft * self.dt)
            omega = 2 * np.pi * np.fft.rfftfreq(self.n_fft, self.dt) - 1j * self.sigma
        else:                  # given (real) frequencies: the FRF itself, no FFT
            self.sigma, omega = 0.0, np.asarray(omega, dtype=complex)
        self.omega = omega
        k = np.arange(self.s)
        wk = omega[:, None] + 2 * np.pi * k[None, :] / self.dt       # (F, s) internal-step frequencies
        zeta = np.exp(1j * wk * self.h)
        self.ck = (1 - np.exp(-1j * omega * self.dt))[:, None] / (self.s * (zeta - 1))
        sT = (2 / self.h) * (zeta - 1) / (zeta + 1)
        zeta_inv = 1 / zeta
        self.log_w = np.log(1 - zeta_inv)              # W = (1 - ζ⁻¹)^α = exp(α log(1 - ζ⁻¹))
        self._u_base = self.h * sT + zeta_inv - 1      # D_u = h^-α (h s_T + ζ⁻¹ - 1 + W)
        self._by_alpha = {}
        # the undamped free-free receptance G0 = Σ_i φ_i φ_iᵀ / (s_T² + ω_i²) between
        # the DOFs the update needs: out-input, out-bearing, bearing-input, bearing-bearing
        in_dofs = sorted({i for kind, i in self.inputs if kind == "dof"})
        E = list(self.E)
        self._pairs = ([(self.out, i) for i in in_dofs] + [(self.out, b) for b in E]
                       + [(b, i) for b in E for i in in_dofs] + [(a, b) for a in E for b in E])
        flat = np.array([Phi[a] * Phi[b] for a, b in self._pairs]).T      # (N, pairs)
        G0 = np.zeros((omega.size, self.s, len(self._pairs)), complex)
        d = sT ** 2
        chunk = 1024                                  # bounded memory: (chunk·s, N) at a time
        for a in range(0, d.shape[0], chunk):
            dd = d[a:a + chunk]
            inv = 1.0 / (dd.reshape(-1)[:, None] + w2[None, :])
            G0[a:a + dd.shape[0]] = (inv @ flat).reshape(dd.shape[0], self.s, -1)
        # kept as one contiguous (F, s) array per entry: the update below is
        # elementwise over the points, B being small
        ix = {p: n for n, p in enumerate(self._pairs)}
        entry = lambda a, b: np.ascontiguousarray(G0[..., ix[(a, b)]])   # noqa: E731
        self.G_oi = {i: entry(self.out, i) for i in in_dofs}
        self.G_oE = [entry(self.out, b) for b in E]
        self.G_Ei = {i: [entry(b, i) for b in E] for i in in_dofs}
        self.G_EE = [[entry(a, b) for b in E] for a in E]

    def _operators(self, a: float, derivatives: bool):
        """D_u, D_y of one α at every point, and with ``derivatives`` ∂D_u/∂α,
        ∂D_y/∂α; kept for the last few α (the bearings of one set share
        them, and the start's grid visits each α many times): the complex
        power W costs ~25 times a product of two such arrays."""
        ops = self._by_alpha.get(a)
        if ops is None:
            if len(self._by_alpha) >= 4:
                self._by_alpha.pop(next(iter(self._by_alpha)))
            W = np.exp(a * self.log_w)
            hpow = self.h ** -a
            ops = self._by_alpha[a] = [hpow * (self._u_base + W), hpow * W, None]   # D_u, D_y
        if derivatives and ops[2] is None:
            lnh = math.log(self.h)
            ops[2] = (-lnh * ops[0] + self.log_w * ops[1], (self.log_w - lnh) * ops[1])
        return ops

    def _supports(self, k, c, alpha, derivatives: bool = False):
        """Per bearing: (k, c, D_u, D_y, ∂D/∂α or None); its shaft-side dynamic
        stiffness is Λu = k + c D_u, its base-side one Λy = k + c D_y."""
        k, c, alpha = (np.broadcast_to(np.asarray(x, float), (self.B,)) for x in (k, c, alpha))
        out = []
        for j in range(self.B):
            Du, Dy, dD = self._operators(float(alpha[j]), derivatives)
            out.append((float(k[j]), float(c[j]), Du, Dy, dD))
        return out

    def _receptances(self, lam):
        """The full system's receptances from the free-free ones and Λ (the
        shaft-side stiffness per bearing): G_oE (row), G_EE, and G_Ei, G_oi
        per input DOF, by G = G0 - G0 E Λ A⁻¹ Eᵀ G0 with A = I + Eᵀ G0 E Λ,
        so that G_Ex = A⁻¹ G0_Ex and G_ox = G0_ox - G0_oE Λ G_Ex."""
        R = range(self.B)
        A_inv = _inverse([[(1.0 if a == b else 0.0) + self.G_EE[a][b] * lam[b] for b in R] for a in R])
        col = lambda g: [sum(A_inv[a][c] * g[c] for c in R) for a in R]   # noqa: E731  A⁻¹ g
        oEl = [self.G_oE[c] * lam[c] for c in R]                            # G0_oE Λ
        G_EE = [list(x) for x in zip(*[col([self.G_EE[c][b] for c in R]) for b in R])]
        G_oE = [self.G_oE[b] - sum(oEl[c] * G_EE[c][b] for c in R) for b in R]
        G_Ei = {i: col(g) for i, g in self.G_Ei.items()}
        G_oi = {i: self.G_oi[i] - sum(oEl[c] * G_Ei[i][c] for c in R) for i in self.G_oi}
        return G_oE, G_EE, G_Ei, G_oi

    def transfer(self, k, c, alpha, derivatives: bool = False):
        """H_Δ (m per input unit) of every input channel at every bin:
        (channels, bins); with ``derivatives`` also ∂H_Δ/∂(k_j, c_j, α_j):
        (channels, 3B, bins), in the order k_0, c_0, α_0, k_1, ..."""
        sup = self._supports(k, c, alpha, derivatives)
        lam, lam_of, lam_y = [], {}, {}
        for kj, cj, Du, _Dy, _dD in sup:
            key = (kj, cj, id(Du))         # D_u is one array per α (_operators): one set forms Λu once
            if key not in lam_of:
                lam_of[key] = kj + cj * Du
            lam.append(lam_of[key])
        G_oE, G_EE, G_Ei, G_oi = self._receptances(lam)
        C = len(self.inputs)
        H = np.empty((C, self.omega.size), complex)
        dH = np.zeros((C, 3 * self.B, self.omega.size), complex) if derivatives else None
        alias = lambda x: np.einsum("fs,fs->f", self.ck, x)     # noqa: E731  Σ_k c_k x_k
        for n, (kind, i) in enumerate(self.inputs):
            if kind == "dof":
                Hh = G_oi[i]
                col = G_Ei[i]                                   # G_Ei: ∂G_oi/∂Λu_j = -G_oj G_ji
            else:                                               # base under bearing i: G_oi Λy_i
                if i not in lam_y:
                    lam_y[i] = sup[i][0] + sup[i][1] * sup[i][3]
                Hh = G_oE[i] * lam_y[i]
                col = [G_EE[a][i] * lam_y[i] for a in range(self.B)]
            H[n] = alias(Hh)
            if not derivatives:
                continue
            for j in range(self.B):
                dlam = -G_oE[j] * col[j]                        # ∂Hh/∂Λu_j
                _k, cj, Du, Dy, (dDu, dDy) = sup[j]
                parts = [dlam, dlam * Du, cj * (dlam * dDu)]    # ∂/∂k, ∂/∂c, ∂/∂α through Λu
                if kind == "base" and i == j:                   # and through Λy of its own bearing
                    g = G_oE[j]
                    parts = [parts[0] + g, parts[1] + g * Dy, parts[2] + cj * (g * dDy)]
                for q, part in enumerate(parts):
                    dH[n, 3 * j + q] = alias(part)
        return (H, dH) if derivatives else H

    def spectra(self, u) -> np.ndarray:
        """The (damped) FFTs of input sequences, one row per channel; row i
        at index m: the value acting over [t_m, t_m+1)."""
        u = np.atleast_2d(np.asarray(u, float))
        return np.fft.rfft(u * np.exp(-self.sigma * self.dt * np.arange(u.shape[1])), self.n_fft)

    def response(self, k, c, alpha, U: np.ndarray, n: int, derivatives: bool = False):
        """The output at steps 0..n-1 from rest, for inputs ``U`` from
        :meth:`spectra` (round-off grows as e^{σ t}: ~1e-10 at n = 0.8
        n_fft); with ``derivatives`` also ∂y/∂(k_j, c_j, α_j), (3B, n)."""
        grow = np.exp(self.sigma * self.dt * np.arange(n))
        if not derivatives:
            H = self.transfer(k, c, alpha)
            return np.fft.irfft(np.sum(H * U, axis=0), self.n_fft)[:n] * grow
        H, dH = self.transfer(k, c, alpha, derivatives=True)
        y = np.fft.irfft(np.sum(H * U, axis=0), self.n_fft)[:n] * grow
        dy = np.fft.irfft(np.einsum("cpf,cf->pf", dH, U), self.n_fft, axis=-1)[:, :n] * grow
        return y, dy


def _inverse(A):
    """The inverse of a B × B matrix of point arrays (nested lists of
    arrays), elementwise over the points: closed form (the adjugate) for
    B ≤ 3 (a batched LAPACK call costs ~1 µs per matrix, the bulk of an
    evaluation: 0.32 s for a three-bearing model of 345,000 points)."""
    B = len(A)
    if B == 1:
        return [[1 / A[0][0]]]
    if B == 2:
        (a, b), (c, d) = A
        det = a * d - b * c
        return [[d / det, -b / det], [-c / det, a / det]]
    if B == 3:
        (a, b, c), (d, e, f), (g, h, i) = A
        co = [[e * i - f * h, c * h - b * i, b * f - c * e],      # the adjugate: cofactors, transposed
              [f * g - d * i, a * i - c * g, c * d - a * f],
              [d * h - e * g, b * g - a * h, a * e - b * d]]
        inv_det = 1 / (a * co[0][0] + b * co[1][0] + c * co[2][0])
        return [[x * inv_det for x in row] for row in co]
    M = np.linalg.inv(np.moveaxis(np.array(A), (0, 1), (-2, -1)))
    return [[M[..., i, j] for j in range(B)] for i in range(B)]
