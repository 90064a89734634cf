"""Root translation as a trend (drift) plus a residual (the periodic part).

A walk's root position is "forward drift + a bounce and sway": the drift is
not periodic, so retiming, looping or harmonic analysis (paper §4-5) of the
raw channel would treat it as one huge partial. :func:`split_root_translation`
fits, for every ROOT position channel, the least-squares straight line in
time ``trend(t) = intercept + velocity_per_s · t`` (``t`` in seconds, frame
``i`` at ``t = i · frame_time``); the residual ``data - trend`` is what the
signal operations process. :meth:`RootSplit.trend_at` evaluates the same line
at any times (a retimed clip keeps the drift velocity; a longer clip extends
it), and :func:`join_root_translation` adds trend and residual back.

Only ROOT position channels get a trend (every ROOT when a skeleton has
several); every other row of ``trend`` is exactly zero, so
``residual == data`` there.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np

from ._checks import positive_number
from .errors import MotionValidationError, ParameterError
from .motion import POSITION_CHANNELS, Motion

__all__ = ["RootSplit", "root_position_rows", "split_root_translation", "join_root_translation"]


def root_position_rows(
    motion_or_channels: Motion | Sequence[str], *, joints: Sequence[str] | None = None
) -> np.ndarray:
    """Row indices of the ROOT position channels.

    With a :class:`Motion` that has a skeleton, the position channels of every
    ROOT joint; otherwise (a motion without skeleton, or bare channel names)
    the position channels of the joint named by the first channel's prefix
    (BVH writes the ROOT first). ``joints`` names the joints explicitly
    instead (a file whose static ROOT carries a moving "Hips" child).

    The rows are read-only: they depend on the names only, so one array is
    found per distinct (channels, joints) and shared (see :func:`_position_rows`).
    """
    if isinstance(motion_or_channels, Motion):
        channels = motion_or_channels.channels
        skeleton = motion_or_channels.skeleton
    else:
        channels = tuple(motion_or_channels)
        skeleton = None
    if joints is not None:
        roots = set(joints)
        known = {name.rpartition(".")[0] for name in channels}
        missing = sorted(roots - known)
        if missing:
            raise ParameterError(f"no channels for joints {missing}", parameter="joints")
    elif skeleton is not None:
        roots = {skeleton.joints[i].name for i in skeleton.roots}
    elif channels:
        roots = {channels[0].rpartition(".")[0]}
    else:
        roots = set()
    return _position_rows(channels, frozenset(roots))


@lru_cache(maxsize=256)
def _position_rows(channels: tuple[str, ...], roots: frozenset[str]) -> np.ndarray:
    """The position rows of the joints ``roots``, read-only. Cached per names:
    every retime splits the root, and parsing 96 names cost more than the fit."""
    rows = np.array([i for i, name in enumerate(channels)
                     if name.rpartition(".")[0] in roots
                     and name.rpartition(".")[2] in POSITION_CHANNELS], dtype=np.intp)
    rows.setflags(write=False)
    return rows


@dataclass(frozen=True)
class RootSplit:
    """Root translation split into a straight-line trend and a residual.

    Attributes
    ----------
    trend : np.ndarray [shape=(n_channels, n_frames)]
        ``intercept + velocity_per_s · t`` on ROOT position rows, 0 elsewhere.
    residual : np.ndarray [shape=(n_channels, n_frames)]
        ``data - trend`` (equal to ``data`` off the ROOT position rows).
    velocity_per_s : np.ndarray [shape=(n_channels,)]
        Slope of each trend line in data units per second (0 off the rows).
    intercept : np.ndarray [shape=(n_channels,)]
        Trend value at t = 0 (the first frame).
    frame_time : float
        Seconds per frame used for the time axis.
    rows : np.ndarray of int
        The ROOT position rows that carry a trend.
    """

    trend: np.ndarray
    residual: np.ndarray
    velocity_per_s: np.ndarray
    intercept: np.ndarray
    frame_time: float
    rows: np.ndarray

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def trend_at(self, times_s: object) -> np.ndarray:
        """The trend lines evaluated at ``times_s`` (seconds, any values).

        Returns np.ndarray [shape=(n_channels, len(times_s))]; times beyond
        the clip extend the line (constant velocity), zero off the rows.
        """
        times = np.asarray(times_s, dtype=np.float64).reshape(-1)
        if not np.isfinite(times).all():
            raise ParameterError("times_s holds non-finite values", parameter="times_s")
        out = np.zeros((self.velocity_per_s.shape[0], times.shape[0]))
        if self.rows.size:
            out[self.rows] = self.intercept[self.rows, None] + self.velocity_per_s[self.rows, None] * times
        return out

    def trend_frames(self, n_frames: int, *, frame_time: float | None = None) -> np.ndarray:
        """The trend at ``n_frames`` frames from t = 0, ``frame_time`` apart."""
        step = self.frame_time if frame_time is None else float(frame_time)
        if not np.isfinite(step) or step <= 0:
            raise ParameterError(f"frame_time must be > 0 s, got {frame_time!r}", parameter="frame_time")
        return self.trend_at(np.arange(int(n_frames)) * step)


def split_root_translation(
    motion_or_data: Motion | object,
    channels: Sequence[str] | None = None,
    *,
    fps: float | None = None,
    joints: Sequence[str] | None = None,
) -> RootSplit:
    """Split the ROOT position channels into a least-squares line and a residual.

    Parameters
    ----------
    motion_or_data : Motion, or array_like [shape=(n_channels, n_frames)]
    channels : sequence of str, required with a bare array (names pick the
        ROOT position rows, see :func:`root_position_rows`)
    fps : float, frames per second; required with a bare array, ignored
        with a Motion (its own frame time is used).
    joints : sequence of str, optional; the joints whose position channels
        get a trend (default: the ROOTs, see :func:`root_position_rows`).

    Returns
    -------
    RootSplit with ``trend + residual == data`` (to rounding).
    """
    if isinstance(motion_or_data, Motion):
        data = motion_or_data.data
        rows = root_position_rows(motion_or_data, joints=joints)
        frame_time = motion_or_data.frame_time
    else:
        if channels is None:
            raise ParameterError("channels are required with a bare data array", parameter="channels")
        if fps is None:
            raise ParameterError("fps is required with a bare data array", parameter="fps")
        fps_value = positive_number(fps, "fps")
        frame_time = 1.0 / fps_value
        try:
            data = np.asarray(motion_or_data, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise MotionValidationError(f"data is not numeric: {exc}", field="data") from None
        channels = tuple(channels)
        if data.ndim != 2 or data.shape[0] != len(channels) or data.shape[1] == 0:
            raise MotionValidationError(
                f"data must have shape (n_channels={len(channels)}, n_frames ≥ 1); got {data.shape}",
                field="data",
            )
        rows = root_position_rows(channels, joints=joints)
    n_channels, n_frames = data.shape
    velocity = np.zeros(n_channels)
    intercept = np.zeros(n_channels)
    trend = np.zeros((n_channels, n_frames))
    if rows.size:
        times = np.arange(n_frames) * frame_time
        y = data[rows]
        if n_frames >= 2:
            # Closed-form least squares for y ≈ a + b t (centred for accuracy).
            t_mean = times.mean()
            y_mean = y.mean(axis=1)
            centred = times - t_mean
            slope = (y - y_mean[:, None]) @ centred / (centred @ centred)
            line_at_0 = y_mean - slope * t_mean
        else:
            slope, line_at_0 = np.zeros(rows.size), y[:, 0]
        velocity[rows] = slope
        intercept[rows] = line_at_0
        trend[rows] = line_at_0[:, None] + slope[:, None] * times
    residual = data - trend
    for array in (trend, residual, velocity, intercept, rows):
        array.setflags(write=False)
    return RootSplit(
        trend=trend, residual=residual, velocity_per_s=velocity, intercept=intercept,
        frame_time=frame_time, rows=rows,
    )


def join_root_translation(trend: object, residual: object) -> np.ndarray:
    """``trend + residual``, both [shape=(n_channels, n_frames)]; a new array."""
    a = np.asarray(trend, dtype=np.float64)
    b = np.asarray(residual, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 2:
        raise MotionValidationError(
            f"trend {a.shape} and residual {b.shape} must share one (n_channels, n_frames) shape",
            field="data",
        )
    return a + b
