"""The period track: the local fundamental over a sliding window.

For clips whose pace changes (stand → jog → run), one :class:`TrackPoint` per
window centre. See ``docs/notes/cycles.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .autocorrelation import _json_float, _spectra
from .cycle_weights import _analyse_group, _periodicity

__all__ = ["TrackPoint"]


@dataclass(frozen=True)
class TrackPoint:
    """One point of the period track: the window centred on ``frame``."""

    frame: int
    period_frames: float
    confidence: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame": int(self.frame),
            "period_frames": _json_float(self.period_frames),
            "confidence": float(self.confidence),
        }


def _track(
    data: np.ndarray,
    names: tuple[str, ...],
    fps: float,
    period_frames: float,
    cyclic: bool,
    window_frames: int | None,
    min_lag: float,
    max_lag: float | None,
) -> tuple[TrackPoint, ...]:
    n_frames = data.shape[1]
    if window_frames is None:
        # A low-confidence whole-clip period (a clip whose pace changes) says
        # little about the local one: fall back to a fixed span then.
        base = 3.5 * period_frames if math.isfinite(period_frames) and cyclic else 0.0
        window_frames = int(round(max(base, 3.0 * fps)))
    window_frames = int(min(window_frames, n_frames))
    if window_frames < 4:
        return ()
    hop = max(1, window_frames // 4)
    starts = list(range(0, n_frames - window_frames + 1, hop))
    if starts[-1] != n_frames - window_frames:
        starts.append(n_frames - window_frames)
    window_max = window_frames / 2.0 if max_lag is None else min(max_lag, window_frames / 2.0)
    points = []
    for start in starts:
        segment = data[:, start : start + window_frames]
        sp = _spectra(segment, names)
        periodicity = _periodicity(sp, min_lag, window_max)
        est, _ = _analyse_group(
            sp, names, periodicity, None, min_lag=min_lag, max_lag=window_max
        )
        centre = start + (window_frames - 1) // 2
        points.append(TrackPoint(int(centre), est.period_frames, est.confidence))
    return tuple(points)
