"""The local least-squares fit of the partials' envelopes (paper eq. (2)).

At grid frames t_j = j·hop (1/8 cycle) the model trend + slope +
Σ_k A_k cos kΦ + B_k sin kΦ is fitted jointly under a smooth window about
three periods long, giving the complex envelopes c_k = a_k e^{iθ_k} (C, K, J)
and the trend (C, J). Derivation and measurements: docs/notes/harmonics.md.
"""

from __future__ import annotations

import numpy as np

# --------------------------------------------------------------------------
# demodulation
# --------------------------------------------------------------------------
def _window_sums(y: np.ndarray, half: np.ndarray, hop: int, n_grid: int) -> np.ndarray:
    """Σ_τ w_j(τ)·y(τ) at the grid frames t_j = j·hop, j < n_grid; y (R, ..., N).

    The window w_j (one per row r, with half[r]) is a boxcar of one period
    (2·half+1 frames), sampled every ``hop`` frames and smoothed by two more
    boxcars of about one period on that grid: ≈ a cubed boxcar, support ≈ 3
    periods, σ ≈ P/2, positive, cut (not renormalised) at the clip's ends. The
    first boxcar of one period has exact zeros at the harmonic spacing, so
    neighbouring partials barely leak into each other's estimate. Running sums
    make the cost one cumulative sum of ``y`` whatever the period.
    """
    n = y.shape[-1]
    out = np.empty(y.shape[:-1] + (n_grid,), dtype=y.dtype)
    for h in np.unique(half):
        rows = np.nonzero(half == h)[0]
        h = int(h)
        h2 = max(1, int(round(h / hop)))
        sub = y[rows] if rows.size != half.size else y
        s = np.empty(sub.shape[:-1] + (n + 1,), dtype=np.result_type(sub.dtype, np.float64))
        s[..., 0] = 0.0
        np.cumsum(sub, axis=-1, out=s[..., 1:])
        # First pass at the grid positions, extended by 2·h2 samples either
        # side so the two grid passes see the zero padding correctly.
        j = np.arange(-2 * h2, n_grid + 2 * h2)
        pos = j * hop
        b = s[..., np.clip(pos + h + 1, 0, n)] - s[..., np.clip(pos - h, 0, n)]
        for _ in range(2):
            zero = np.zeros(b.shape[:-1] + (1,), dtype=b.dtype)
            c = np.concatenate([zero, np.cumsum(b, axis=-1)], axis=-1)
            m = b.shape[-1]
            k = np.arange(m)
            b = c[..., np.minimum(k + h2 + 1, m)] - c[..., np.maximum(k - h2, 0)]
        out[rows] = b[..., 2 * h2 : 2 * h2 + n_grid]
    return out


def _basis(n_k: int, slopes: bool) -> np.ndarray:
    """Rows (power of (τ−t), is_sine, harmonic) of the local model's columns."""
    rows = [(0, 0, 0), (1, 0, 0)]
    rows += [(0, s, k) for k in range(1, n_k + 1) for s in (0, 1)]
    if slopes:
        rows += [(1, s, k) for k in range(1, n_k + 1) for s in (0, 1)]
    return np.array(rows, dtype=np.int64)


def _phasors(phase: np.ndarray, m_max: int) -> np.ndarray:
    """e^{imΦ} for m = 0..m_max, (..., m_max+1, N), by repeated products
    (one complex exponential instead of m_max+1)."""
    e1 = np.exp(1j * phase)
    out = np.empty(phase.shape[:-1] + (m_max + 1, phase.shape[-1]), dtype=np.complex128)
    out[..., 0, :] = 1.0
    for m in range(1, m_max + 1):
        np.multiply(out[..., m - 1, :], e1, out=out[..., m, :])
    return out


def _window_weights(half: int, hop: int, j: int, n: int) -> np.ndarray:
    """The weights w_j(τ), τ = 0..n−1, that :func:`_window_sums` applies at t_j."""
    h2 = max(1, int(round(half / hop)))
    box2 = np.ones(2 * h2 + 1)
    c2 = np.convolve(box2, box2)  # offsets −2h2..2h2 on the grid
    w = np.zeros(n)
    for i, c in enumerate(c2):
        centre = (j + i - 2 * h2) * hop
        lo, hi = max(centre - half, 0), min(centre + half + 1, n)
        if lo < hi:
            w[lo:hi] += c
    return w


