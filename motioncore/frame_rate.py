"""A motion at another frame rate: the same duration, gait and poses, sampled anew.

The output samples the same motion at the instants ``j / fps`` (a change of
sampling, not a retime): duration, root speed and turning, the cycle in
seconds and the poses are kept; only the number of frames changes.

- Input frame ``i`` stands at ``i / input_fps``, ``input_fps`` the nominal rate
  (:func:`nominal_fps`: a frame time within 1e-4 relative of ``1/k``, k whole,
  is ``1/k``). The output has ``n_frames_out = max(1, round(duration_s · fps))``
  frames, ``duration_s = n_frames / input_fps``; instants past the last input
  frame continue the last step.
- Rotations: per joint, a cubic Hermite curve on the rotation group
  (Catmull-Rom, :func:`_cubic_on_group`), written back in the joint's Euler
  order on the branch nearest the input. Other channels: a cubic spline.
  An output instant that is an input instant copies the input frame.
- End segments that are not the motion (a bind pose frame 0, a pose held
  after a capture reset: :mod:`motioncore.clip_ends`) are resampled apart, as
  the retime keeps them (:meth:`ClipEnds.out_lengths`): a one-frame outlier
  stays its one frame, a held pose is held for its share of the output by
  nearest frame, and the motion between is resampled on its own instants, so
  no output frame stands between the motion and a segment (the jump stays one
  jump). ``ends="find"`` (the default) looks for them with the retime's rule.
- A loop (``loop=True``) is one period played end to start: its
  ``n_frames_out`` output frames are equal steps around that period, output
  frame ``j`` at input position ``j · n_frames / n_frames_out``, so the step
  from the last output frame back to the first is one output step too (an
  open clip's instants would leave the seam 0.5–1.5 steps long when the rate
  ratio does not divide the loop's frame count). Where every such position is
  a whole frame (a 444-frame loop at 120 → 30 fps) the frames are copied;
  between the last frame and the wrap, every joint interpolates towards the
  loop's first frame, the root's height and tilt too, while the root's heading
  and ground position (it travels and turns from pass to pass) continue its
  last step. A loop has no end segments.
- ``fps`` lies in [:data:`MIN_FPS`, :data:`MAX_FPS`] = [1, 1000] frames per second.
- Data (n_channels, n_frames) in, (n_channels, n_frames_out) out; the input Motion is never modified.

Why these choices (slerp and ``RotationSpline`` measured against this curve,
no low-pass filter, the nominal rate, the range): docs/notes/frame_rate.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from ._checks import positive_number
from .clip_ends import ClipEnds, find_clip_ends, held_frames
from .errors import ParameterError
from .motion import Motion
from .pose_signals import next_pass_start, to_pose_signals
from .rotations import euler_to_quaternions, quaternions_to_euler, rotation_rows

__all__ = ["MIN_FPS", "MAX_FPS", "FIND", "FrameRateChange", "check_fps", "plan_frame_rate", "resample_frame_rate",
           "apply_frame_rate", "nominal_fps"]

MIN_FPS = 1.0
MAX_FPS = 1000.0

# A frame time this close (relative) to 1/k, k whole, is read as 1/k (docs/notes/frame_rate.md).
_NOMINAL_TOLERANCE = 1e-4
# Output positions (in input frames) this close to a whole frame are that frame.
_ON_FRAME = 1e-9

#: ``ends=FIND``: look for the motion's end segments (motioncore.clip_ends).
FIND: Literal["find"] = "find"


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
    ``fps`` the output rate; ``ends`` the end segments resampled apart (None:
    the motion is resampled whole); ``loop``: the motion is a loop, sampled
    in equal steps around its period (module docstring). Build it with
    :func:`plan_frame_rate`.
    """

    n_frames: int
    frame_time: float
    input_fps: float
    fps: float
    ends: ClipEnds | None = None
    loop: bool = False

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

    def positions(self, n: int | None = None) -> np.ndarray:
        """Each output frame's instant in input frames, ``j · input_fps / fps``
        [shape=(n,)], ``n`` = ``n_frames_out`` unless given; whole numbers where
        an output frame is an input frame. A loop's: ``j · n_frames / n_frames_out``,
        equal steps around its period."""
        step = self.n_frames / self.n_frames_out if self.loop else self.input_fps / self.fps
        pos = np.arange(self.n_frames_out if n is None else n) * step
        whole = np.round(pos)
        return np.where(np.abs(pos - whole) <= _ON_FRAME, whole, pos)

    def end_lengths(self) -> tuple[int, int, int] | None:
        """Output frames of the head segment, the motion and the tail segment
        (``ends.out_lengths``), or None when the motion is resampled whole (no
        ends, or too few output frames to keep them apart)."""
        if self.ends is None or self.same_rate:
            return None
        head, tail = self.ends.out_lengths(self.n_frames_out)
        inner = self.n_frames_out - head - tail
        return (head, inner, tail) if inner >= 1 else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary, for reports.

        ``input_fps`` here is the nominal rate the Frame Time was written for
        (120 for ``0.0083333``). The service's answer renames it
        ``nominal_input_fps`` and gives as its ``input_fps`` 1 / Frame Time
        (120.00048), with ``duration_s_in`` as that Frame Time reads
        (``service.operations.frame_rate_fields``).
        """
        return {
            "input_fps": self.input_fps,
            "input_frame_time": self.frame_time,
            "fps": self.fps,
            "frame_time": 1.0 / self.fps,
            "n_frames_in": self.n_frames,
            "n_frames": self.n_frames_out,
            "duration_s_in": self.duration_s,
            "duration_s": self.duration_s_out,
            "method": self._method_words(),
        }

    def _method_words(self) -> str:
        if self.same_rate:
            return "same rate: data unchanged"
        if self.loop:
            return _loop_words(self.positions(), self.n_frames)
        lengths = self.end_lengths()
        if lengths is None:
            return _sampling_words(self.positions(), self.n_frames, self.input_fps / self.fps)
        assert self.ends is not None
        head, inner, tail = lengths
        words = _sampling_words(self.positions(inner), self.ends.stop - self.ends.first, self.input_fps / self.fps)
        segments = iter(self.ends.segments())  # the head's words first, then the tail's
        apart = []
        for kind, k, end in ((self.ends.head, head, "first"), (self.ends.tail, tail, "last")):
            if kind is not None:
                apart.append(f"{next(segments)}: " + (f"kept as the {end} frame" if kind == "outlier"
                                                      else f"held for the {end} {k} frames (nearest input frame)"))
        return (f"{words}, over the motion between its end segments (frames {self.ends.first}…"
                f"{self.ends.stop - 1}: {inner} frames, from its own first frame); " + "; ".join(apart))


def plan_frame_rate(motion: Motion, *, fps: float,
                    ends: ClipEnds | None | Literal["find"] = FIND, loop: bool = False) -> FrameRateChange:
    """The frame-rate change of ``motion`` to ``fps`` (frames per second).

    ``loop``: ``motion`` is a loop (its last frame leads to its first): its
    output frames are equal steps around its period and ``ends`` is not used
    (a loop has none).

    ``ends``: the motion's end segments (:class:`ClipEnds` over its frames, as
    ``RetimeResult.ends`` gives them for a retime's output), None (resample it
    whole), or ``"find"`` (default): find them (:func:`find_clip_ends` on the
    motion's continuous signals: a few ms, only when the rate changes).

    Raises ``ParameterError`` (``parameter="fps"``) for an fps that is not a
    finite number in [1, 1000], (``parameter="motion"``) for anything but a
    Motion, and (``parameter="ends"``) for ends of another number of frames.
    """
    if not isinstance(motion, Motion):  # an array has no frame time to keep
        raise ParameterError(f"a frame-rate change needs a Motion, got {type(motion).__name__}",
                             parameter="motion")
    rate = check_fps(fps)
    if not isinstance(loop, (bool, np.bool_)):
        raise ParameterError(f"loop must be true or false, got {loop!r}", parameter="loop")
    plan = FrameRateChange(n_frames=motion.n_frames, frame_time=motion.frame_time,
                           input_fps=nominal_fps(motion.frame_time), fps=rate, loop=bool(loop))
    if plan.same_rate or ends is None or plan.loop:
        return plan
    if isinstance(ends, str):
        if ends != FIND:
            raise ParameterError(f"ends must be a ClipEnds, None or 'find', got {ends!r}", parameter="ends")
        ends = _found_ends(motion)
    elif not isinstance(ends, ClipEnds) or ends.n_frames != motion.n_frames:
        raise ParameterError(f"ends must be the ClipEnds of this motion's {motion.n_frames} frames, "
                             f"got {ends!r}", parameter="ends")
    return FrameRateChange(plan.n_frames, plan.frame_time, plan.input_fps, plan.fps, ends=ends)


def _found_ends(motion: Motion) -> ClipEnds | None:
    """The motion's end segments by the retime's rule (None: none, or too few frames)."""
    if motion.n_frames < 2:
        return None
    x, pose = to_pose_signals(motion.data, motion.channels, fps=motion.fps)
    return find_clip_ends(x, pose)


def resample_frame_rate(motion: Motion, *, fps: float,
                        ends: ClipEnds | None | Literal["find"] = FIND, loop: bool = False) -> Motion:
    """``motion`` sampled at ``fps`` frames per second, over the same duration.

    Parameters
    ----------
    motion : Motion [data shape=(n_channels, n_frames)]
    fps : float, keyword-only, the output rate in [1, 1000] frames per second
    ends : the end segments to resample apart (:func:`plan_frame_rate`):
        ``"find"`` (default) finds them, None resamples the motion whole
    loop : bool, keyword-only: ``motion`` is a loop, sampled in equal steps
        around its period (module docstring; ``ends`` is then not used)

    Returns
    -------
    Motion [data shape=(n_channels, n_frames_out)], the same channels and
    skeleton, ``frame_time = 1 / fps``, ``n_frames_out = max(1,
    round(duration_s · fps))`` (the module docstring: the instants, the last
    frame and the nominal input rate). Rotation channels are Euler
    degrees in each joint's own order, on the branch nearest the input.
    Frames at instants the input has are the input's frames, exactly.
    With end segments: those kept apart (module docstring), the motion between
    sampled from its own first frame.

    Raises
    ------
    ParameterError
        ``fps`` not a finite number in [1, 1000] (``parameter="fps"``); ``ends``
        not this motion's (``parameter="ends"``).
    """
    return apply_frame_rate(motion, plan_frame_rate(motion, fps=fps, ends=ends, loop=loop))


def apply_frame_rate(motion: Motion, plan: FrameRateChange) -> Motion:
    """``motion`` resampled as ``plan`` (:func:`plan_frame_rate` of this very
    motion) says: :func:`resample_frame_rate` without planning again. Raises
    ``ParameterError`` (``parameter="plan"``) for a plan of another length or frame time."""
    if (plan.n_frames, plan.frame_time) != (motion.n_frames, motion.frame_time):
        raise ParameterError(f"the plan is for {plan.n_frames} frames of {plan.frame_time:g} s, the motion has "
                             f"{motion.n_frames} of {motion.frame_time:g} s (plan_frame_rate(motion, ...))",
                             parameter="plan")
    frame_time = 1.0 / plan.fps
    if plan.same_rate:
        return motion.with_data(motion.data, frame_time=frame_time)
    if plan.loop:
        return motion.with_data(_sampled_loop(motion, plan.positions()), frame_time=frame_time)
    lengths = plan.end_lengths()
    if lengths is None:
        return motion.with_data(_sampled(motion, plan.positions()), frame_time=frame_time)
    assert plan.ends is not None
    head, inner, tail = lengths
    first, stop = plan.ends.first, plan.ends.stop
    data = motion.data
    between = Motion(data[:, first:stop], motion.channels, motion.frame_time)
    parts = [held_frames(data[:, :first], head), _sampled(between, plan.positions(inner)),
             held_frames(data[:, stop:], tail)]
    return motion.with_data(np.concatenate(parts, axis=1), frame_time=frame_time)


def _sampled_loop(motion: Motion, pos: np.ndarray) -> np.ndarray:
    """The loop ``motion`` at input-frame positions ``pos`` in [0, n_frames)
    [shape=(n_channels, pos.size)]: past its last frame the curves head for its
    next pass's first frame (:func:`motioncore.pose_signals.next_pass_start`,
    two frames appended: a cubic needs both neighbours): every joint for the
    first frame's pose, the root's height and tilt too; its heading and ground
    position continue its last step (from pass to pass it travels and turns)."""
    n_in = motion.n_frames
    if n_in < 2 or _on_input_frames(pos, n_in).all():
        return _sampled(motion, pos)
    data = motion.data
    circle = Motion(np.concatenate([data, next_pass_start(data, motion.channels)], axis=1),
                    motion.channels, motion.frame_time)
    return _sampled(circle, pos)


def _loop_words(pos: np.ndarray, n_in: int) -> str:
    """What :func:`_sampled_loop` does at ``pos`` on a loop of ``n_in`` frames, in words."""
    n_out = pos.size
    return (f"a loop: its {n_out} output frames are equal steps around its period of {n_in} input "
            f"frames ({n_in / n_out:.4g} input frames each, the last back to the first included): "
            + _sampling_words(pos, n_in, n_in / n_out, past_end=(
                " towards the loop's first frame after its last (the root's heading and ground "
                "position: its last step continued)")))


def _on_input_frames(pos: np.ndarray, n_in: int) -> np.ndarray:
    """Which output positions are input frames (copied by :func:`_sampled`)."""
    return (pos == np.round(pos)) & (pos <= n_in - 1)


def _ordinal(k: int) -> str:
    return f"{k}{'th' if 10 <= k % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(k % 10, 'th')}"


def _sampling_words(pos: np.ndarray, n_in: int, step: float, past_end: str = "") -> str:
    """What :func:`_sampled` does at ``pos`` on ``n_in`` input frames, in words
    (``step``: input frames per output frame; ``past_end``: where the curves
    head after the last frame, when it differs): say what ran."""
    if n_in == 1:
        return "the input's one frame, repeated"
    copied = int(_on_input_frames(pos, n_in).sum())
    if copied == pos.size:
        every = f" (every {_ordinal(round(step))})" if step > 1 and step == round(step) else ""
        return f"every output frame is an input frame{every}, copied: nothing interpolated"
    words = "rotations: cubic Hermite on the rotation group per joint; other channels: cubic spline"
    return words + past_end + (f" ({copied} of {pos.size} output frames are input frames, copied)"
                               if copied else "")


def _sampled(motion: Motion, pos: np.ndarray) -> np.ndarray:
    """The motion at input-frame positions ``pos`` [shape=(n_channels, pos.size)]."""
    n_in = motion.n_frames
    if n_in == 1:
        return np.repeat(motion.data, pos.size, axis=1)
    # A shared instant is the input's own frame: copied, so 120 → 30 is exact
    # decimation (and costs no rotation maths at all). Past the last frame (the
    # motion between end segments can be asked for a frame more than it holds),
    # the last step continues.
    on_frame = _on_input_frames(pos, n_in)
    out = np.empty((motion.n_channels, pos.size))
    out[:, on_frame] = motion.data[:, pos[on_frame].astype(np.intp)]
    between = ~on_frame
    if between.any():
        out[:, between] = _between_frames(motion, pos[between])
    return out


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

    On segment (lo, lo+1), ``R(u) = R_lo · exp(h(u))``, ``h`` the cubic from 0
    to ``d = log(R_lo⁻¹ R_lo+1)`` with the neighbouring steps' mean as its end
    slopes (taken in R_lo's frame: exact to first order in the step). Past the
    last frame (u > 1), ``h = u · d``. ``quaternions[joint]`` (n_given, 4)
    holds the rotations of input frames ``frames`` (sorted), which must
    include lo-1 .. lo+2 where they exist; ``lo``, ``u`` (n_out,).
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
