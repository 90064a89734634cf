"""Harmonic retiming by the paper's eq. (3), open and looped.

g(t) = Σ_k a_k(αt) cos(φ_k(αt)/α), α = N / n_out, applied to a
decomposition with one shared fundamental (group "all"). The entry point
is :func:`motioncore.harmonics.retime_harmonic`; the choices made here and
their measurements are in docs/notes/harmonics.md ("Harmonic retiming").
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

from .harmonic_model import _NYQUIST_GUARD, HarmonicDecomposition, _cumtrapz, _interp_frames, partial_sum

def _lag_correlation(x: np.ndarray, lag: int) -> float:
    """Mean over the rows of x (R, N) of the correlation of x(t) with x(t + lag)."""
    a, b = x[:, :-lag], x[:, lag:]
    a = a - a.mean(axis=-1, keepdims=True)
    b = b - b.mean(axis=-1, keepdims=True)
    den = np.sqrt(np.einsum("rn,rn->r", a, a) * np.einsum("rn,rn->r", b, b))
    ok = den > 0
    return float(np.mean(np.einsum("rn,rn->r", a, b)[ok] / den[ok])) if ok.any() else 0.0


def _stride_or_step(x: np.ndarray, period_frames: float) -> float:
    """``period_frames`` or twice it, whichever the clip repeats at (frames).

    A cycle detector may return a step of a run for its stride (the two steps
    look alike); with that f0 the harmonic model cannot hold what differs
    between left and right steps, which then goes to the texture and is
    shuffled cycle by cycle. The windows (six periods, half overlapping) test
    the correlation at one and two periods; two wins only when the clip
    repeats clearly better (by 0.25) at two than at one, and either well at
    two (> 0.5) or not at all at one (< 0: anticorrelated, no period).
    Conservative: on the corpus it changes the two xia runs (−0.4 and −0.2
    at one period, +0.5 and +0.7 at two) and no walk (CMU 0.70 / 0.57).
    """
    n = x.shape[1]
    p = float(period_frames)
    if 2 * p > 0.8 * n:
        return p
    rows = np.ptp(x, axis=-1) > 1e-9
    if not rows.any():
        return p
    xs = x[rows]
    win = int(min(n, 6 * p))
    lag1, lag2 = int(round(p)), int(round(2 * p))
    c1 = c2 = 0.0
    count = 0
    # at most 8 windows, evenly spread: enough for a verdict on a long clip
    starts = np.unique(np.linspace(0, n - win, min(8, max(1, (n - win) // max(1, win // 2) + 1))).astype(int))
    for s in starts:
        seg = xs[:, s : s + win]
        if seg.shape[1] < lag2 + 8:
            continue
        c1 += _lag_correlation(seg, lag1)
        c2 += _lag_correlation(seg, lag2)
        count += 1
    if count == 0:
        return p
    c1, c2 = c1 / count, c2 / count
    return 2 * p if (c2 > c1 + 0.25 and (c2 > 0.5 or c1 < 0.0)) else p


def _held_model(d: HarmonicDecomposition, x: np.ndarray, fps: float):
    """The model eq. (3) retimes, from a decomposition of x (C, N).

    Returns (omega, phi_eff, envelopes, residual): omega (N,) the effective
    fundamental's rate in rad/frame, Φ_eff' = Φ' + the envelopes' common
    phase drift; phi_eff (N,) its phase, Φ_eff(0) = 0; envelopes(pos) →
    (a_k, θ̃_k), each (C, K, len(pos)), the amplitudes and the phases relative
    to k·Φ_eff at fractional frames pos, held at the edge of the well-centred
    span outside it (the one-sided end fits are extrapolations); and the
    residual (C, N) against exactly that model, x − trend − Σ a_k cos(kΦ_eff + θ̃_k).
    """
    n = x.shape[1]
    frames = np.arange(n, dtype=np.float64)
    grid = d._grid.astype(np.float64)
    ks = np.arange(1, d.n_partials + 1)[None, :, None]
    amp_g, theta_g = d._amp_grid, d._theta_grid
    cubic = grid.size >= 4
    theta_spline = CubicSpline(grid, theta_g, axis=-1) if cubic else None
    amp_spline = CubicSpline(grid, amp_g, axis=-1) if cubic else None
    span_lo, span_hi = (float(v) for v in d._span_frames[0])
    span_hi = min(span_hi, n - 1.0)
    if span_hi < span_lo:
        span_lo = span_hi = 0.5 * (span_lo + span_hi)

    # The common phase drift (rad/frame) of the envelopes, each channel
    # weighted by its own harmonic energy (positions in cm and angles in
    # degrees count alike): δω = Σ k·a_k²·θ_k' / Σ k²·a_k².
    dtheta = theta_spline(grid, 1) if cubic else np.gradient(theta_g, grid, axis=-1)
    weight = amp_g**2
    norm = weight.sum(axis=1).mean(axis=-1)
    weight = weight / np.where(norm > 0, norm, 1.0)[:, None, None]
    drift_rate = (weight * ks * dtheta).sum(axis=(0, 1)) / np.maximum((weight * ks**2).sum(axis=(0, 1)), 1e-300)
    held = np.clip(frames, span_lo, span_hi)
    omega = 2 * math.pi * d.fundamental_hz[0] / fps + np.interp(held, grid, drift_rate)  # rad/frame
    phi_eff = _cumtrapz(omega[None, :])[0]  # Φ_eff(0) = 0
    phi_minus_eff = d.fundamental_phase[0] - phi_eff

    def envelopes(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # a_k and θ̃_k = θ_k + k·(Φ − Φ_eff) at frames pos, held outside the span
        p = np.clip(pos, span_lo, span_hi)
        if cubic:
            amp, theta = amp_spline(p), theta_spline(p)
        else:
            amp, theta = _interp_frames(grid, amp_g, p), _interp_frames(grid, theta_g, p)
        np.maximum(amp, 0.0, out=amp)
        amp *= ks * np.interp(p, frames, d.fundamental_hz[0])[None, None, :] < _NYQUIST_GUARD * 0.5 * fps
        theta += ks * np.interp(p, frames, phi_minus_eff)[None, None, :]
        return amp, theta

    amp_in, rel_in = envelopes(frames)
    rel_in += ks * phi_eff[None, None, :]
    residual = x - d.trend - partial_sum(amp_in, rel_in)
    return omega, phi_eff, envelopes, residual


def _output_clock(omega: np.ndarray, n_out: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (3)'s clock for ``n_out`` output frames of an input whose fundamental
    is ``omega`` [shape=(N,)] (rad per frame).

    Returns the output frames ``j``, the input instant ``u = j·α`` each plays
    (``α = N / n_out``), the fundamental there, and the output phase ``ψ``:
    that frequency integrated per *output* frame (trapezoids, ``ψ(0) = 0``),
    so the cycles keep the input's length in frames.
    """
    n = omega.size
    j = np.arange(n_out, dtype=np.float64)
    u = j * (n / n_out)
    om_u = np.interp(u, np.arange(n, dtype=np.float64), omega)
    psi = np.zeros(n_out)
    psi[1:] = np.cumsum(0.5 * (om_u[1:] + om_u[:-1]))
    return j, u, om_u, psi