def _fit_span(half_g: np.ndarray, hop: int, n: int, n_grid: int) -> tuple[np.ndarray, np.ndarray]:
    """Per group, the first and last grid index whose window is centred a
    period or more inside the clip (beyond them the fit is extrapolated)."""
    period_g = 2.0 * half_g.astype(np.float64) + 1.0
    j_lo = np.minimum(np.ceil(np.minimum(period_g, 0.5 * (n - 1)) / hop).astype(np.int64), n_grid - 1)
    j_hi = np.maximum(np.floor(np.maximum(n - 1 - period_g, 0.5 * (n - 1)) / hop).astype(np.int64), j_lo)
    return j_lo, j_hi


def _local_fit(
    x: np.ndarray,
    phase: np.ndarray,
    channel_group: np.ndarray,
    half_g: np.ndarray,
    valid: np.ndarray,
    hop: int,
    n_grid: int,
    tscale: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local least squares at the grid frames t_j = j·hop.

    At each t_j, fit with the window of :func:`_window_sums` the model ::

        β0 + β1·(τ−t) + Σ_k A_k cos kΦ(τ) + B_k sin kΦ(τ)

    to x(τ): the trend's value and slope, and each partial's complex envelope
    c_k = A_k − i·B_k (partial_k = Re(c_k e^{ikΦ})), fitted jointly so trend,
    cosines and sines stay apart where the window is not symmetric. Stages:
    the right-hand sides (:func:`_right_hand_sides`), the normal equations and
    their solution at the well-centred grid frames (:func:`_solve_inner`),
    and within a period of either end one window per end with envelope slopes,
    extrapolated (:func:`_fit_ends`).

    x (C, N), phase (G, N), valid (G, K, J) 0/1. Returns trend (C, J),
    envelopes c (C, K, J) and their rates ċ (C, K, J) per frame, complex.
    """
    n_ch, n = x.shape
    n_k = valid.shape[1]
    tau = (np.arange(n, dtype=np.float64) - 0.5 * (n - 1)) / tscale
    # Per group: the grid frames whose window centre is at least a period
    # from either end (the others are extrapolated from the end windows).
    j_lo_g, j_hi_g = _fit_span(half_g, hop, n, n_grid)
    inner = np.arange(int(j_lo_g.min()), int(j_hi_g.max()) + 1)
    t_all = (np.arange(n_grid) * hop - 0.5 * (n - 1)) / tscale
    t = t_all[inner]
    basis = _basis(n_k, False)
    rhs = _right_hand_sides(x, phase, channel_group, half_g[channel_group], hop, n_grid, inner, tau, t, basis.shape[0])
    sol = _solve_inner(rhs, phase, channel_group, half_g, valid, hop, n_grid, inner, tau, t, basis)

    trend = np.empty((n_ch, n_grid))
    env = np.empty((n_ch, n_k, n_grid), dtype=np.complex128)
    denv = np.empty((n_ch, n_k, n_grid), dtype=np.complex128)
    trend[:, inner] = sol[:, :, 0]
    env[:, :, inner] = np.moveaxis(sol[:, :, 2::2] - 1j * sol[:, :, 3::2], -1, 1)
    if inner.size > 1:
        denv[:, :, inner] = np.gradient(env[:, :, inner], hop, axis=-1)
    else:
        denv[:, :, inner] = 0.0
    _fit_ends(x, phase, channel_group, half_g, valid, hop, tau, t_all, tscale, (j_lo_g, j_hi_g), trend, env, denv)
    return trend, env, denv


def _gram_map(basis: np.ndarray) -> np.ndarray:
    """coef_mat (3·(2K+1)·2, M·M): the Gram matrix of the basis' columns as a
    linear map of the window sums S[p, m] = Σ w (τ−t)^p e^{imΦ} (real and
    imaginary parts interleaved), M = basis rows.

    gram = Re S[p,|i−j|]·A + Re S[p,i+j]·B + Im S[p,i+j]·Cs + Im S[p,|i−j|]·D:
    cos·cos = ½[cos(i−j) + cos(i+j)], sin·sin = ½[cos(i−j) − cos(i+j)],
    cos(iΦ)·sin(jΦ) = ½[sin(i+j) − sin(i−j)], sin(iΦ)·cos(jΦ) = ½[sin(i+j) + sin(i−j)].
    One BLAS product then replaces two complex gathers and seven passes over
    (g, J, M, M) (half of the decomposition's time with one fundamental per
    channel).
    """
    m = basis.shape[0]
    n_k = int(basis[:, 2].max())
    ms = np.arange(0, 2 * n_k + 1)
    p = basis[:, 0][:, None] + basis[:, 0][None, :]
    ki, kj = basis[:, 2][:, None], basis[:, 2][None, :]
    si, sj = basis[:, 1][:, None], basis[:, 1][None, :]
    d, a = np.abs(ki - kj), ki + kj
    sg = np.sign(ki - kj)
    coef_a = np.where(si == sj, 0.5, 0.0)
    coef_b = np.where(si == sj, np.where(si == 0, 0.5, -0.5), 0.0)
    coef_c = np.where(si != sj, 0.5, 0.0)
    coef_d = np.where(si != sj, np.where(si == 0, -0.5, 0.5) * sg, 0.0)
    n_s = ms.size
    coef_mat = np.zeros((3 * n_s * 2, m * m))
    flat_ij = np.arange(m * m).reshape(m, m)
    for coef, idx, part in ((coef_a, d, 0), (coef_b, a, 0), (coef_c, a, 1), (coef_d, d, 1)):
        np.add.at(coef_mat, ((p * n_s + idx) * 2 + part, flat_ij), coef)
    return coef_mat


def _right_hand_sides(
    x: np.ndarray, phase: np.ndarray, channel_group: np.ndarray, half_c: np.ndarray, hop: int, n_grid: int,
    inner: np.ndarray, tau: np.ndarray, t: np.ndarray, m: int,
) -> np.ndarray:
    """rhs (C, J_inner, M): window sums of x, (τ−t)·x, x·cos kΦ and x·sin kΦ
    (the basis' column order) at the inner grid frames."""
    n_ch, n = x.shape
    n_k = (m - 2) // 2
    r0 = np.empty((n_ch, n_k + 1, inner.size), dtype=np.complex128)
    # Channels in small chunks: the (chunk, K+1, N) products stay in cache,
    # which on a busy machine is most of the cost.
    chunk = max(1, int(2e6 // ((n_k + 1) * n * 16)))
    shared = _phasors(phase[:1], n_k) if phase.shape[0] == 1 else None  # (1, K+1, N)
    for c0 in range(0, n_ch, chunk):
        rows = np.arange(c0, min(n_ch, c0 + chunk))
        ek = shared if shared is not None else _phasors(phase[channel_group[rows]], n_k)
        prod = ek * x[rows, None, :]
        r0[rows] = _window_sums(prod, half_c[rows], hop, n_grid)[..., inner]
    r1 = _window_sums(x * tau, half_c, hop, n_grid)[..., inner] - t * r0[:, 0].real
    rhs = np.empty((n_ch, inner.size, m))
    rhs[:, :, 0] = r0[:, 0].real
    rhs[:, :, 1] = r1
    rhs[:, :, 2::2] = np.moveaxis(r0[:, 1:].real, 1, -1)
    rhs[:, :, 3::2] = np.moveaxis(r0[:, 1:].imag, 1, -1)
    return rhs


def _solve_inner(
    rhs: np.ndarray, phase: np.ndarray, channel_group: np.ndarray, half_g: np.ndarray, valid: np.ndarray,
    hop: int, n_grid: int, inner: np.ndarray, tau: np.ndarray, t: np.ndarray, basis: np.ndarray,
) -> np.ndarray:
    """sol (C, J_inner, M): the normal equations per group (window sums of
    (τ−t)^p·e^{imΦ}, p ≤ 2, m ≤ 2K, through :func:`_gram_map`) solved for
    every channel of the group at the inner grid frames."""
    n_ch = rhs.shape[0]
    n_groups, n = phase.shape
    n_k = valid.shape[1]
    m = basis.shape[0]
    n_s = 2 * n_k + 1
    coef_mat = _gram_map(basis)
    col_k = basis[:, 2]
    harm = col_k > 0
    eye = np.eye(m)
    trivial = n_groups == n_ch and np.array_equal(channel_group, np.arange(n_ch))
    # In chunks of groups (each is (J, M, M); in the one-fundamental-per-
    # channel mode they would not fit all at once).
    sol = np.empty((n_ch, inner.size, m))
    g_chunk = max(1, int(1e6 // (inner.size * m * m)))
    for g0 in range(0, n_groups, g_chunk):
        gs = np.arange(g0, min(n_groups, g0 + g_chunk))
        e = _phasors(phase[gs], 2 * n_k)  # (g, 2K+1, N)
        w0 = _window_sums(e, half_g[gs], hop, n_grid)[..., inner]
        w1 = _window_sums(e[:, : n_k + 1] * tau, half_g[gs], hop, n_grid)[..., inner]
        tau_sums = _window_sums(
            np.broadcast_to(np.stack([tau, tau * tau]), (gs.size, 2, n)).copy(), half_g[gs], hop, n_grid
        )[..., inner]
        sm = np.zeros((gs.size, 3, n_s, inner.size), dtype=np.complex128)
        sm[:, 0] = w0
        sm[:, 1, : n_k + 1] = w1 - t * w0[:, : n_k + 1]
        sm[:, 2, 0] = tau_sums[:, 1] - 2 * t * tau_sums[:, 0] + t * t * w0[:, 0]
        sm = np.ascontiguousarray(np.moveaxis(sm, -1, 1))  # (g, J, 3, 2K+1)
        gram = (sm.view(np.float64).reshape(gs.size * inner.size, -1) @ coef_mat).reshape(gs.size, inner.size, m, m)
        # Partials at or above the Nyquist guard are left out of the model
        # (valid is per group: it depends on the group's f0 only).
        off = np.zeros((gs.size, inner.size, m), dtype=bool)
        off[:, :, harm] = np.moveaxis(valid[gs][:, :, inner], 1, -1)[:, :, col_k[harm] - 1] < 0.5
        if off.any():
            gram = np.where(off[..., :, None] | off[..., None, :], 0.0, gram)
            gram = gram + off[..., :, None] * eye
        # the ridge on the diagonal, in place (gram is this chunk's own array)
        diag_idx = np.arange(m)
        gram[..., diag_idx, diag_idx] += (1e-10 / m) * np.einsum("gjii->gj", gram)[..., None]
        if trivial:
            b = np.where(off, 0.0, rhs[gs])
            sol[gs] = np.linalg.solve(gram, b[..., None])[..., 0]
            continue
        for li, g_i in enumerate(gs):
            idx = np.nonzero(channel_group == g_i)[0]
            # One factorisation per grid frame serves all the group's channels.
            b = np.where(off[li][None], 0.0, rhs[idx])
            sol[idx] = np.moveaxis(np.linalg.solve(gram[li], np.moveaxis(b, 0, -1)), -1, 0)
    return sol


def _fit_ends(
    x: np.ndarray, phase: np.ndarray, channel_group: np.ndarray, half_g: np.ndarray, valid: np.ndarray,
    hop: int, tau: np.ndarray, t_all: np.ndarray, tscale: float, span: tuple[np.ndarray, np.ndarray],
    trend: np.ndarray, env: np.ndarray, denv: np.ndarray,
) -> None:
    """Fill trend, env, denv in place at the grid frames outside each group's
    well-centred span (``span`` = (j_lo, j_hi) per group): one window per end
    and group, fitted with envelope slopes (A_k + A'_k·(τ−t), ...; explicit
    weights) and extrapolated along them, which removes the first-order bias
    of a chirp or a decay at the ends."""
    n = x.shape[1]
    n_grid = t_all.size
    n_k = env.shape[1]
    full = _basis(n_k, True)
    for g_i in range(phase.shape[0]):
        j_lo, j_hi = int(span[0][g_i]), int(span[1][g_i])
        for j_c, js in ((j_lo, np.arange(0, j_lo)), (j_hi, np.arange(j_hi + 1, n_grid))):
            if js.size == 0:
                continue
            idx = np.nonzero(channel_group == g_i)[0]
            w = _window_weights(int(half_g[g_i]), hop, j_c, n)
            full_coef = _end_window_coefficients(x[idx], phase[g_i], valid[g_i, :, j_c] > 0.5, w, tau, t_all[j_c], full)
            lever = (t_all[js] - t_all[j_c]) * tscale  # frames
            beta0, beta1 = full_coef[0], full_coef[1] / tscale
            trend[np.ix_(idx, js)] = beta0[:, None] + beta1[:, None] * lever[None, :]
            cos0 = [i for i, (pw, sn, k) in enumerate(full) if pw == 0 and sn == 0 and k > 0]
            sin0 = [i for i, (pw, sn, k) in enumerate(full) if pw == 0 and sn == 1 and k > 0]
            cos1 = [i for i, (pw, sn, k) in enumerate(full) if pw == 1 and sn == 0 and k > 0]
            sin1 = [i for i, (pw, sn, k) in enumerate(full) if pw == 1 and sn == 1 and k > 0]
            c_val = (full_coef[cos0] - 1j * full_coef[sin0]).T  # (c, K)
            c_rate = (full_coef[cos1] - 1j * full_coef[sin1]).T / tscale
            env[np.ix_(idx, np.arange(n_k), js)] = c_val[:, :, None] + c_rate[:, :, None] * lever
            denv[np.ix_(idx, np.arange(n_k), js)] = np.broadcast_to(c_rate[:, :, None], (idx.size, n_k, js.size))


def _end_window_coefficients(
    xg: np.ndarray, phase: np.ndarray, ok_k: np.ndarray, w: np.ndarray, tau: np.ndarray, t_c: float,
    full: np.ndarray,
) -> np.ndarray:
    """Coefficients (M2, c) of the basis ``full`` (with slopes) for the rows
    xg (c, N) under the explicit window weights w (N,) centred at t_c; the
    columns of partials at or above the Nyquist guard (``ok_k`` False) are 0."""
    sel = np.nonzero(w > 0)[0]
    lag = tau[sel] - t_c
    ph = phase[sel]
    cols = [np.ones(sel.size), lag]
    for pw, sn, k in full[2:]:
        trig = np.sin(k * ph) if sn else np.cos(k * ph)
        cols.append(trig * lag if pw else trig)
    bmat = np.stack(cols, axis=1)  # (L, M2)
    keep = np.ones(full.shape[0], dtype=bool)
    keep[2:] = ok_k[full[2:, 2] - 1]
    bk = bmat[:, keep]
    gram_e = bk.T @ (bk * w[sel][:, None])
    # A mild prior that envelopes and trend change slowly: on a clip of two
    # or three cycles the slope columns are nearly collinear with the others
    # (normal matrix conditioned ~1e9) and would extrapolate wildly; 1e-3 of
    # the window's weight shrinks a well-determined slope by well under 1 %.
    slope_cols = np.nonzero(full[keep][:, 0] == 1)[0]
    ridge = np.full(bk.shape[1], 1e-10 * np.trace(gram_e) / bk.shape[1])
    ridge[slope_cols] += 1e-3 * float(w[sel].sum())
    gram_e = gram_e + np.diag(ridge)
    coef = np.linalg.solve(gram_e, bk.T @ (xg[:, sel] * w[sel]).T)
    full_coef = np.zeros((full.shape[0], xg.shape[0]))
    full_coef[keep] = coef
    return full_coef


def _phase_correction(env: np.ndarray, denv: np.ndarray, channel_group: np.ndarray, n_groups: int) -> np.ndarray:
    """Common phase-rate error (G, J) in rad/frame from the envelopes' drift.

    δω = Σ k·Im(c̄_k ċ_k) / Σ k²|c_k|² over a group's channels and partials:
    the Fisher-weighted mean of θ̇_k / k.
    """
    n_k = env.shape[1]
    ks = np.arange(1, n_k + 1)[None, :, None]
    num = (ks * (env.conj() * denv).imag).sum(axis=1)
    den = (ks**2 * np.abs(env) ** 2).sum(axis=1)
    g_num = np.zeros((n_groups, env.shape[-1]))
    g_den = np.zeros((n_groups, env.shape[-1]))
    np.add.at(g_num, channel_group, num)
    np.add.at(g_den, channel_group, den)
    floor = 1e-6 * g_den.max(axis=-1, keepdims=True) + 1e-300
    return g_num / np.maximum(g_den, floor)


# --------------------------------------------------------------------------
