"""Retiming quality in pose space (GUIDE "Measuring retiming quality", part 2).

Every frame of an input clip and of its retimed output is posed by forward
kinematics (:mod:`motioncore.kinematics`); the figures read joint positions
in the root's heading frame, where a turning walker's yaw does not wind:

- per-coordinate figures (:mod:`motioncore.quality`) on the 24 heading-frame
  joint coordinates that move most in the input: jump, acceleration,
  overshoot, spectral distance, envelope error;
- pose novelty: each output frame's RMS joint distance to the nearest input
  pose, in median input steps, over the input's cycle spread;
- foot slide, root (pelvis) speed and turn rate ratios, output over input;
- the skeleton-level period track (windowed YIN, 2.5-s windows, 0.25-s hop);
- loop mode: the loop step ratio and the loop pace.

Lengths are in the file's unit, times in frames unless named ``_s``; all
figures are ratios or relative errors (1 or 0 is the input's own).

Periods are read as GUIDE's yardstick reads them (:func:`_yin_rows`), and the
figures agree with ``yardstick/posemetrics.py`` except where stated: a period
track window whose lag is the last one searched shows no period; the envelope
is compared only where both sliding windows lie inside their clips; loops'
jump and acceleration ratios are rate-adjusted by the loop pace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from . import quality as q
from .kinematics import Kinematics, find_feet, forward_kinematics, heading, heading_frame_positions, hip_joints
from .motion import Motion

__all__ = ["PoseClip", "envelope_self_reference", "pose_clip", "pose_figures"]

# The heading-frame coordinates scored per coordinate (GUIDE: the 24 that move most).
N_COORDINATES = 24
# Period-track windows (GUIDE) and the longest period looked for in them.
TRACK_WINDOW_S = 2.5
TRACK_HOP_S = 0.25
TRACK_APERIODICITY = 0.3
# A foot is near its lowest within this share of its height range (5th to 95th percentile).
FOOT_LOW_SHARE = 0.15
# Turn rate is not scored where the input turns slower than this (degrees per second).
MIN_TURN_DEG_S = 5.0
# Welch segments are zero-padded to this many points (GUIDE's yardstick: a finer grid).
SPECTRUM_NFFT = 1024
# Novelty is computed on at most this many output frames (an even subsample).
NOVELTY_FRAMES = 1500


@dataclass(frozen=True, eq=False)
class PoseClip:
    """One clip posed: world positions, heading-frame positions, and what the figures reuse."""

    kin: Kinematics
    local: np.ndarray  # (n_frames, n_points, 3), heading frame
    steps: np.ndarray  # (n_frames − 1,), RMS joint displacement per frame (heading frame)

    @property
    def fps(self) -> float:
        return self.kin.fps

    @property
    def n_frames(self) -> int:
        return self.local.shape[0]


def pose_clip(motion: Motion, data: object | None = None) -> PoseClip:
    """Pose ``motion`` (or ``data``, its channels [shape=(n_channels, n_frames)])."""
    kin = forward_kinematics(motion, data)
    local = heading_frame_positions(kin)
    return PoseClip(kin, local, _steps(local))


def _steps(local: np.ndarray, circular: bool = False) -> np.ndarray:
    d = np.diff(local, axis=0)
    if circular:
        d = np.concatenate([d, local[:1] - local[-1:]], axis=0)
    return np.sqrt((d**2).sum(-1).mean(-1))


def _nearest_distance(a: np.ndarray, b: np.ndarray, exclude_within: float | None = None
                      ) -> np.ndarray:
    """For each row of ``b``, the RMS-per-point distance to the nearest row of ``a``
    (rows are flattened poses of ``n_points`` × 3); optionally not counting rows
    of ``a`` within ``exclude_within`` frames of the same index (``a is b``)."""
    n_points = a.shape[1] // 3
    aa = (a * a).sum(1)
    out = np.empty(len(b))
    idx = np.arange(len(a))
    for s in range(0, len(b), 512):
        block = b[s : s + 512]
        d2 = (block * block).sum(1)[:, None] + aa[None] - 2.0 * block @ a.T
        if exclude_within is not None:
            d2[np.abs(idx[s : s + 512, None] - idx[None]) < exclude_within] = np.inf
        out[s : s + 512] = np.sqrt(np.maximum(d2.min(1), 0.0) / n_points)
    return out


def _yin_rows(x: np.ndarray, max_lag: int, *, min_lag: int = 4, threshold: float = 0.2
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """YIN of each row of ``x`` [shape=(n_rows, n_frames)], read as GUIDE's
    yardstick reads it: each row's line removed; the first dip of ``d'`` below
    ``threshold`` over lags ``min_lag`` … ``max_lag − 1``, else the lowest
    ``d'`` there, however shallow; a parabola through ``d'`` (at most half a
    lag). Returns (period_frames, aperiodicity = ``d'`` at the lag, the
    integer lag), NaN for a flat row."""
    _, dn = q._yin_difference(scipy.signal.detrend(x, axis=-1), max_lag)
    lags = np.arange(min_lag, max_lag)
    at = dn[:, lags]
    dips = (at < threshold) & (at <= dn[:, lags - 1]) & (at <= dn[:, lags + 1])
    flat = ~np.isfinite(at).all(axis=1)
    lowest = np.where(np.isfinite(at), at, np.inf).argmin(axis=1)
    tau = lags[np.where(dips.any(axis=1), dips.argmax(axis=1), lowest)]
    rows = np.arange(x.shape[0])
    a, b, c = dn[rows, tau - 1], dn[rows, tau], dn[rows, tau + 1]
    den = a - 2.0 * b + c
    shift = np.zeros(x.shape[0])
    np.divide(0.5 * (a - c), den, out=shift, where=np.abs(den) > 1e-12)
    period = np.where(flat, np.nan, tau + np.clip(shift, -0.5, 0.5))
    return period, np.where(flat, np.nan, b), tau


def _cycle_period(x: np.ndarray, fps: float) -> float:
    """One coordinate's period (frames) for the cycle spread, the envelope
    window and the three-cycle rule: :func:`_yin_rows` over lags up to
    min(n/2, 2.5 s). It never answers "no period": a clip that is mostly
    standing (PFNN Flat09, aperiodicity 1.35) still gets the lag its poses
    come back closest at, so its spread counts its own repeats. NaN only for
    a clip too short to search (or flat)."""
    n = len(x)
    max_lag = max(6, min(n // 2, int(2.5 * fps)))
    if n < max_lag + 2:
        return float("nan")
    return float(_yin_rows(x[None, :], max_lag)[0][0])


def cycle_spread(clip: PoseClip) -> float:
    """The input's own variation between cycles, in median steps (≥ 1; 1 under 2 cycles).

    For each frame, the RMS joint distance to the nearest pose at least half
    a cycle away; the median over frames. The period is YIN's on the
    heading-frame coordinate that moves most.
    """
    flat = clip.local.reshape(clip.n_frames, -1)
    period = _cycle_period(flat[:, int(np.argmax(flat.std(0)))], clip.fps)
    if not math.isfinite(period) or clip.n_frames < 2 * period:
        return 1.0
    best = _nearest_distance(flat, flat, exclude_within=0.5 * period)
    best = best[np.isfinite(best)]
    step = float(np.median(clip.steps))
    return float(max(1.0, np.median(best) / max(step, 1e-9))) if best.size else 1.0


def novelty(x: PoseClip, y: PoseClip) -> np.ndarray:
    """Each (subsampled) output frame's distance to the nearest input pose, in median input steps."""
    stride = max(1, y.n_frames // NOVELTY_FRAMES)
    a = x.local.reshape(x.n_frames, -1)
    b = y.local.reshape(y.n_frames, -1)[::stride]
    return _nearest_distance(a, b) / max(float(np.median(x.steps)), 1e-9)


def foot_slide(clip: PoseClip) -> float:
    """Mean over foot/toe points of the median horizontal speed (units/s) while near their lowest."""
    vals = []
    for foot in find_feet(clip.kin):
        for point in foot.points:
            p = clip.kin.positions[:, point]
            h = p[:, 1]
            lo, hi = np.percentile(h, 5), np.percentile(h, 95)
            low = h < lo + FOOT_LOW_SHARE * (hi - lo)
            v = np.linalg.norm(np.diff(p[:, [0, 2]], axis=0), axis=1) * clip.fps
            both = low[1:] & low[:-1]
            if both.sum() > 5:
                vals.append(float(np.median(v[both])))
    return float(np.mean(vals)) if vals else float("nan")


def pelvis_speed(clip: PoseClip) -> float:
    """Mean horizontal speed of the hips' midpoint (the ROOT without hips), units/s."""
    pair = hip_joints(clip.kin)
    pos = clip.kin.positions
    p = 0.5 * (pos[:, pair[0]] + pos[:, pair[1]]) if pair else pos[:, 0]
    return float(np.linalg.norm(np.diff(p[:, [0, 2]], axis=0), axis=1).mean() * clip.fps)


def turn_rate(clip: PoseClip) -> float:
    """Mean |d heading / dt|, degrees per second, the heading smoothed over 1 s; NaN without hips."""
    if hip_joints(clip.kin) is None:
        return float("nan")
    yaw = heading(clip.kin)
    k = max(1, int(clip.fps))
    if len(yaw) <= k + 1:
        return float("nan")
    smooth = np.convolve(yaw, np.ones(k) / k, mode="valid")
    return float(np.degrees(np.abs(np.diff(smooth)).mean() * clip.fps))


def envelope_errors(x: np.ndarray, y: np.ndarray, fps: float) -> np.ndarray:
    """:func:`motioncore.quality.envelope_error` of each row of ``y`` against
    ``x`` [shape=(n_coords, n_frames)], as GUIDE's yardstick reads it: the
    window is the coordinate's :func:`_cycle_period` (its lowest YIN dip
    however shallow, so a clip of two cycles or one that mostly stands still
    gets one cycle, not the quarter-clip fallback) and the trend a local
    quadratic over four windows. Unlike the yardstick, only times whose
    windows lie wholly inside both clips are compared (its zero-padded edges
    read a half-empty window as lost amplitude where the two clips' edges do
    not line up at ``s·t``)."""
    out = np.full(x.shape[0], np.nan)
    for row, (a, b) in enumerate(zip(x, y)):
        period = _cycle_period(a, fps)
        out[row] = q.envelope_error(a, b, window_frames=period if math.isfinite(period) else None,
                                    trend="quadratic")[0]
    return out


def envelope_self_reference(clip: PoseClip, cycles: float) -> np.ndarray:
    """The envelope error of the input's :data:`N_COORDINATES` most-moving
    heading-frame coordinates against themselves ``cycles`` of a cycle later
    (each coordinate's :func:`_cycle_period`; factor 1). A retime that keeps
    the cadence plays whole cycles, so at ``s·t`` it is out of step with the
    input by up to half a cycle (stretching) or a cycle (compressing drops
    every other one): on a capture whose cycles differ in amplitude this is
    what the envelope figure reads with no fault in the output."""
    flat = clip.local.reshape(clip.n_frames, -1)
    rows = flat[:, np.argsort(-flat.std(0))[:N_COORDINATES]].T
    out = np.full(rows.shape[0], np.nan)
    for k, a in enumerate(rows):
        period = _cycle_period(a, clip.fps)
        if not math.isfinite(period):
            continue
        shift = max(1, int(round(cycles * period)))
        if len(a) - shift >= round(period):
            out[k] = q.envelope_error(a[shift:], a[:-shift], window_frames=period, trend="quadratic")[0]
    return out


def _coordinate_tracks(x: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Windowed YIN (:func:`_yin_rows`, lags up to half a window) of each row of
    ``x`` [shape=(n_coords, n_frames)]: window centres (frames) and periods
    [shape=(n_coords, n_windows)], NaN where aperiodic (``d'`` ≥ 0.3) or where
    the lag is the last one searched (the cycle is longer than half a
    window: the yardstick takes that lag, ours says the window shows no period)."""
    w, h = int(TRACK_WINDOW_S * fps), max(1, int(TRACK_HOP_S * fps))
    max_lag = max(6, min(w // 2, int(TRACK_WINDOW_S / 2 * fps)))
    centres, periods = [], []
    for a in range(0, max(1, x.shape[1] - w + 1), h):
        seg = x[:, a : a + w]
        if seg.shape[1] < w:
            break
        period, aperiodicity, lag = _yin_rows(seg, max_lag)
        centres.append(a + w / 2.0)
        periods.append(np.where((aperiodicity < TRACK_APERIODICITY) & (lag < max_lag - 1), period, np.nan))
    if not centres:
        return np.zeros(0), np.zeros((x.shape[0], 0))
    return np.array(centres), np.stack(periods, axis=1)


def period_track_errors(x: np.ndarray, y: np.ndarray, fps: float, factor: float) -> list[np.ndarray]:
    """Per row: |P_y(t) / P_x(t / factor) − 1| over y's windows (windowed YIN, time-matched)."""
    cx, px = _coordinate_tracks(x, fps)
    cy, py = _coordinate_tracks(y, fps)
    if not len(cx) or not len(cy):
        return [np.zeros(0) for _ in range(x.shape[0])]
    src = cy / factor
    inside = (src >= cx[0]) & (src <= cx[-1])
    k = np.abs(cx[None, :] - src[:, None]).argmin(axis=1)
    out = []
    for row in range(x.shape[0]):
        ratio = py[row] / px[row, k]
        ok = inside & np.isfinite(ratio)
        out.append(np.abs(ratio[ok] - 1.0))
    return out


def pose_figures(x: PoseClip, y: PoseClip, factor: float, *, loop: bool = False,
                 with_novelty: bool = True) -> dict[str, object]:
    """The pose-space figures of output ``y`` against input ``x``.

    Returns a dict: per-coordinate arrays (``jump_ratio``, ``accel_ratio``,
    ``overshoot``, ``spectral_dist``, ``envelope_err``), ``novelty_rel``
    (per output frame), ``cycle_spread``, ``foot_slide_ratio``,
    ``root_speed_ratio``, ``turn_rate_ratio`` (NaN where the input turns under
    5°/s), ``ptrack_skel`` (open; NaN where either clip holds < 3 cycles),
    ``pace``, and in loop mode ``seam_ratio`` (the loop step ratio) and
    ``loop_pace``; loops' jump and acceleration ratios are divided by the
    loop pace and its square (a loop that plays faster takes larger steps).
    """
    fx = x.local.reshape(x.n_frames, -1)
    fy = y.local.reshape(y.n_frames, -1)
    keep = np.argsort(-fx.std(0))[:N_COORDINATES]
    sx, sy = fx[:, keep].T, fy[:, keep].T
    out: dict[str, object] = {
        "jump_ratio": q.jump_ratio(sx, sy),
        "accel_ratio": q.acceleration_ratio(sx, sy),
        "overshoot": q.overshoot(sx, sy),
        # Each coordinate's line removed first, as GUIDE's yardstick does (a
        # short clip is one Welch segment, where a slope is not removed by the
        # segment's mean).
        "spectral_dist": q.spectral_distance(scipy.signal.detrend(sx, axis=-1),
                                             scipy.signal.detrend(sy, axis=-1), nfft=SPECTRUM_NFFT),
        "envelope_err": envelope_errors(sx, sy, x.fps),
    }
    if not loop:
        period = _cycle_period(sx[0], x.fps)
        # YIN cannot see a period in fewer than 3 cycles (GUIDE): the output
        # keeps the cadence, so both hold n / period cycles.
        enough = math.isfinite(period) and min(x.n_frames, y.n_frames) >= 3 * period
        tracks = period_track_errors(sx, sy, x.fps, factor) if enough else []
        per = [np.median(t) for t in tracks if len(t)]
        out["ptrack_skel"] = float(np.median(per)) if per else float("nan")
    if with_novelty:
        spread = cycle_spread(x)
        out["cycle_spread"] = spread
        out["novelty_rel"] = novelty(x, y) / spread
    slide_x, slide_y = foot_slide(x), foot_slide(y)
    out["foot_slide_ratio"] = slide_y / slide_x if slide_x > 0 else float("nan")
    speed_x, speed_y = pelvis_speed(x), pelvis_speed(y)
    out["root_speed_ratio"] = speed_y / speed_x if speed_x > 1e-6 else float("nan")
    turn_x, turn_y = turn_rate(x), turn_rate(y)
    out["turn_rate_ratio"] = turn_y / turn_x if turn_x > MIN_TURN_DEG_S else float("nan")
    steps_y = _steps(y.local, circular=loop)
    pace = float(np.median(steps_y) / max(np.median(x.steps), 1e-9))
    out["pace"] = pace
    if loop:
        r_in = x.steps.max() / max(np.median(x.steps), 1e-9)
        r_out = steps_y.max() / max(np.median(steps_y), 1e-9)
        out["seam_ratio"] = float(r_out / r_in)
        out["loop_pace"] = pace if factor >= 1 else 1.0
        out["jump_ratio"] = out["jump_ratio"] / max(pace, 1e-9)
        out["accel_ratio"] = out["accel_ratio"] / max(pace, 1e-9) ** 2
    return out
