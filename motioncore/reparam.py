"""Retiming by time reparametrization: the signal is slowed or sped up, not cyclified.

Paper §5.1 names two retiming techniques: *motion reparametrization* (a new
time parameter for a spline description of the path; da Silva, Velho & Gomes,
"Motion reparametrization", Eurographics 1998, the paper's ref. [6]) and
*motion cyclification* (:mod:`motioncore.retime`, LCT dilation). For a motion
with no cycle to replicate (a jump, a punch) reparametrization is the right
operator: the interpolating cubic spline through the frames (C², no ringing)
is sampled on a uniformly scaled time axis, first frame on first frame and
last frame on last frame. Frequencies scale by ``1/s``: that is the point of
the operation, and why it is not used on cyclic motion.

:func:`resample_linear` is the naive baseline (piecewise-linear time scaling,
what a keyframe tool does) kept for the benchmarks and ``method="resample"``.
:func:`close_loop` bends the last frames of a clip so it loops (a C¹ Hermite
correction), used when a reparametrized clip is asked to loop.

Arrays are (n_channels, n_frames), time last; inputs are never modified.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import make_interp_spline

from .errors import ParameterError

__all__ = ["source_times", "reparametrize", "resample_linear", "close_loop"]


def _as_2d(data: object) -> np.ndarray:
    arr = np.asarray(data, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < 1:
        raise ParameterError(f"data must have shape (n_channels, n_frames), got {arr.shape}",
                             parameter="data")
    return arr


def _check_out(n_frames_out: object) -> int:
    if isinstance(n_frames_out, bool) or int(n_frames_out) != n_frames_out or n_frames_out < 1:
        raise ParameterError(f"n_frames_out must be an integer ≥ 1, got {n_frames_out!r}",
                             parameter="n_frames_out")
    return int(n_frames_out)


def source_times(n_frames: int, n_frames_out: int, *, loop: bool = False) -> np.ndarray:
    """Source frame time (fractional) of each output frame, shape (n_frames_out,).

    Not looping, the first and last frames map onto each other:
    ``t_i = i·(n − 1)/(n_out − 1)``. Looping, the output's frame after the last
    is the first, so the clip's span ``n`` frames maps onto ``n_out``:
    ``t_i = i·n/n_out``.
    """
    if n_frames_out == 1 or n_frames == 1:
        return np.zeros(n_frames_out)
    i = np.arange(n_frames_out, dtype=np.float64)
    if loop:
        return i * (n_frames / n_frames_out)
    return i * ((n_frames - 1) / (n_frames_out - 1))


def reparametrize(data: object, *, n_frames_out: int, loop: bool = False) -> np.ndarray:
    """Uniform time scaling through the interpolating cubic spline (ref. [6]).

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)]
    n_frames_out : int ≥ 1, output length in frames
    loop : bool; when True the clip is closed by :func:`close_loop` (the clip
        itself has no cycle, so its end is bent onto its start)

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames_out)]
    """
    x = _as_2d(data)
    n_out = _check_out(n_frames_out)
    n = x.shape[1]
    if n < 2:
        return np.repeat(x[:, :1], n_out, axis=1)
    k = min(3, n - 1)
    t = source_times(n, n_out, loop=loop)
    y = make_interp_spline(np.arange(n, dtype=np.float64), x, k=k, axis=1)(np.minimum(t, n - 1))
    return close_loop(y) if loop else y


def resample_linear(data: object, *, n_frames_out: int) -> np.ndarray:
    """The naive baseline: piecewise-linear time scaling, endpoints kept.

    data [shape=(n_channels, n_frames)] → [shape=(n_channels, n_frames_out)].
    """
    x = _as_2d(data)
    n_out = _check_out(n_frames_out)
    n = x.shape[1]
    t = source_times(n, n_out)
    i0 = np.clip(np.floor(t).astype(np.intp), 0, max(n - 2, 0))
    frac = t - i0
    i1 = np.minimum(i0 + 1, n - 1)
    return x[:, i0] * (1.0 - frac) + x[:, i1] * frac


def close_loop(y: object, *, blend_frames: int | None = None) -> np.ndarray:
    """Bend the end of ``y`` so that it loops back onto its start (C¹).

    The clip's natural continuation past its last frame (linear
    extrapolation) is corrected by a cubic Hermite ramp over the last
    ``blend_frames`` frames (default a quarter of the clip, at least 3) that
    starts with zero value and slope and ends where the frame after the last
    equals ``y[0]`` and the velocity there equals ``y[1] − y[0]``. The seam
    step is then an ordinary step and the velocity is continuous across it.

    y [shape=(n_channels, n_frames)], n_frames ≥ 4 → a new array, same shape.
    """
    arr = _as_2d(y)
    n = arr.shape[1]
    if n < 4:
        return arr.copy()
    b = max(3, n // 4) if blend_frames is None else int(blend_frames)
    b = int(np.clip(b, 2, n - 1))
    out = arr.copy()
    v_end = arr[:, -1] - arr[:, -2]
    next_value = arr[:, -1] + v_end  # where the clip would have gone
    c1 = arr[:, 0] - next_value  # correction wanted at the virtual frame n
    d1 = (arr[:, 1] - arr[:, 0]) - v_end  # slope correction there (per frame)
    tau = (np.arange(n - b, n, dtype=np.float64) - (n - b)) / b
    h01 = 3 * tau**2 - 2 * tau**3
    h11 = tau**3 - tau**2
    out[:, n - b :] += c1[:, None] * h01 + (b * d1)[:, None] * h11
    return out