def _retime_open(d: HarmonicDecomposition, x: np.ndarray, fps: float, n_out: int, *,
                 carry_drift: bool = True) -> np.ndarray:
    """Eq. (3), not looped: see :func:`retime_harmonic`. x (C, N) → (C, n_out)."""
    ks = np.arange(1, d.n_partials + 1)[None, :, None]
    omega, phi_eff, envelopes, residual = _held_model(d, x, fps)
    j, u, om_u, psi = _output_clock(omega, n_out)
    amp_u, rel_u = envelopes(u)
    rel_u += ks * psi[None, None, :]
    out = partial_sum(amp_u, rel_u)

    trend = d.trend
    velocity = _steady_velocity(d, x) if carry_drift else np.zeros(x.shape[0])
    trend_out = _at_frames(trend, u) + velocity[:, None] * (j - u)[None, :]
    period = float(2 * math.pi / np.median(omega))
    texture, own, own_weight, own_at = _texture_by_cycles(residual, x, phi_eff, psi, u, period)
    out += trend_out
    out += texture
    # The ends: the input's own frames, carried along a steady drift from
    # where they were (frame own_at) to where they are shown (frame j).
    own += velocity[:, None] * (j - own_at)[None, :]
    out += own_weight[None, :] * (own - out)
    return out


