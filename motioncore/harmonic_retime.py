"""Harmonic retiming by the paper's eq. (3), open and looped.

g(t) = Σ_k a_k(αt) cos(φ_k(αt)/α), α = N / n_out, applied to a
decomposition with one shared fundamental (group "all"): the output phase
integrates the input's instantaneous frequency at αt, and every part of the
model is read at the input instants in phase with it around αt (the
"tracks"), so each output pose is a mix of input poses. The entry point
is :func:`motioncore.harmonics.retime_harmonic`; the choices made here and
their measurements are in docs/notes/harmonics.md ("Harmonic retiming").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import ndimage
from scipy.interpolate import CubicSpline, PchipInterpolator

from .harmonic_model import HarmonicDecomposition, _cumtrapz

#: Input frames a loop may play, each section (first, last) (:func:`_loop_span`).
Sections = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class HarmonicLayout:
    """What a harmonic retime played (``retime_harmonic(..., return_layout=True)``).

    ``first``: the input frame the output's frame 0 shows (0 for an open retime
    of the whole clip); ``span``: the input frames [a, b) read as a circle, of
    ``span_cycles`` whole fundamental cycles (None: the clip itself, open);
    ``loop_cycles``: the whole fundamental cycles the loop holds (None: open).
    """

    first: int = 0
    span: tuple[int, int] | None = None
    span_cycles: int | None = None
    loop_cycles: int | None = None

    def pace(self, n_out: int) -> float:
        """How much faster than the input the loop steps through its cycles
        (its cycles' length in the span over theirs in the output), 1.0 open:
        the factor a loop's per-frame root rates take to keep the travel and
        turn per cycle."""
        if self.span is None or not self.span_cycles or not self.loop_cycles:
            return 1.0
        return (self.span[1] - self.span[0]) * self.loop_cycles / (self.span_cycles * n_out)

@dataclass(frozen=True, eq=False)
class HarmonicClock:
    """What a harmonic retime of one clip reads whatever the output's length
    (:func:`motioncore.harmonics.harmonic_clock`; a warm plan keeps it).

    ``phase`` [shape=(N,)]: the fundamental phase Φ_eff in radians, Φ_eff(0) = 0,
    increasing; ``velocity`` [shape=(C,)]: a steady drift carried on, units per
    frame (None: none is); ``repeat_frames``: the phrase the clip repeats
    (:func:`motioncore.phrase.repeat_lag`), or None."""

    phase: np.ndarray
    velocity: np.ndarray | None
    repeat_frames: int | None


def retime_on_clock(x: np.ndarray, clock: HarmonicClock, n_out: int, *, loop: bool = False,
                    start: Callable[[np.ndarray, int], int] | None = None, rates: np.ndarray | None = None,
                    loop_cycles: int | None = None, sections: Sections | None = None,
                    read: np.ndarray | None = None) -> tuple[np.ndarray, HarmonicLayout]:
    """Eq. (3) on x [shape=(C, N)] with its :class:`HarmonicClock`: the output
    [shape=(C, n_out)] and what it played (:func:`motioncore.harmonics.retime_harmonic`).

    ``start``: for a clip of about one cycle (under 1.25), whose open output,
    shorter or longer than the clip, is then read off its cycle as a circle
    (and one of under two cycles, compressed):
    given that read one cycle longer than the output [shape=(C, n_out + span)]
    and ``n_out``, the frame of it the output starts on (None: an output
    shorter than the clip is the open retime, a longer one starts at the span's
    first frame). ``rates``: a loop's rows left as they are where its capture
    glitches are drawn straight (:func:`_glitch_free`). ``loop_cycles``: the whole
    cycles a loop holds (None: its output's phase rounded, :func:`_loop_plan`);
    ``sections``: the input frames a loop may play (:func:`_loop_span`; None:
    all); ``read``: a loop's :func:`loop_read` of x, when it is kept."""
    n, phase = x.shape[1], clock.phase
    cycles = (phase[-1] - phase[0]) / (2 * math.pi)
    if loop or (cycles < 1.25 and (n_out > n or start is not None)) or (
            start is not None and n_out < n and cycles < 2.0):
        # A clip of about one cycle (under 1.25): an open output longer than it
        # repeats that cycle, read as a circle (tracks a cycle apart would have
        # one frame in common: Bandai run x2 accel p90 3.4 -> 1.7). Compressed,
        # a clip of under two cycles too (``start``): tracks a cycle apart
        # share under one cycle, and the Xia angry run's (1.3 strides) x0.5
        # switched between them (foot slide 10.6; 0.23 read off its circle)
        return _retime_loop(x, phase, n_out, velocity=clock.velocity,
                            repeat_frames=clock.repeat_frames, closed=loop, start=start, rates=rates,
                            cycles=loop_cycles, sections=sections, read=read)
    return (_retime_open(x, phase, n_out, velocity=clock.velocity, repeat_frames=clock.repeat_frames),
            HarmonicLayout())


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


def _effective_phase(d: HarmonicDecomposition, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (3)'s phase clock, from a decomposition with one shared fundamental.

    Returns (omega, phi_eff), each (N,): the effective fundamental's rate in
    rad/frame, Φ_eff' = Φ' + the envelopes' common phase drift, and its phase,
    Φ_eff(0) = 0. The drift is the Fisher-weighted mean of θ_k'/k over channels
    and partials, each channel weighted by its own harmonic energy (positions
    in cm and angles in degrees count alike): δω = Σ k·a_k²·θ_k' / Σ k²·a_k²;
    outside the well-centred span (the one-sided end fits are extrapolations)
    the rate is held at the span's edge.
    """
    n = d.residual.shape[1]
    frames = np.arange(n, dtype=np.float64)
    grid = d._grid.astype(np.float64)
    ks = np.arange(1, d.n_partials + 1)[None, :, None]
    amp_g, theta_g = d._amp_grid, d._theta_grid
    if grid.size >= 4:
        dtheta = CubicSpline(grid, theta_g, axis=-1)(grid, 1)
    else:
        dtheta = np.gradient(theta_g, grid, axis=-1) if grid.size > 1 else np.zeros_like(theta_g)
    span_lo, span_hi = (float(v) for v in d._span_frames[0])
    span_hi = min(span_hi, n - 1.0)
    if span_hi < span_lo:
        span_lo = span_hi = 0.5 * (span_lo + span_hi)
    weight = amp_g**2
    norm = weight.sum(axis=1).mean(axis=-1)
    weight = weight / np.where(norm > 0, norm, 1.0)[:, None, None]
    drift_rate = (weight * ks * dtheta).sum(axis=(0, 1)) / np.maximum((weight * ks**2).sum(axis=(0, 1)), 1e-300)
    held = np.clip(frames, span_lo, span_hi)
    f0 = d.fundamental_hz[0]
    if span_hi - span_lo >= fps / max(float(np.median(f0)), 1e-12):
        # the ridge's one-sided ends drift too (a pure 40-frame sine: 0.990 of
        # its rate); a span under one cycle (a clip of 1-2 strides) has no
        # better rate to hold
        f0 = np.interp(held, frames, f0)
    omega = 2 * math.pi * f0 / fps + np.interp(held, grid, drift_rate)  # rad/frame
    return omega, _cumtrapz(omega[None, :])[0]


def _retime_open(x: np.ndarray, phase: np.ndarray, n_out: int, *,
                 velocity: np.ndarray | None = None, repeat_frames: int | None = None) -> np.ndarray:
    """Eq. (3), not looped: see :func:`retime_harmonic`. x (C, N) → (C, n_out);
    ``phase`` (N,) the fundamental phase Φ_eff (Φ_eff(0) = 0, increasing);
    ``velocity`` (C,) a steady drift (units/frame) carried on, or None.

    Output frame j shows the decomposition read at the input instants s_m
    whose phase is the output's, Φ_eff(s_m) = ψ(j) − 2π·m (the "tracks" of
    :func:`_track_weights`), the two around u = α·j mixed linearly: every
    part of the model (trend, each partial's complex envelope c_k, texture)
    read at the same instants. Because Φ_eff(s_m) ≡ ψ(j), partial k there is
    Re(c_k(s_m)·e^{ikψ(j)}), and trend + partials + texture at s_m is the
    input frame x(s_m): the mix is Σ_m w_m·x(s_m), computed as that.
    """
    phase, per_track = _phrase_phase(phase, repeat_frames)
    j, u, om_u, psi = _output_clock(np.gradient(phase), n_out)
    weight, target = _track_weights(phase, psi, u, per_track)
    out, at = _read_tracks(x, phase, target, weight)
    if velocity is not None:
        # a steady drift continues from where each frame was (at) to where it is shown (j)
        out += velocity[:, None] * (j - at)[None, :]
    return out


#: Where :func:`retime_on_cycles` joins two input cycles, the tracks' weights
#: are smoothed over this share of a cycle each way (eq. (3)'s own: 0.125). A
#: cycle repeated ends on a pose its start does not begin from: PFNN Flat04
#: ×2 / ×3.3 jump p90 1.56 / 1.56 at 0.125, 1.00 / 1.08 at 0.25 (0.5: novelty
#: p99 1.04 → 1.21 at ×2).
JOIN_FADE = 0.25


def cycle_starts(clock: HarmonicClock) -> np.ndarray:
    """The input instants (fractional frames) where the clock's whole cycles
    start, Φ_eff = 2π·M·c for c = 0 … C [shape=(C + 1,)], C the whole cycles the
    clip holds (cycle c lasts from ``starts[c]`` to ``starts[c + 1]``); a clip
    that repeats a phrase of M strides (:func:`phrase_cycles`) has whole
    phrases for cycles, on the phrase's phase (:func:`_phrase_phase`)."""
    phase, per_track = _phrase_phase(clock.phase, clock.repeat_frames)
    unit = 2 * math.pi * per_track
    whole = int((phase[-1] - phase[0]) // unit)
    return np.interp(phase[0] + unit * np.arange(whole + 1), phase, np.arange(phase.size, dtype=np.float64))


def whole_cycles(clock: HarmonicClock) -> int:
    """The whole cycles (units of :func:`cycle_starts`) the clip holds."""
    return cycle_starts(clock).size - 1


def phrase_cycles(clock: HarmonicClock) -> int:
    """The fundamental cycles in one of the clip's phrases (1: no phrase), the
    unit of :func:`cycle_starts`."""
    return _phrase_phase(clock.phase, clock.repeat_frames)[1]


def retime_on_cycles(x: np.ndarray, clock: HarmonicClock, source: np.ndarray, cycle_lag: np.ndarray,
                     *, rates: np.ndarray | None = None) -> np.ndarray:
    """Eq. (3) on x [shape=(C, N)] whose output frame j plays the input at
    ``source[j]`` (fractional frames, at the input's own rate within each
    cycle: a chosen sequence of whole input cycles, :func:`cycle_starts`), in
    place of u = α·j; ``cycle_lag[j]`` (integers): the output's cycle there
    less the input cycle it shows. The output phase is ψ = Φ_eff(source) +
    2π·M·cycle_lag (M: :func:`phrase_cycles`), continuous where one whole cycle follows another, and the
    tracks' weights (:func:`_track_weights`, one track at a time between
    joins) are smoothed across each join over :data:`JOIN_FADE` of a cycle
    each way. Returns the output [shape=(C, n_out)]. (An output frame j read
    around α·j shows every stretch of the input in turn: compressed ×0.5, an
    output second held two input seconds of PFNN Flat04's zig-zag, whose
    left and right turns cancelled in the turn rate: 0.78.) The input's capture
    glitches are read drawn straight (:func:`_glitch_free`; ``rates``: rows
    left as they are)."""
    phase, per_track = _phrase_phase(clock.phase, clock.repeat_frames)
    lag = np.asarray(cycle_lag, dtype=np.float64)
    psi = np.interp(source, np.arange(phase.size, dtype=np.float64), phase) + 2 * math.pi * per_track * lag
    weight, target = _track_weights(phase, psi, source, per_track, lag=lag, fade=JOIN_FADE)
    out, at = _read_tracks(_glitch_free(x, clock.phase, rates), phase, target, weight)
    if clock.velocity is not None:
        out += clock.velocity[:, None] * (np.arange(source.size) - at)[None, :]
    return out


#: A frame's step (every row over its spread, taken together) this many times
#: the median step of the cycle around it is a capture glitch's
#: (:func:`_glitch_free`); PFNN Flat09's walk steps 30–45 times its own median
#: at frames 1504 and 1599, where its run's largest ordinary steps are 3 times.
GLITCH_STEP = 8.0
#: ... two such steps at most this many frames apart, whatever their
#: directions, are one glitch (:func:`_glitch_free` draws the frames between
#: straight); a lasting step is spread over twice this many steps.
GLITCH_FRAMES = 3
#: ... or at most this many, where the frame after the second step is within
#: :data:`GLITCH_BACK` times the farthest the pose went from the frame before
#: the first (:func:`_glitch_back`: a step off and back): PFNN Flat09's upper
#: body turns 13° in two frames at 1623–1624 and back at 1630–1631 (spine,
#: lower back and shoulders; steps 11–17 times the local median), no move a
#: spine makes in 1/60 s and back in 1/15 s.
GLITCH_BACK_FRAMES = 8
GLITCH_BACK = 0.5


def _glitch_free(x: np.ndarray, phase: np.ndarray, rates: np.ndarray | None = None) -> np.ndarray:
    """x [shape=(C, N)] with its capture glitches drawn straight.

    A glitch-sized step is one over :data:`GLITCH_STEP` times the median
    step of the cycle around it (steps of every row over its spread, taken
    together; the cycle: the clock ``phase``'s median one). Taken in order,
    from glitch-sized step t0 (frame t0 → t0 + 1):

    - paired with a later one t1 (:func:`_glitch_back`'s: the first within
      :data:`GLITCH_BACK_FRAMES` after which the pose is back, within
      :data:`GLITCH_BACK`, near frame t0), else with the next one when it is
      at most :data:`GLITCH_FRAMES` later, whatever the two steps' directions:
      frames t0 + 1 … t1 become the line from frame t0 to frame t1 + 1 (the
      pose either side kept), and the steps between are not looked at again;
    - unpaired (a step that does not come back: motion, kept), its excess
      over the steps either side is spread over the 2·:data:`GLITCH_FRAMES`
      steps around it (:func:`_ramped_step`; not for the clip's first or
      last step).

    x itself when nothing changes. A whole cycle read on one track shows such
    a frame as the input does; mixed across a join it steps the input's step
    plus the fade's (Flat09 ×3.3 jump p90 1.63: the join of its walk cycle
    ending on frame 1599's glitch), and a loop whose median step is a slow
    walk's read it as a seam 1.6 times the input's sharpest.
    ``rates``: rows (indices) left as they are and not read, the root's rates:
    the yardstick's speed counts a glitch's travel out and back (PFNN
    NewCaptures10 ×3.3 root speed 0.981 → 0.969 with them drawn straight)."""
    n = x.shape[1]
    spread = x.std(axis=1)
    rows = spread > 1e-9
    if rates is not None:
        rows[np.asarray(rates, dtype=np.intp)] = False
    if n < 4 or not rows.any():
        return x
    step = np.sqrt(np.square(np.diff(x[rows] / spread[rows, None], axis=1)).sum(axis=0))
    cycle = 2 * math.pi / max(float(np.median(np.gradient(phase))), 1e-12)
    size = int(min(n - 1, max(3, round(cycle)))) | 1
    local = ndimage.median_filter(step, size=size, mode="nearest")
    jumps = np.nonzero(step > GLITCH_STEP * np.maximum(local, 1e-12))[0]  # step t: frame t → t + 1
    z = x[rows] / spread[rows, None]
    out, i = None, 0
    while i < jumps.size:
        t0 = int(jumps[i])
        k = _glitch_back(z, jumps, i) if i + 1 < jumps.size else None
        if k is None and (i + 1 >= jumps.size or int(jumps[i + 1]) - t0 > GLITCH_FRAMES):
            if 0 < t0 < n - 2:  # a lasting step: kept, over 2·GLITCH_FRAMES frames
                out = x.copy() if out is None else out
                out[rows] += _ramped_step(out[rows], t0)
            i += 1
            continue
        k = i + 1 if k is None else k
        t1 = int(jumps[k])
        out = x.copy() if out is None else out
        g = np.arange(1, t1 - t0 + 1) / (t1 - t0 + 1)
        out[rows, t0 + 1 : t1 + 1] = x[rows][:, [t0]] * (1 - g) + x[rows][:, [t1 + 1]] * g
        i = k + 1
    return x if out is None else out


def _ramped_step(x: np.ndarray, t: int) -> np.ndarray:
    """What is added to x (R, N) so that the excess of its step t (frame t →
    t + 1) over the mean of the steps either side is spread evenly over the
    2·:data:`GLITCH_FRAMES` steps t − GLITCH_FRAMES + 1 … t + GLITCH_FRAMES
    (step t keeps 1/(2·GLITCH_FRAMES) of it). Frames up to t − GLITCH_FRAMES + 1
    and from t + GLITCH_FRAMES + 1 are x's; where the ramp runs past an end
    of the clip it is cut there, and that end's frames move too. (A lasting
    capture step, which a loop that steps slower than the clip reads against
    its own pace: PFNN Flat09 ×0.5, its walk's steps at 1504, 1733 and
    1770–1780, jump p90 1.32.)"""
    n, h = x.shape[1], GLITCH_FRAMES
    excess = (x[:, t + 1] - x[:, t]) - 0.5 * ((x[:, t] - x[:, t - 1]) + (x[:, t + 2] - x[:, t + 1]))
    f = np.arange(n)
    ramp = np.clip((f - (t - h + 1)) / (2 * h), 0.0, 1.0) - (f > t)
    return np.outer(excess, ramp)


def _glitch_back(z: np.ndarray, jumps: np.ndarray, i: int) -> int | None:
    """The index k (into ``jumps``, glitch-sized steps of the rows z (R, N))
    of the first later step t1 = ``jumps[k]`` at most :data:`GLITCH_BACK_FRAMES`
    after t0 = ``jumps[i]`` whose next frame t1 + 1 is within :data:`GLITCH_BACK`
    times the farthest frames t0 + 1 … t1 go from frame t0 (distances over
    all rows of z) of frame t0: a step off and back; or None."""
    t0 = int(jumps[i])
    for k in range(i + 1, jumps.size):
        t1 = int(jumps[k])
        if t1 - t0 > GLITCH_BACK_FRAMES:
            break
        away = np.sqrt(np.square(z[:, t0 + 1 : t1 + 1] - z[:, [t0]]).sum(axis=0)).max()
        if np.sqrt(np.square(z[:, t1 + 1] - z[:, t0]).sum()) <= GLITCH_BACK * away:
            return k
    return None


def phase_from_marks(marks: np.ndarray, n_frames: int) -> np.ndarray:
    """The fundamental phase (n_frames,), radians, Φ(0) = 0, of a clip whose
    cycles start at ``marks`` (fractional frames, increasing, at least 3):
    2π from one mark to the next, a monotone cubic (PCHIP) between them, and
    beyond the first and last the rate of the nearest interval."""
    marks = np.asarray(marks, dtype=np.float64)
    frames = np.arange(n_frames, dtype=np.float64)
    phase = PchipInterpolator(marks, 2 * math.pi * np.arange(marks.size))(np.clip(frames, marks[0], marks[-1]))
    phase += np.minimum(frames - marks[0], 0.0) * (2 * math.pi / (marks[1] - marks[0]))
    phase += np.maximum(frames - marks[-1], 0.0) * (2 * math.pi / (marks[-1] - marks[-2]))
    return phase - phase[0]


def _phrase_phase(phase: np.ndarray, repeat_frames: int | None) -> tuple[np.ndarray, int]:
    """The phase (N,) made to advance exactly 2π·M over each ``repeat_frames``
    (a clip that repeats itself: an asset's phrase of M strides played twice),
    and M; (phase, 1) when there is no repeat. Tracks M cycles apart then read
    frames exactly one phrase apart, which are the same poses; tracks one
    stride apart mix two strides that bend differently (the Mixamo circle
    walk: pose novelty median 0.77 at ×2)."""
    n = phase.size
    if repeat_frames is None or not 2 <= repeat_frames <= n // 2:
        return phase, 1
    lag = int(repeat_frames)
    per_track = max(1, int(round((phase[lag:] - phase[:-lag]).mean() / (2 * math.pi))))
    if per_track < 2:
        return phase, 1
    # one phrase's phase, the mean over its copies (each less its whole phrases)
    frames = np.arange(n)
    copy, at = np.divmod(frames, lag)
    rel = phase - 2 * math.pi * per_track * copy
    whole = frames < (n // lag) * lag  # the phrases the clip holds whole
    one = np.bincount(at[whole], rel[whole], minlength=lag) / np.bincount(at[whole], minlength=lag)
    one -= one[0]
    # scaled to exactly M cycles a phrase (the phase's own drift, a few % of a
    # cycle, would otherwise come back as a jump at every phrase boundary)
    one *= 2 * math.pi * per_track / (2 * one[-1] - one[-2])
    return one[at] + 2 * math.pi * per_track * copy, per_track


def _output_clock(omega: np.ndarray, n_out: int, span: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (3)'s clock for ``n_out`` output frames of an input whose fundamental
    is ``omega`` [shape=(N,)] (rad per frame), over ``span`` input frames
    (default N).

    Returns the output frames ``j``, the input instant ``u = j·α`` each plays
    (``α = span / n_out``), the fundamental there, and the output phase ``ψ``:
    that frequency integrated per *output* frame (trapezoids, ``ψ(0) = 0``),
    so the cycles keep the input's length in frames.
    """
    n = omega.size
    j = np.arange(n_out, dtype=np.float64)
    u = j * ((n if span is None else span) / n_out)
    om_u = np.interp(u, np.arange(n, dtype=np.float64), omega)
    psi = np.zeros(n_out)
    psi[1:] = np.cumsum(0.5 * (om_u[1:] + om_u[:-1]))
    return j, u, om_u, psi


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


def _track_weights(phase: np.ndarray, psi: np.ndarray, u: np.ndarray, per_track: int = 1,
                   lag: np.ndarray | None = None, fade: float = 0.125) -> tuple[np.ndarray, np.ndarray]:
    """Which input instants output frame j shows, and how much of each:
    (weight, target), each (n_tracks, n_out), ``target`` the phase read on
    each track (an instant s with Φ(s) = target).

    Output frame j (phase ψ(j), input instant u(j)) reads the input at the
    frames s_m with Φ(s_m) = ψ(j) − 2π·M·m (one "track" per offset m; M
    cycles per track, 1 unless the clip repeats a phrase): the two around u,
    weighted linearly by where u lies between them, so (1 − g)·s_a + g·s_b ≈ u
    and the envelopes and trend there are those at u to first order (eq. (3)'s
    a_k(αt)). Within a cycle a track plays at the input's own speed (every
    partial and the texture keep their frequencies); a retime by α moves from
    track to track, repeating or skipping cycles. A track with no frame at j
    (before 0, after the last) gives its weight to its partner; weights are
    smoothed over a quarter cycle of output (``fade``: an eighth each way),
    and at j = 0 the only frame is s = 0: the first pose. ``lag`` (n_out,):
    the track of each frame, given (:func:`retime_on_cycles`) in place of
    (ψ − Φ(u)) / 2πM. Why: docs/notes/harmonics.md, "Harmonic retiming".
    """
    n = phase.size
    n_out = u.size
    unit = 2 * math.pi * per_track
    given = lag is not None
    if lag is None:
        lag = (psi - np.interp(u, np.arange(n, dtype=np.float64), phase)) / unit
    m_ahead = np.floor(lag)
    g = lag - m_ahead
    m_lo, m_hi = int(m_ahead.min()), int(m_ahead.max()) + 1
    tracks = np.arange(m_lo, m_hi + 1)
    n_tr = tracks.size
    weight = np.zeros((n_tr, n_out))
    cols = np.arange(n_out)
    ia = (m_ahead - m_lo).astype(np.int64)
    weight[ia, cols] = 1.0 - g
    weight[ia + 1, cols] += g
    target = psi[None, :] - unit * tracks[:, None].astype(np.float64)
    valid = (target >= phase[0]) & (target <= phase[-1])
    # the smoothing's reach, in output frames: a quarter cycle in all; across
    # the joins of given cycles (``lag``), a quarter of the cycle played there
    # (the clock's own rate at u), so a clip whose pace changes fades a walk's
    # long cycles as widely as a run's short ones (PFNN Flat09: one reach from
    # the median step faded its 242-frame walk cycles over 40 frames, a sixth
    # of a cycle, and ×2 read jump p90 1.80; eq. (3)'s own mix keeps the one
    # reach: the Xia angry run ×3.3 accel p90 1.68 → 2.05 with the local one)
    step = np.full(n_out, float(np.median(np.diff(psi))) if n_out > 1 else 2 * math.pi / max(n, 1))
    if given and n > 1:
        step = np.interp(u, np.arange(n, dtype=np.float64), np.gradient(phase))
    half = np.maximum(1, np.rint(fade * 2 * math.pi / np.maximum(step, 1e-12))).astype(np.int64)
    half = np.minimum(half, max(0, (n_out - 1) // 2))
    if half.max() > 0:
        # a track counts as valid at j only if it is valid over [j − half_j, j + half_j]
        c = np.concatenate([np.zeros((n_tr, 1)), np.cumsum(~valid, axis=1)], axis=1)
        valid = (c[:, np.minimum(cols + half + 1, n_out)] - c[:, np.maximum(cols - half, 0)]) < 0.5
    _reassign_missing(weight, valid, ia, cols)
    if half.max() > 0:
        # Two running means, each of half-width min(half_j/2, j): the width
        # shrinks to 0 at frame 0, so frame 0 keeps its own weights (the
        # first pose, exactly) and nothing is read from before it.
        reach = np.minimum(np.maximum(1, half // 2), cols)
        for _ in range(2):
            weight = _running_mean(weight, reach)
    return weight, target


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


def _read_tracks(x: np.ndarray, phase: np.ndarray, target: np.ndarray, weight: np.ndarray,
                 *, circular: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The frames of x (C, N) on each track at the instants whose phase is
    ``target`` (n_tracks, n_out), mixed by ``weight``; and the weighted input
    instant read (n_out,). ``circular``: x's frame after its last is its first
    and ``phase`` (N + 1,) ends one loop of whole cycles on (targets wrap)."""
    n = x.shape[-1]
    n_out = target.shape[1]
    frames = np.arange(phase.size, dtype=np.float64)
    out = np.zeros((x.shape[0], n_out))
    at = np.zeros(n_out)
    for t in range(target.shape[0]):
        on = np.nonzero(weight[t] > 1e-12)[0]
        if on.size == 0:
            continue
        want = target[t, on]
        want = np.mod(want - phase[0], phase[-1] - phase[0]) + phase[0] if circular else \
            np.clip(want, phase[0], phase[-1])
        s = np.interp(want, phase, frames)
        w = weight[t, on]
        i0 = np.minimum(np.floor(s).astype(np.int64), frames.size - 2)
        fr = s - i0
        i1 = (i0 + 1) % n if circular else i0 + 1
        out[:, on] += w * (x[:, i0 % n] * (1 - fr) + x[:, i1] * fr)
        at[on] += w * s
    return out, at


def _running_mean(a: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Mean of a (R, N) over frames [j − reach_j, j + reach_j], clipped to the array."""
    n = a.shape[-1]
    c = np.concatenate([np.zeros(a.shape[:-1] + (1,)), np.cumsum(a, axis=-1)], axis=-1)
    j = np.arange(n)
    lo = np.maximum(j - reach, 0)
    hi = np.minimum(j + reach, n - 1)
    return (c[..., hi + 1] - c[..., lo]) / (hi - lo + 1)


def _retime_loop(x: np.ndarray, phase: np.ndarray, n_out: int, *,
                 velocity: np.ndarray | None = None, repeat_frames: int | None = None,
                 closed: bool = True, start: Callable[[np.ndarray, int], int] | None = None,
                 rates: np.ndarray | None = None, cycles: int | None = None,
                 sections: Sections | None = None, read: np.ndarray | None = None
                 ) -> tuple[np.ndarray, HarmonicLayout]:
    """Eq. (3) as a seamless loop (see :func:`retime_harmonic`). x (C, N) → (C, n_out)
    and what it played (:class:`HarmonicLayout`);
    ``phase`` and ``velocity`` as for :func:`_retime_open`; ``closed`` False:
    an open output read off the same circle (a clip of under two cycles).

    The loop plays a span [a, b) of the input of K whole cycles whose ends
    match best (:func:`_loop_span`), read as a circle: its frame after the
    last is x(a), the small mismatch x(a) − x(b) faded in over the span's
    last quarter cycle. The output's phase ψ is the open retime's, scaled so
    the loop holds a whole number of cycles, and each output frame reads the
    circle on the tracks of :func:`_track_weights` (on a circle, every track
    exists, and the frame after the last reads the circle where frame 0 does:
    the loop closes exactly). A steady drift is dropped (a loop comes back).
    Frame 0 is x(a), an input frame. Open (``closed`` False), ψ is not
    scaled and a steady drift continues from x(a).
    """
    lp = _loop_plan(x, phase, n_out, velocity=velocity, repeat_frames=repeat_frames, closed=closed,
                    rates=rates, cycles=cycles, sections=sections, read=read)
    a, b, whole, unit, per_track, circle, omega = lp.a, lp.b, lp.whole, lp.unit, lp.per_track, lp.circle, lp.omega
    xd = lp.xd
    span = b - a
    # the circle's frames: the span, its end brought to x(a) over a quarter cycle (value and velocity)
    closing = max(1, min(span, int(round(0.25 * 2 * math.pi / max(float(np.median(omega)), 1e-12)))))
    xc = xd[:, a:b] + _closing(xd, a, b, closing)
    j, u, om_u, psi = _output_clock(np.gradient(circle), n_out, span=float(span))
    if not closed:
        return _open_circle(xc, circle, n_out, (a, b), unit, velocity, start, whole * per_track)
    advance = psi[-1] + om_u[-1]  # the phase of the frame after the last
    cycles = lp.cycles
    psi *= cycles * unit / advance if advance > 0 else 1.0
    fade = 0.125
    if cycles != whole:
        # whole input cycles, each at its own cadence, repeated or skipped
        # evenly (output frames mixing two tracks throughout: PFNN
        # NewCaptures10 x0.5 novelty median 0.506 -> 0.037), joined as
        # retime_on_cycles joins them (at 0.125: Flat04 loops jump p90 1.56)
        u, psi = _whole_cycle_circle(circle, unit, whole, cycles, n_out)
        fade = JOIN_FADE
    weight, target = _circle_track_weights(circle, psi, u, unit, cycles - whole, fade=fade,
                                           local=cycles != whole)
    layout = lp.layout()
    return _read_tracks(xc, circle, target, weight, circular=True)[0], layout


def _whole_cycle_circle(circle: np.ndarray, unit: float, whole: int, cycles: int, n_out: int
                        ) -> tuple[np.ndarray, np.ndarray]:
    """A loop of ``cycles`` output cycles off a circle of ``whole`` input cycles
    (phase ``circle`` (span + 1,)), each output cycle one whole input cycle,
    repeated or skipped evenly (output cycle i shows cycle ⌊i·whole/cycles⌋),
    each at its own cadence, all scaled to ``n_out`` frames: (u, ψ) per output
    frame, u on the span's frames, ψ = circle(u) + unit·(i − c_i)."""
    span = circle.size - 1
    frames = np.arange(span + 1, dtype=np.float64)
    starts = np.interp(unit * np.arange(whole + 1), circle, frames)
    shown = (np.arange(cycles) * whole) // cycles
    lengths = starts[shown + 1] - starts[shown]
    edges = np.concatenate([[0.0], np.cumsum(lengths)])
    tau = np.arange(n_out) * (edges[-1] / n_out)
    i = np.clip(np.searchsorted(edges, tau, side="right") - 1, 0, cycles - 1)
    u = starts[shown[i]] + (tau - edges[i])
    psi = np.interp(u, frames, circle) + unit * (i - shown[i])
    return u, psi


@dataclass(frozen=True, eq=False)
class _LoopPlan:
    """What a loop (or an open output read off a circle) plays, before any frame
    is read (:func:`_loop_plan`): the span [a, b) of ``whole`` units of ``unit``
    rad (``per_track`` cycles each), its phase ``circle`` (b − a + 1,) scaled to
    whole units, the clip's phase rate ``omega`` (N,), the data less a steady
    drift ``xd``, and the ``cycles`` (units) the loop holds."""

    a: int
    b: int
    whole: int
    unit: float
    per_track: int
    circle: np.ndarray
    omega: np.ndarray
    xd: np.ndarray
    cycles: int

    def layout(self) -> HarmonicLayout:
        return HarmonicLayout(first=self.a, span=(self.a, self.b), span_cycles=self.whole * self.per_track,
                              loop_cycles=self.cycles * self.per_track)


def _loop_plan(x: np.ndarray, phase: np.ndarray, n_out: int, *, velocity: np.ndarray | None,
               repeat_frames: int | None, closed: bool, rates: np.ndarray | None = None,
               cycles: int | None = None, sections: Sections | None = None,
               read: np.ndarray | None = None) -> _LoopPlan:
    """The span, phase and cycles :func:`_retime_loop` plays (arguments as
    there). The loop's cycles: ``cycles`` (a loop's, when given), else the
    output's phase at the span's rate over ``n_out`` frames, rounded to whole
    units (at least 1). A loop (``closed``)
    reads the input with its capture glitches drawn straight
    (:func:`_glitch_free`, ``rates`` left as they are): a loop whose median
    step is a slow walk's read one as a seam (PFNN Flat09 ×0.5); ``read``:
    that read (:func:`loop_read`), made once and kept (None: made here).
    ``sections``: the frames its span may lie in (:func:`_loop_span`)."""
    n = x.shape[1]
    frames = np.arange(n, dtype=np.float64)
    phase, per_track = _phrase_phase(phase, repeat_frames)
    omega = np.gradient(phase)
    unit = 2 * math.pi * per_track
    if closed:
        xd = _loop_read(x, phase, velocity, rates) if read is None else read
    else:
        xd = x - velocity[:, None] * frames[None, :] if velocity is not None else x
    want = max(1, int(round(n_out * float(np.median(omega)) / unit))) if closed else 1
    a, b = _loop_span(xd, phase, unit, want, n_out if closed else None, sections if closed else None)
    whole = max(1, int(round((phase[b] - phase[a]) / unit)))
    circle = phase[a : b + 1] - phase[a]
    circle *= whole * unit / circle[-1] if circle[-1] > 0 else 1.0
    if cycles is None or not closed:
        _, _, om_u, psi = _output_clock(np.gradient(circle), n_out, span=float(b - a))
        cycles = max(1, int(round((psi[-1] + om_u[-1]) / unit)))
    return _LoopPlan(a, b, whole, unit, per_track, circle, omega, xd, cycles)


def loop_layout(x: np.ndarray, clock: HarmonicClock, n_out: int, *, rates: np.ndarray | None = None,
                cycles: int | None = None, sections: Sections | None = None,
                read: np.ndarray | None = None) -> HarmonicLayout:
    """What :func:`retime_on_clock` (``loop=True``, ``cycles``, ``sections``,
    ``read``) of x [shape=(C, N)] into ``n_out`` frames plays (its span and
    cycles: :meth:`HarmonicLayout.pace`), without reading a frame (a short loop's check)."""
    return _loop_plan(x, clock.phase, n_out, velocity=clock.velocity, repeat_frames=clock.repeat_frames,
                      closed=True, rates=rates, cycles=cycles, sections=sections, read=read).layout()


def loop_read(x: np.ndarray, clock: HarmonicClock, rates: np.ndarray | None = None) -> np.ndarray:
    """What a loop of x [shape=(C, N)] on ``clock`` reads [shape=(C, N)]: x less
    the clock's steady drift, its capture glitches drawn straight
    (:func:`_glitch_free` on the clock's phrase phase, ``rates`` left as they
    are); x itself when neither changes it. It depends only on the clip and its
    clock: a warm plan keeps it (8.5 ms of PFNN Flat09's loop, which the
    service's loop check and the run each made)."""
    return _loop_read(x, _phrase_phase(clock.phase, clock.repeat_frames)[0], clock.velocity, rates)


def _loop_read(x: np.ndarray, phase: np.ndarray, velocity: np.ndarray | None,
               rates: np.ndarray | None) -> np.ndarray:
    """:func:`loop_read` on the phrase ``phase`` (:func:`_phrase_phase`) and drift ``velocity``."""
    frames = np.arange(x.shape[1], dtype=np.float64)
    xd = x - velocity[:, None] * frames[None, :] if velocity is not None else x
    return _glitch_free(xd, phase, rates)


def _open_circle(xc: np.ndarray, circle: np.ndarray, n_out: int, ab: tuple[int, int], unit: float,
                 velocity: np.ndarray | None, start: Callable[[np.ndarray, int], int] | None,
                 span_cycles: int) -> tuple[np.ndarray, HarmonicLayout]:
    """An open output read off the circle ``xc`` (C, span) of the input's frames
    [a, b) (phase ``circle``): from its first frame, or (``start``) from the
    frame ``start`` picks of the read one cycle longer; a steady drift continues
    from the frame shown first."""
    span = circle.size - 1
    extra = span if start is not None else 0
    j, u, _, psi = _output_clock(np.gradient(circle), n_out + extra, span=span * (n_out + extra) / n_out)
    weight, target = _circle_track_weights(circle, psi, u, unit, None)
    out, at = _read_tracks(xc, circle, target, weight, circular=True)
    s = 0 if start is None else int(start(out, n_out))
    first = ab[0] + int(round(at[s])) % span
    out = out[:, s : s + n_out]
    if velocity is not None:
        out = out + velocity[:, None] * (first + j[:n_out])[None, :]
    return out, HarmonicLayout(first=first, span=ab, span_cycles=span_cycles)


def _closing(x: np.ndarray, a: int, b: int, closing: int) -> np.ndarray:
    """What is added to frames a … b − 1 of x (C, N) [shape=(C, b − a)] so that
    the frame after the last is x(a), in value and in velocity: over the last
    ``closing`` frames, the mismatch x(a) − x(b) faded in by a smoothstep and
    the velocity's by the cubic Hermite whose slope it is at the end. The
    velocities are central differences at a and at b (else the same one-sided
    step at both; a span of the whole clip has neither, and keeps its own). A
    value-only fade left the velocity's step at the seam: the Xia angry run's
    1-cycle loop, acceleration p90 2.6× the input's. (Velocities from
    np.gradient, one-sided at the clip's ends, bent the Bandai run's whole
    24-frame cycle, whose last frame is its first, by its acceleration there:
    overshoot 7%.)"""
    n = x.shape[1]
    tau = np.clip((np.arange(b - a) - (b - a - closing)) / closing, 0.0, 1.0)
    out = np.outer(x[:, a] - x[:, b], tau * tau * (3 - 2 * tau))
    # a central difference over up to a quarter of the closing where the clip
    # has the frames (one frame's step is mostly noise on a noisy row:
    # loop_synthetic's 5%-noise harmonics, overshoot max 0.19; a one-sided mean
    # step reads the velocity half its width on: CMU 12_01 loops overshoot 0.026)
    h = min(max(1, closing // 4), a, n - 1 - b)
    if h >= 1:
        dv = ((x[:, a + h] - x[:, a - h]) - (x[:, b + h] - x[:, b - h])) / (2 * h)
    elif b + 1 < n:
        dv = (x[:, a + 1] - x[:, a]) - (x[:, b + 1] - x[:, b])
    elif a >= 1:
        dv = (x[:, a] - x[:, a - 1]) - (x[:, b] - x[:, b - 1])
    else:
        return out
    return out + np.outer(closing * dv, tau * tau * (tau - 1))


#: A loop's span is taken among those whose pace is within this of the pace
#: nearest 1 the clip's spans give (:func:`_loop_span`).
LOOP_PACE_RATE = 0.10


def _loop_pace(length: np.ndarray, k: int, n_out: int) -> np.ndarray:
    """The pace (:meth:`HarmonicLayout.pace`) of a loop of ``n_out`` frames read
    off spans of ``length`` frames [shape=(M,)] of ``k`` cycles each: the
    loop's whole cycles, round(n_out·k / length), at least 1, played at
    length / k frames each."""
    cycles = np.maximum(1, np.rint(n_out * k / np.maximum(length, 1)))
    return length * cycles / (k * n_out)


def _loop_span(x: np.ndarray, phase: np.ndarray, unit: float, want: int,
               n_out: int | None = None, sections: Sections | None = None) -> tuple[int, int]:
    """The span [a, b] (frames) of K ≤ ``want`` whole cycles (``unit`` rad each)
    whose ends match best, as (a, b).

    ``n_out``: the loop's frames. Only spans whose pace (:func:`_loop_pace`:
    the loop's whole cycles played against the span's) is within
    :data:`LOOP_PACE_RATE` of the pace nearest 1 any span gives are taken: a
    clip whose cadence changes (PFNN Flat09's jog, run and walk) has spans
    that fit the loop and spans that do not (its 3.7 s loop read one
    360-frame walk cycle into 444 frames: pace 0.81; spans of 232 frames give
    1.05).

    Match: the squared distance between frames a and b and between their
    velocities (each row over its std; velocities per radian of phase), so
    the loop's seam is a step the input takes, over spans that move at least
    half as much per frame as the clip does. The longest span within a
    tenth of a cycle's own mismatch (the median distance between frames one
    cycle apart) of the best is taken: more of the clip's cycles, no worse a
    seam.

    ``sections``: (first, last) frames a span must lie within, one of them
    (a clip's gait sections: its stands are not looped); the whole clip's
    choice where no span lies within one.
    """
    n = phase.size
    frames = np.arange(n, dtype=np.float64)
    total = int((phase[-1] - phase[0]) // unit)
    if total < 1:
        return 0, n - 1
    scale = x.std(axis=1)
    rows = scale > 1e-9
    if not rows.any():
        return 0, int(round(np.interp(phase[0] + unit, phase, frames)))
    z = (x[rows] - x[rows].mean(axis=1, keepdims=True)) / scale[rows, None]
    per_radian = unit / max(float(phase[-1] - phase[0]) / max(n - 1, 1), 1e-12) / (2 * math.pi)
    dz = np.gradient(z, axis=1) * per_radian
    feats = np.concatenate([z, dz])
    step = max(1, n // 2000)
    # how much each frame moves, summed: a span that moves under half the
    # clip's mean (a stand between strides) is no loop of the motion, however
    # well its ends match (PFNN Flat09 x0.5: a loop of its first stand)
    moved = np.concatenate([[0.0], np.cumsum(np.sqrt(np.einsum("rn,rn->n", dz, dz)))])
    lively = 0.5 * moved[-1] / n

    def spans(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
        """Each start a, end b, seam cost (inf: not lively), the median cost, and
        the loop's pace off the span (1: no ``n_out``)."""
        target = phase[::step] + k * unit
        ok = target <= phase[-1]
        a = np.arange(0, n, step)[ok]
        b = np.rint(np.interp(target[ok], phase, frames)).astype(np.int64)
        cost = np.einsum("rn,rn->n", feats[:, a] - feats[:, b], feats[:, a] - feats[:, b])
        typical = float(np.median(cost)) if cost.size else 0.0
        cost[(moved[b] - moved[a]) < lively * np.maximum(b - a, 1)] = np.inf
        if sections is not None:
            cost[~np.any([(a >= lo) & (b <= hi) for lo, hi in sections], axis=0)] = np.inf
        pace = _loop_pace((b - a).astype(np.float64), k, n_out) if n_out else np.ones(a.size)
        return a, b, cost, typical, np.abs(pace - 1.0)

    found = {k: spans(k) for k in range(1, min(total, want) + 1)}
    # the spans within LOOP_PACE_RATE of the nearest pace any lively span gives
    near = min((float(s[4][np.isfinite(s[2])].min()) for s in found.values() if np.isfinite(s[2]).any()),
               default=0.0) + LOOP_PACE_RATE

    def best(k: int) -> tuple[float, int, int, float] | None:
        a, b, cost, typical, off = found[k]
        cost = np.where(off <= near, cost, np.inf)
        if not cost.size or not np.isfinite(cost.min()):
            return None
        i = int(np.argmin(cost))
        return float(cost[i]), int(a[i]), int(b[i]), typical

    results = {k: r for k in found if (r := best(k)) is not None}
    if not results and sections is not None:
        return _loop_span(x, phase, unit, want, n_out)
    if not results:
        return 0, int(round(np.interp(phase[0] + min(total, want) * unit, phase, frames)))
    typical = next(iter(results.values()))[3]
    least = min(r[0] for r in results.values())
    k = max(k for k, r in results.items() if r[0] <= least + 0.1 * typical)
    return results[k][1], results[k][2]


def _circle_track_weights(circle: np.ndarray, psi: np.ndarray, u: np.ndarray, unit: float,
                          turns: int | None, fade: float = 0.125, local: bool = False
                          ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_track_weights` on a circle: the input span's phase ``circle``
    (span + 1,), whole cycles of ``unit``; the output's ``psi`` and span
    instants ``u`` (n_out,); the loop's output ends ``turns`` tracks ahead of
    where it starts. Every track exists; the weights are smoothed over a
    quarter cycle as the open ones are, across the seam (the output is
    extended by the smoothing's reach on both sides, one loop on or back);
    ``turns`` None: an open output, the smoothing's width shrinking to 0 at
    frame 0 (which keeps its own weights) and clipped at the last. ``local``:
    the smoothing's width follows the cycle played at each frame (ψ's own
    step there), as :func:`_track_weights` does across the joins of whole cycles."""
    n_out = u.size
    span = circle.size - 1
    step = np.full(n_out, float(np.median(np.diff(psi))) if n_out > 1 else 2 * math.pi / max(span, 1))
    if local and n_out > 1:
        step = np.gradient(psi)
    reach = np.maximum(1, np.rint(fade * 2 * math.pi / np.maximum(step, 1e-12)).astype(np.int64) // 2)
    reach = np.minimum(reach, max(1, n_out // 4))
    pad = 0 if turns is None else 2 * int(reach.max())
    ext = np.arange(-pad, n_out + pad)
    laps, at = np.divmod(ext, n_out)
    lag = (psi[at] - np.interp(u[at], np.arange(span + 1, dtype=np.float64), circle)) / unit
    if turns is not None:
        lag += turns * laps
    m_ahead = np.floor(lag)
    g = lag - m_ahead
    m_lo, m_hi = int(m_ahead.min()), int(m_ahead.max()) + 1
    tracks = np.arange(m_lo, m_hi + 1)
    weight = np.zeros((tracks.size, ext.size))
    cols = np.arange(ext.size)
    ia = (m_ahead - m_lo).astype(np.int64)
    weight[ia, cols] = 1.0 - g
    weight[ia + 1, cols] += g
    widths = reach[at] if turns is not None else np.minimum(reach[at], cols)
    for _ in range(2):
        weight = _running_mean(weight, widths)
    weight = weight[:, pad : pad + n_out]
    target = psi[None, :] - unit * tracks[:, None].astype(np.float64)
    return weight, target
