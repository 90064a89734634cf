"""A motion at another frame rate: the same duration, gait and poses, sampled anew.

A game engine wants its clips at 30 or 60 fps; mocap arrives at 120. Changing
the frame rate is a change of the *sampling*, not of the motion: the output
samples the same motion signal f(t) (paper §2) at the instants ``j / fps``.
So the duration, the root's speed and turning, the cycle in seconds and the
poses themselves are kept; only the number of frames changes.

How each channel is sampled between the input's frames:

- **rotations** on the rotation group, per joint: each joint's Euler triple is
  a rotation (``Rotation.from_euler`` in the joint's own order), and between
  input frames ``i`` and ``i+1`` the output follows ``R_i · exp(h(u))``, ``h``
  a cubic Hermite curve in the tangent space from 0 to ``log(R_i⁻¹ R_{i+1})``
  (the shortest arc, whatever the quaternions' signs), with the neighbouring
  steps' mean as its slopes (Catmull-Rom on the group): through every input
  rotation, with no kink in the angular velocity. Written back to the joint's
  Euler order on the branch nearest the input frame closest in time, so an
  output angle never jumps by 360° where the input does not, and stands
  exactly where the input stands at a shared instant. (scipy's
  ``RotationSpline`` is the C² version of this path but costs ~60 ms per joint
  on a 2400-frame clip, 2 s for a skeleton; the geodesic (slerp) is as cheap
  but kinks the angular velocity at every input frame: on the Mixamo circle
  walk 60 → 120 fps its foot slide ratio is 1.26, this curve's 1.08,
  ``RotationSpline``'s 1.07. On the typical case, 120 → 30 or 60, every output
  instant is an input instant, and no rotation is computed at all.)
- **every other channel** (positions, the root's among them; channels that are
  not angles) by a cubic spline (``scipy.interpolate.CubicSpline``,
  not-a-knot) through the input frames.

Resampling time at one rate for every channel keeps the root's path, hence its
speed and turn rate. No low-pass filter is applied before a rate reduction:
the output frames are the motion's own poses (pose novelty 0 at shared
instants), and mocap holds little energy above 15 Hz, the Nyquist frequency
of 30 fps.

Time and frame count
--------------------
Input frame ``i`` stands at ``i / input_fps`` (the nominal rate, below:
``i · frame_time`` unless the frame time rounds a whole rate), and the clip
lasts ``duration_s = n_frames / input_fps``: :attr:`Motion.duration_s`
(``n_frames × frame_time``, the last frame holding until the clip's end), read
at that clock. The output has ``n_frames_out = max(1, round(duration_s · fps))``
frames at ``j / fps``, so its duration ``n_frames_out / fps`` is the input's
within half an output frame. Where the last output instants fall after the
last input frame (raising the rate: at most one input frame), they continue
the last step: the last step's angular velocity for rotations, the last velocity for the
other channels (the root keeps walking; it neither stalls nor overshoots).

The input's clock is its **nominal rate**: a frame time that rounds
``1/k`` for a whole ``k`` to within 1e-4 relative (``0.008333`` and
``0.0083333`` are 1/120 written with 4 and 5 significant digits, 4e-5 and 4e-6
away) is read as exactly ``1/k``. So 120 → 30 keeps every fourth frame
exactly, and asking a file for its own rate returns its data unchanged, with
``Frame Time`` 1/fps. The NTSC rates (29.97, 23.976 fps) lie 1e-3 from the
whole rate and are kept as written.

``fps`` must lie in [:data:`MIN_FPS`, :data:`MAX_FPS`] = [1, 1000]: below
1 fps a walk cycle (about 1 s) gets under one frame per cycle, and no capture
system or engine uses more than 1000 fps (a 60 s clip at 1000 fps is already
60 000 frames).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from ._checks import positive_number
from .errors import ParameterError
from .motion import Motion
from .rotations import euler_to_quaternions, quaternions_to_euler, rotation_rows

__all__ = ["MIN_FPS", "MAX_FPS", "FrameRateChange", "check_fps", "plan_frame_rate", "resample_frame_rate",
           "nominal_fps"]

MIN_FPS = 1.0
MAX_FPS = 1000.0

# A frame time this close (relative) to 1/k, k whole, is read as 1/k: see the module docstring.
_NOMINAL_TOLERANCE = 1e-4
# Output positions (in input frames) this close to a whole frame are that frame.
_ON_FRAME = 1e-9


def nominal_fps(frame_time: float) -> float:
    """The rate a frame time was written for: ``k`` when ``frame_time`` rounds
    ``1/k`` (k whole) to within 1e-4 relative, else ``1 / frame_time``.

    ``nominal_fps(0.008333) == 120.0``; ``nominal_fps(1 / 29.97)`` is 29.97.
    """
    ft = positive_number(frame_time, "frame_time", unit=" s")
    k = round(1.0 / ft)
    if k >= 1 and abs(ft * k - 1.0) <= _NOMINAL_TOLERANCE:
        return float(k)
    return 1.0 / ft


def check_fps(fps: object) -> float:
    """``fps`` as a float in [MIN_FPS, MAX_FPS]; else ``ParameterError`` naming it, with its value."""
    if isinstance(fps, bool):
        raise ParameterError(f"fps must be a number in [{MIN_FPS:g}, {MAX_FPS:g}], got {fps!r}", parameter="fps")
    value = positive_number(fps, "fps")
    if not MIN_FPS <= value <= MAX_FPS:
        raise ParameterError(f"fps must be in [{MIN_FPS:g}, {MAX_FPS:g}] frames per second, got {fps!r}",
                             parameter="fps")
    return value


@dataclass(frozen=True)
class FrameRateChange:
    """Where the output frames of a frame-rate change stand (a plan: no data).

    ``n_frames``, ``frame_time`` describe the input (``frame_time`` as
    written); ``input_fps`` is its nominal rate (:func:`nominal_fps`);
    ``fps`` the output rate. Build it with :func:`plan_frame_rate`.
    """

    n_frames: int
    frame_time: float
    input_fps: float
    fps: float

    @property
    def duration_s(self) -> float:
        """The input's duration, ``n_frames / input_fps``, s."""
        return self.n_frames / self.input_fps

    @property
    def n_frames_out(self) -> int:
        """``max(1, round(duration_s · fps))``."""
        return max(1, int(round(self.n_frames * self.fps / self.input_fps)))

    @property
    def duration_s_out(self) -> float:
        """``n_frames_out / fps``, s: within half an output frame of ``duration_s``."""
        return self.n_frames_out / self.fps

    @property
    def same_rate(self) -> bool:
        """True when the output rate is the input's nominal rate: the data pass unchanged."""
        return self.fps == self.input_fps

    def positions(self) -> np.ndarray:
        """Each output frame's instant in input frames, ``j · input_fps / fps``
        [shape=(n_frames_out,)]; whole numbers where an output frame is an input frame."""
        pos = np.arange(self.n_frames_out) * (self.input_fps / self.fps)
        whole = np.round(pos)
        return np.where(np.abs(pos - whole) <= _ON_FRAME, whole, pos)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary, for reports."""
        return {
            "input_fps": self.input_fps,
            "input_frame_time": self.frame_time,
            "fps": self.fps,
            "frame_time": 1.0 / self.fps,
            "n_frames_in": self.n_frames,
            "n_frames": self.n_frames_out,
            "duration_s_in": self.duration_s,
            "duration_s": self.duration_s_out,
            "method": ("same rate: data unchanged" if self.same_rate else
                       "rotations: cubic Hermite on the rotation group per joint; other channels: cubic spline"),
        }


def plan_frame_rate(motion: Motion, *, fps: float) -> FrameRateChange:
    """The frame-rate change of ``motion`` to ``fps`` (frames per second), before any work.

    Raises ``ParameterError`` (``parameter="fps"``) for an fps that is not a
    finite number in [1, 1000].
    """
    rate = check_fps(fps)
    return FrameRateChange(n_frames=motion.n_frames, frame_time=motion.frame_time,
                           input_fps=nominal_fps(motion.frame_time), fps=rate)


def resample_frame_rate(motion: Motion, *, fps: float) -> Motion:
    """``motion`` sampled at ``fps`` frames per second, over the same duration.

    Parameters
    ----------
    motion : Motion [data shape=(n_channels, n_frames)]
    fps : float, keyword-only, the output rate in [1, 1000] frames per second

    Returns
    -------
    Motion [data shape=(n_channels, n_frames_out)], the same channels and
    skeleton, ``frame_time = 1 / fps``, ``n_frames_out = max(1,
    round(duration_s · fps))`` (see the module docstring for the instants,
    the last frame and the nominal input rate). Rotation channels are Euler
    degrees in each joint's own order, on the branch nearest the input.
    Frames at instants the input has are the input's frames, exactly.

    Raises
    ------
    ParameterError
        ``fps`` not a finite number in [1, 1000] (``parameter="fps"``).
    """
    plan = plan_frame_rate(motion, fps=fps)
    frame_time = 1.0 / plan.fps
    if plan.same_rate:
        return motion.with_data(motion.data, frame_time=frame_time)
    pos = plan.positions()
    n_in = motion.n_frames
    if n_in == 1:
        return motion.with_data(np.repeat(motion.data, pos.size, axis=1), frame_time=frame_time)
    # A shared instant is the input's own frame: copied, so 120 → 30 is exact
    # decimation (and costs no rotation maths at all).
    on_frame = pos == np.round(pos)
    out = np.empty((motion.n_channels, pos.size))
    out[:, on_frame] = motion.data[:, pos[on_frame].astype(np.intp)]
    between = ~on_frame
    if between.any():
        out[:, between] = _between_frames(motion, pos[between])
    return motion.with_data(out, frame_time=frame_time)


def _between_frames(motion: Motion, pos: np.ndarray) -> np.ndarray:
    """The motion at input-frame positions ``pos`` (none whole) [shape=(n_channels, pos.size)]."""
    n_in = motion.n_frames
    # Each position as input segment ``lo`` (frames lo, lo+1) and the fraction
    # ``u`` along it; past the last frame, u > 1 on the last segment continues it.
    lo = np.minimum(np.floor(pos).astype(np.intp), n_in - 2)
    u = pos - lo
    out = np.empty((motion.n_channels, pos.size))
    rows = rotation_rows(motion.channels)
    others = np.setdiff1d(np.arange(motion.n_channels), rows)
    if others.size:
        out[others] = _spline(motion.data[others], pos)
    if rows.size:
        # Only the input frames the segments need (and their neighbours), as rotations.
        needed = np.unique(np.clip(np.concatenate([lo - 1, lo, lo + 1, lo + 2]), 0, n_in - 1))
        ends = Motion(motion.data[:, needed], motion.channels, motion.frame_time)
        quats = _cubic_on_group(euler_to_quaternions(ends), needed, lo, u, n_in)
        nearest = np.minimum(np.round(pos).astype(np.intp), n_in - 1)
        out = quaternions_to_euler(quats, motion, data=out, reference=motion.data[:, nearest])
    return out


def _spline(data: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Rows of ``data`` through a cubic spline over input frame indices, at ``pos``;
    past the last frame, the last velocity."""
    n_in = data.shape[1]
    spline = CubicSpline(np.arange(n_in, dtype=np.float64), data, axis=1)
    last = float(n_in - 1)
    inside = pos <= last
    out = np.empty((data.shape[0], pos.size))
    out[:, inside] = spline(pos[inside])
    if not inside.all():
        step = data[:, -1] - data[:, -2]
        out[:, ~inside] = data[:, -1:] + step[:, None] * (pos[~inside] - last)
    return out