def _steady_velocity(d: HarmonicDecomposition, x: np.ndarray) -> np.ndarray:
    """(C,) units/frame of a steady drift that dominates its channel, else 0
    (x (C, N): the decomposed data).

    Steady: the trend within 10 % (of its variance) of a straight line, and
    drifting more than twice the oscillation's range (travel, a turn); a joint
    angle's slow posture change is bounded and must not be carried on.
    """
    trend = d.trend
    n = trend.shape[1]
    grid = np.arange(n, dtype=np.float64)
    if n <= 2:
        return np.zeros(trend.shape[0])
    slope, icpt = np.polyfit(grid, trend.T, 1)
    line = icpt[:, None] + slope[:, None] * grid[None, :]
    var_t = trend.var(axis=-1)
    steady = (1.0 - (trend - line).var(axis=-1) / np.where(var_t > 0, var_t, 1.0) >= 0.9) & (var_t > 0)
    # the partials' sum is x − trend − residual by the residual's definition
    swing = np.ptp(x - trend - d.residual, axis=-1)
    steady &= np.abs(slope) * (n - 1) > 2.0 * swing
    return np.where(steady, (trend[:, -1] - trend[:, 0]) / max(n - 1, 1), 0.0)


def _at_frames(arr: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """arr (C, N) linearly interpolated at fractional frames pos (clipped to the clip)."""
    n = arr.shape[-1]
    inside = np.clip(pos, 0, n - 1)
    i0 = np.minimum(np.floor(inside).astype(np.int64), n - 2)
    fr = inside - i0
    return arr[:, i0] * (1 - fr) + arr[:, i0 + 1] * fr


def _texture_by_cycles(
    residual: np.ndarray, x: np.ndarray, phase: np.ndarray, psi: np.ndarray, u: np.ndarray, period: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Texture (C, n_out) from the residual by whole cycles; the input's own
    frames (C, n_out) at the same instants; where to use those instead
    (n_out,), 0..1; and the weighted input frame they come from (n_out,).

    Output frame j (phase ψ(j), input instant u(j)) reads the input at the
    frames s_m with Φ(s_m) = ψ(j) − 2πm (one "track" per cycle offset m): the
    two around u, one cycle apart, weighted linearly by where u lies between
    them, so (1 − g)·s_a + g·s_b ≈ u and model + texture stays in the input's
    range. A missing frame (before 0, after the last) gives its weight to its
    partner and the output to the input's own frames; weights and that switch
    are smoothed over a quarter cycle of output; at j = 0 the output is the
    first pose. Why linear, and the alternatives measured:
    docs/notes/harmonics.md, "The texture by cycles".
    """
    n = residual.shape[-1]
    n_out = u.size
    frames = np.arange(n, dtype=np.float64)
    two_pi = 2 * math.pi
    lag = (psi - np.interp(u, frames, phase)) / two_pi  # output ahead of the input, in cycles
    m_ahead = np.floor(lag)
    g = lag - m_ahead
    m_lo, m_hi = int(m_ahead.min()), int(m_ahead.max()) + 1
    tracks = np.arange(m_lo, m_hi + 1)
    n_tr = tracks.size
    # natural weights, track by track
    weight = np.zeros((n_tr, n_out))
    cols = np.arange(n_out)
    ia = (m_ahead - m_lo).astype(np.int64)
    weight[ia, cols] = 1.0 - g
    weight[ia + 1, cols] += g
    natural = weight.copy()
    target = psi[None, :] - two_pi * tracks[:, None].astype(np.float64)
    valid = (target >= phase[0]) & (target <= phase[-1])
    # the smoothing's reach, in output frames: a quarter cycle in all
    step = float(np.median(np.diff(psi))) if n_out > 1 else two_pi / max(period, 1.0)
    half = max(1, int(round(0.125 * two_pi / max(step, 1e-12))))
    if half * 2 + 1 > n_out:
        half = max(0, (n_out - 1) // 2)
    if half > 0:
        # a track counts as valid at j only if it is valid over [j − half, j + half]
        bad = (~valid).astype(np.float64)
        padded = np.pad(bad, ((0, 0), (half, half)), mode="edge")
        c = np.concatenate([np.zeros((n_tr, 1)), np.cumsum(padded, axis=1)], axis=1)
        valid = (c[:, 2 * half + 1 :] - c[:, : n_out]) < 0.5
    # a missing frame's weight goes to its partner (or, if both are missing,
    # to the nearest track that exists)
    _reassign_missing(weight, valid, ia, cols)
    forced = np.abs(weight - natural).sum(axis=0) > 1e-12
    own_weight = forced.astype(np.float64)
    if half > 0:
        # Two running means, each of half-width min(half/2, j): the width
        # shrinks to 0 at frame 0, so frame 0 keeps its own weights (the
        # first pose, exactly) and nothing is read from before it.
        reach = np.minimum(max(1, half // 2), cols)
        for _ in range(2):
            weight = _running_mean(weight, reach)
            own_weight = _running_mean(own_weight[None, :], reach)[0]
        np.clip(own_weight, 0.0, 1.0, out=own_weight)
    texture, own, own_at = _read_tracks(residual, x, phase, target, weight)
    return texture, own, own_weight, own_at


def _reassign_missing(weight: np.ndarray, valid: np.ndarray, ia: np.ndarray, cols: np.ndarray) -> None:
    """In place: the weight (n_tracks, n_out) of a track with no frame at j
    (``valid`` False) goes to its partner ia/ia + 1, or, if both are missing,
    all of j's weight to the nearest valid track."""
    n_tr = weight.shape[0]
    lost_a = ~valid[ia, cols]
    lost_b = ~valid[ia + 1, cols]
    move = lost_a & ~lost_b
    weight[ia[move] + 1, cols[move]] += weight[ia[move], cols[move]]
    weight[ia[move], cols[move]] = 0.0
    move = lost_b & ~lost_a
    weight[ia[move], cols[move]] += weight[ia[move] + 1, cols[move]]
    weight[ia[move] + 1, cols[move]] = 0.0
    both = np.nonzero(lost_a & lost_b)[0]
    if both.size:
        weight[:, both] = 0.0
        anyv = valid[:, both]
        # nearest valid track to the pair, else the pair's ahead track
        dist = np.abs(np.arange(n_tr)[:, None] - ia[both][None, :]) + np.where(anyv, 0, 10 * n_tr)
        weight[np.argmin(dist, axis=0), both] = 1.0


def _read_tracks(
    residual: np.ndarray, x: np.ndarray, phase: np.ndarray, target: np.ndarray, weight: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The residual and the input (C, n_out) read on each track at the frames
    whose phase is ``target`` (n_tracks, n_out), mixed by ``weight``; and the
    weighted input frame read (n_out,)."""
    n = residual.shape[-1]
    n_out = target.shape[1]
    frames = np.arange(n, dtype=np.float64)
    n_tr = target.shape[0]
    texture = np.zeros((residual.shape[0], n_out))
    own = np.zeros_like(texture)
    own_at = np.zeros(n_out)
    for t in range(n_tr):
        on = np.nonzero(weight[t] > 1e-12)[0]
        if on.size == 0:
            continue
        s = np.interp(np.clip(target[t, on], phase[0], phase[-1]), phase, frames)
        w = weight[t, on]
        i0 = np.minimum(np.floor(s).astype(np.int64), n - 2)
        fr = s - i0
        texture[:, on] += w * (residual[:, i0] * (1 - fr) + residual[:, i0 + 1] * fr)
        own[:, on] += w * (x[:, i0] * (1 - fr) + x[:, i0 + 1] * fr)
        own_at[on] += w * s
    return texture, own, own_at


def _running_mean(a: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Mean of a (R, N) over frames [j − reach_j, j + reach_j], clipped to the array."""
    n = a.shape[-1]
    c = np.concatenate([np.zeros(a.shape[:-1] + (1,)), np.cumsum(a, axis=-1)], axis=-1)
    j = np.arange(n)
    lo = np.maximum(j - reach, 0)
    hi = np.minimum(j + reach, n - 1)
    return (c[..., hi + 1] - c[..., lo]) / (hi - lo + 1)


def _retime_loop(d: HarmonicDecomposition, x: np.ndarray, fps: float, n_out: int, *,
                 carry_drift: bool = True) -> np.ndarray:
    """Eq. (3) as a seamless loop (see :func:`retime_harmonic`). x (C, N) → (C, n_out).

    The same model as the open retime (:func:`_held_model`: the common
    phase drift integrated, relative phases and amplitudes stretched and held
    outside the well-centred span), with the output phase scaled by β so the
    frame after the last has a whole number of cycles, and the envelopes
    brought back over the last two cycles so that frame meets frame 0
    (relative phases by the shortest way round, so a drift of whole turns is
    not undone). Frame 0 is the model's frame 0 plus the residual's: the
    first pose.
    """
    n = x.shape[1]
    frames = np.arange(n, dtype=np.float64)
    ks = np.arange(1, d.n_partials + 1)[None, :, None]
    omega, phi_eff, envelopes, residual = _held_model(d, x, fps)
    j, u, om_u, psi = _output_clock(omega, n_out)
    advance = psi[-1] + om_u[-1]  # the phase of the frame after the last
    cycles = max(1, int(round(advance / (2 * math.pi))))
    psi *= 2 * math.pi * cycles / advance if advance > 0 else 1.0
    amp_u, rel_u = envelopes(u)
    amp_end, rel_end = envelopes(np.array([float(n)]))
    # Closed over the loop's last two cycles (a raised cosine), not ramped
    # across all of it: the held envelopes at the two ends differ by what
    # they change over a period, and a ramp over the whole loop would carry
    # half of that into every cycle (+17 % std on a ±20 % swell).
    width = min(float(n_out), 2 * 2 * math.pi / max(float(np.median(om_u)), 1e-12))
    ramp = (0.5 * (1 - np.cos(math.pi * np.clip((j - (n_out - width)) / width, 0.0, 1.0))))[None, None, :]
    amp_u += ramp * (amp_u[..., :1] - amp_end)
    np.maximum(amp_u, 0.0, out=amp_u)
    rel_u += ramp * np.angle(np.exp(1j * (rel_u[..., :1] - rel_end)))
    rel_u += ks * psi[None, None, :]
    out = partial_sum(amp_u, rel_u)
    # The trend: its drift dropped (a loop comes back), the rest stretched
    # and closed.
    trend = d.trend
    velocity = _steady_velocity(d, x) if carry_drift else np.zeros(x.shape[0])
    deviation = trend - trend[:, :1] - velocity[:, None] * frames[None, :]
    # Closed by c(s) = −D·s·(3s − 2), s = j / n_out: c(0) = 0 (the first
    # pose), c(1) = −D (the frame after the last meets the first) and c has
    # zero mean, so the loop keeps the stretched trend's mean. A plain ramp
    # −D·s moved the mean by −D/2: a rate (the root's turning, pose_signals)
    # then turned the loop's heading off its input's range, up to 16 % of it
    # on the walker of bench/loop_synthetic.py.
    s = (j / n_out)[None, :]
    out += trend[:, :1] + _at_frames(deviation, u) - s * (3.0 * s - 2.0) * deviation[:, -1:]
    period = float(2 * math.pi / np.median(omega))
    # The texture by whole cycles, as in the open retime, of the
    # decomposition's residual (the held model's also holds what the held
    # envelopes miss near the ends, at the partials' own frequencies, which
    # the loop's closed envelopes do not). Played cycles of real texture stay
    # in the input's range; a resynthesis from the residual's spectrum with
    # random phases (what this did before) left it by up to 5 % of a noisy
    # channel's range (bench/loop_synthetic.py). Frame 0 and the frame after
    # the last are pinned to the held model's residual, so frame 0 is the
    # input's and the loop closes.
    # One frame more than the loop: the texture the frame after the last
    # would show (the end's offset to the first frame).
    after = _texture_by_cycles(d.residual, x, phi_eff, np.append(psi, 2 * math.pi * cycles),
                               np.append(u, float(n)), period)[0]
    out += _pin_ends(after, residual[:, :1], period)
    return out


def _pin_ends(texture: np.ndarray, first: np.ndarray, period: float) -> np.ndarray:
    """A loop's texture (C, n_out) from ``texture`` (C, n_out + 1; its last
    frame is the frame after the loop's last): frame 0 and that frame both
    moved to ``first`` (C, 1), each by a raised-cosine blend a quarter period
    wide with zero slope at the seam, so the loop closes on ``first``."""
    n_out = texture.shape[-1] - 1
    width = max(2, int(round(period / 4)))
    j = np.arange(n_out)
    back = n_out - j
    start = np.where(j < width, 0.5 * (1 + np.cos(math.pi * j / width)), 0.0)
    end = np.where(back < width, 0.5 * (1 + np.cos(math.pi * back / width)), 0.0)
    return (texture[:, :n_out] + (first - texture[:, :1]) * start[None, :]
            + (first - texture[:, n_out:]) * end[None, :])
