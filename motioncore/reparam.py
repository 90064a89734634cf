"""Retiming by time reparametrization: the signal is slowed or sped up, not cyclified.

Paper §5.1 names two retiming techniques: *motion reparametrization* (a new
time parameter for a spline description of the path; da Silva, Velho & Gomes,
"Motion reparametrization", Eurographics 1998, the paper's ref. [6]) and
*motion cyclification* (:mod:`motioncore.retime`, LCT dilation). For a motion
with no cycle to replicate (a jump, a punch) reparametrization is the right
operator: a shape-preserving cubic through the frames (PCHIP: C¹, monotone
between samples, so it never overshoots the clip's range the way the C²
interpolating spline does on a noisy channel) is sampled on a uniformly
scaled time axis, first frame on first frame and last frame on last frame. Frequencies scale by ``1/s``: that is the point of
the operation, and why it is not used on cyclic motion.

:func:`resample_linear` is the naive baseline (piecewise-linear time scaling,
what a keyframe tool does) kept for the benchmarks and ``method="resample"``.
:func:`fold_loop` closes a loop of a clip with no cycle by cross-fading its
ends (a convex mix, so the loop stays within the clip's range), used when a
reparametrized or resampled clip is asked to loop.

Arrays are (n_channels, n_frames), time last; inputs are never modified.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from .errors import ParameterError

__all__ = ["source_times", "reparametrize", "resample_linear", "loop_blend_frames", "fold_loop"]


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
    """Uniform time scaling through a shape-preserving cubic (PCHIP; ref. [6]).

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)]
    n_frames_out : int ≥ 1, output length in frames
    loop : bool; when True the clip (which has no cycle) is scaled to
        ``n_frames_out + loop_blend_frames(n_frames_out)`` frames and folded
        into a loop by :func:`fold_loop`

    Returns
    -------
    np.ndarray [shape=(n_channels, n_frames_out)]
    """
    x = _as_2d(data)
    n_out = _check_out(n_frames_out)
    n = x.shape[1]
    if n < 2:
        return np.repeat(x[:, :1], n_out, axis=1)
    n_scaled = n_out + loop_blend_frames(n_out) if loop else n_out
    t = source_times(n, n_scaled)
    y = PchipInterpolator(np.arange(n, dtype=np.float64), x, axis=1)(t)
    return fold_loop(y, n_frames_out=n_out) if loop else y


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


def loop_blend_frames(n_frames_out: int) -> int:
    """Frames a baseline loop cross-fades over: a quarter of the loop (0 under 4 frames)."""
    return 0 if n_frames_out < 4 else max(2, n_frames_out // 4)


def fold_loop(z: object, *, n_frames_out: int) -> np.ndarray:
    """A loop of ``n_frames_out`` frames from a clip ``z`` of
    ``n_frames_out + b`` frames (``b = z.shape[1] − n_frames_out``): its first
    ``b`` frames are cross-faded with its last ``b``.

    ``out[i] = (1 − w_i)·z[n_out + i] + w_i·z[i]`` for ``i < b``, with a
    smoothstep ``w`` from 0 to 1, and ``out[i] = z[i]`` after. The seam step
    (last frame to first) is then ``z[n_out] − z[n_out − 1]``, one of the
    clip's own steps, and every output frame is a convex mix of two input
    frames, so the loop never leaves the clip's range.

    z [shape=(n_channels, n_frames_out + b)] → a new array [shape=(n_channels, n_frames_out)]
    """
    arr = _as_2d(z)
    n_out = _check_out(n_frames_out)
    b = arr.shape[1] - n_out
    if b < 0:
        raise ValueError(f"fold_loop needs at least {n_out} frames, got {arr.shape[1]}")
    out = arr[:, :n_out].copy()
    if b == 0:
        return out
    tau = (np.arange(b, dtype=np.float64) + 0.5) / b
    w = tau * tau * (3.0 - 2.0 * tau)
    out[:, :b] = (1.0 - w) * arr[:, n_out:] + w * arr[:, :b]
    return out