def _cubic_on_group(quaternions: dict[str, np.ndarray], frames: np.ndarray, lo: np.ndarray,
                    u: np.ndarray, n_in: int) -> dict[str, np.ndarray]:
    """Every joint's rotation at input position ``lo + u``: a cubic Hermite curve on
    the rotation group (Catmull-Rom), all joints in one set of scipy calls.

    On segment (lo, lo+1), ``R(u) = R_lo · exp(h(u))`` with ``h`` the cubic
    through 0 and ``d = log(R_lo⁻¹ R_lo+1)`` whose slopes at the ends are the
    mean of the neighbouring steps (central differences of the angular
    velocity; the end slope is taken in R_lo's frame, exact to first order in
    the step). So it passes through every input rotation with no kink in the
    angular velocity, the smooth path that scipy's ``RotationSpline`` gives
    (C² there, ~60 ms per joint on 2400 frames) at the cost of a few array
    calls. Past the last frame (u > 1) it continues the last step:
    ``h = u · d``. ``quaternions[joint]`` holds the rotations of input frames
    ``frames`` (sorted), which must include lo-1 .. lo+2 where they exist.
    """
    names = list(quaternions)
    stack = np.stack([quaternions[n] for n in names])  # (n_joints, n_given, 4)
    n_joints, n_given = stack.shape[:2]
    given = Rotation.from_quat(stack.reshape(-1, 4))
    # The step from each given frame to the next given one (used only where that
    # next one is the next input frame): one scipy call for every joint and frame.
    this = np.arange(n_joints * n_given).reshape(n_joints, n_given)
    steps = (given[this[:, :-1].ravel()].inv() * given[this[:, 1:].ravel()]).as_rotvec()
    steps = steps.reshape(n_joints, n_given - 1, 3)  # the shortest arc, |angle| ≤ π

    k = np.searchsorted(frames, lo)  # frames[k] == lo, frames[k + 1] == lo + 1
    step = steps[:, k]
    before = np.where((lo >= 1)[None, :, None], steps[:, np.maximum(k - 1, 0)], step)
    after = np.where((lo + 2 <= n_in - 1)[None, :, None], steps[:, np.minimum(k + 1, n_given - 2)], step)
    v = u[None, :, None]
    h = ((3 - 2 * v) * v * v) * step + (v * (v - 1) ** 2) * 0.5 * (before + step) \
        + (v * v * (v - 1)) * 0.5 * (step + after)
    h = np.where(v > 1, v * step, h)
    start = given[this[:, k].ravel()]
    rotations = (start * Rotation.from_rotvec(h.reshape(-1, 3))).as_quat().reshape(n_joints, u.size, 4)
    return {name: rotations[k] for k, name in enumerate(names)}
