"""What the skeleton period track scores with no fault in the cadence (the pose bench's reference).

The period track (GUIDE) compares windowed YIN of the output at ``t`` with the
input's at ``t / s``. On a capture whose cycles differ from one another (a
jog that speeds up, a walk that turns), an output whose every step takes
exactly as long as in the input still scores above 0: its 2.5-s window holds
other cycles than the input's window at ``t / s`` (×2 plays each cycle twice,
so the window holds half as many different cycles; ×0.5 skips every other
one, so it holds cycles from 5 s of input), and YIN reads a different lag from
them. Two references, each printed per clip beside our figures:

- ``whole cycles``: a retime made of the input's own cycles, each played whole
  and repeated or skipped by a running count so that output time is ``s``
  times input time (:func:`whole_cycle_frames`). The cycles are found by
  forward kinematics, from one swing of the left foot to its next
  (:func:`left_foot_cycles`), an estimator that is not the retime's. Every
  step of it takes exactly as long as in the input: what it scores is the
  measurement's, not a cadence error.
- ``shift``: the input against itself ⅛ s later (half the track's 0.25-s hop:
  the most a time-matched window centre can be off by rounding), factor 1.

Times are in frames; figures are the skeleton-level period track of
:func:`motioncore.pose_quality.pose_figures` (NaN under 3 cycles, as the bar).
"""

from __future__ import annotations

import math

import numpy as np

from motioncore import Motion
from motioncore.kinematics import Kinematics, find_feet, swing_instants
from motioncore.pose_quality import (N_COORDINATES, TRACK_HOP_S, TRACK_WINDOW_S, PoseClip, period_track_errors, pose_clip,
                                     pose_figures)

__all__ = ["left_foot_cycles", "period_track_coverage", "period_track_references", "whole_cycle_frames"]


def left_foot_cycles(kin: Kinematics) -> np.ndarray | None:
    """Cycle borders [shape=(n_cycles + 1,)], integer frames from 0 to n_frames:
    the left foot's swing instants (:func:`motioncore.kinematics.swing_instants`),
    with the clip's ends as the first and last border (a partial cycle at each
    end). None without a left foot found by name, or with fewer than 2 swings."""
    left = next((f for f in find_feet(kin) if f.side == "left"), None)
    if left is None:
        return None
    n = kin.positions.shape[0]
    swings = np.unique(np.round(swing_instants(kin, left)).astype(np.intp))
    swings = swings[(swings > 0) & (swings < n)]
    if swings.size < 2:
        return None
    return np.concatenate([[0], swings, [n]]).astype(np.intp)


def whole_cycle_frames(borders: np.ndarray, factor: float) -> np.ndarray:
    """The input frame of each output frame [shape=(≈ factor · n_frames,)] of a
    retime by whole cycles: cycle ``[a, b)`` is played (again) while the output
    so far, plus half the cycle, ends by ``factor · b``. ×2 plays every cycle
    twice, ×0.5 about every other one, factor 1 is the identity."""
    if not factor > 0:
        raise ValueError(f"factor must be > 0, got {factor!r}")
    pieces, length = [], 0
    for a, b in zip(borders[:-1], borders[1:]):
        while length + (b - a) / 2 <= factor * b:
            pieces.append(np.arange(a, b))
            length += b - a
    return np.concatenate(pieces) if pieces else np.zeros(0, np.intp)


def _ptrack(x: PoseClip, y: PoseClip, factor: float) -> float:
    return float(pose_figures(x, y, factor, with_novelty=False)["ptrack_skel"])


def period_track_references(motion: Motion, x: PoseClip, factors: tuple[float, ...]) -> dict[str, float]:
    """The skeleton period track with no cadence fault, for the clip ``motion``
    (posed as ``x``): ``"shift"`` (the input against itself ⅛ s on) and, per
    factor, ``"×{factor}"`` (its whole-cycle retime); NaN where not scored
    (under 3 cycles, no left foot, no window with a period)."""
    shift = max(1, int(round(0.5 * TRACK_HOP_S * x.fps)))
    out = {"shift": _ptrack(x, pose_clip(motion, motion.data[:, shift:]), 1.0)}
    borders = left_foot_cycles(x.kin)
    for factor in factors:
        frames = whole_cycle_frames(borders, factor) if borders is not None else np.zeros(0)
        out[f"×{factor:g}"] = (_ptrack(x, pose_clip(motion, motion.data[:, frames]), factor)
                               if frames.size >= 2 else math.nan)
    return out


def period_track_coverage(x: PoseClip, y: PoseClip, factor: float) -> tuple[int, int]:
    """(scored, all): of the output's (coordinate, window) pairs over the
    :data:`~motioncore.pose_quality.N_COORDINATES` coordinates the figure
    reads, how many it scores (both windows show a period, the input's at
    ``t / s`` inside the clip). A cell scored on a few dozen pairs (PFNN Flat09,
    which mostly stands or changes gait) is a reading of a few windows."""
    fx, fy = x.local.reshape(x.n_frames, -1), y.local.reshape(y.n_frames, -1)
    keep = np.argsort(-fx.std(0))[:N_COORDINATES]
    tracks = period_track_errors(fx[:, keep].T, fy[:, keep].T, x.fps, factor)
    window, hop = int(TRACK_WINDOW_S * x.fps), max(1, int(TRACK_HOP_S * x.fps))
    n_windows = max(0, (y.n_frames - window) // hop + 1)
    return int(sum(len(t) for t in tracks)), len(tracks) * n_windows
