"""The motion model: a skeleton, channels × frames of float64, a frame time.

A motion signal (paper §2) is f: R → R^n; here it is sampled, with time on the
last axis: ``data`` has shape (n_channels, n_frames). Channel ``i`` is named
``"<Joint>.<Channel>"`` (``"Hips.Xposition"``), unique within the motion.

The frame time is kept exactly as the source gave it (``0.0083333`` stays
``0.0083333``; it is never rounded to an integer fps).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Iterable, Sequence

import numpy as np

from ._checks import VALUE_LIMIT, check_finite_frames, positive_number
from .errors import MotionValidationError

__all__ = [
    "Joint", "Skeleton", "Motion", "ROTATION_CHANNELS", "POSITION_CHANNELS", "FRAME_TIME_RANGE",
    "VALUE_LIMIT", "check_frame_time",
]

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")

#: Seconds per frame a motion may have: 1 µs (1 MHz) to one hour. Inside it,
#: fps, durations and frequencies stay ordinary floats; a frame time of 1e-300
#: made fps 1e300 and retime's splines non-finite (issue 15).
FRAME_TIME_RANGE = (1e-6, 3600.0)


def check_frame_time(frame_time: float, *, what: str = "frame_time") -> None:
    """Raise ``MotionValidationError`` unless ``frame_time`` (s) is in :data:`FRAME_TIME_RANGE`."""
    lo, hi = FRAME_TIME_RANGE
    if not lo <= frame_time <= hi:
        raise MotionValidationError(
            f"{what} {frame_time!r} s is outside [{lo:g}, {hi:g}] s (fps {1 / hi:.3g} to {1 / lo:g})",
            field="frame_time",
        )


@dataclass(frozen=True)
class Joint:
    """One joint of a BVH hierarchy.

    ``parent`` is the index of the parent joint in ``Skeleton.joints`` (None for
    a ROOT). ``channels`` is the joint's channel list in file order
    (``("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
    "Yrotation")``). ``end_site`` is the End Site offset, or None when the
    joint has none (a leaf may carry channels and no End Site).
    """

    name: str
    parent: int | None
    offset: tuple[float, float, float]
    channels: tuple[str, ...]
    end_site: tuple[float, float, float] | None = None

    @property
    def rotation_order(self) -> str:
        """The joint's Euler order as its rotation channels are listed, e.g. ``"ZXY"``."""
        return "".join(c[0] for c in self.channels if c in ROTATION_CHANNELS)

    @property
    def position_channels(self) -> tuple[str, ...]:
        return tuple(c for c in self.channels if c in POSITION_CHANNELS)


@dataclass(frozen=True)
class Skeleton:
    """Joints in depth-first file order; several ROOT hierarchies are allowed."""

    joints: tuple[Joint, ...]

    @cached_property
    def roots(self) -> tuple[int, ...]:
        # Once per skeleton (it is immutable): every retime splits the root.
        return tuple(i for i, j in enumerate(self.joints) if j.parent is None)

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_end_sites(self) -> int:
        return sum(j.end_site is not None for j in self.joints)

    def channel_names(self) -> tuple[str, ...]:
        """``"<Joint>.<Channel>"`` for every channel, in file (column) order."""
        return self._channel_names

    @cached_property
    def _channel_names(self) -> tuple[str, ...]:
        # Built once per skeleton (it is immutable): every Motion checks its
        # channels against them, and a retimed motion is one more Motion.
        return tuple(f"{j.name}.{c}" for j in self.joints for c in j.channels)

    def joint_index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise MotionValidationError(f"no joint named {name!r} in the skeleton", field="skeleton")

    def children(self, index: int) -> tuple[int, ...]:
        return tuple(i for i, j in enumerate(self.joints) if j.parent == index)


def _as_data(data: object) -> np.ndarray:
    if (
        isinstance(data, np.ndarray)
        and data.dtype == np.float64
        and not data.flags.writeable
        and data.flags.c_contiguous
        and (data.base is None or (isinstance(data.base, np.ndarray) and not data.base.flags.writeable))
    ):
        # Already a read-only float64 block (a parsed file, another motion's
        # data): share it rather than double the memory. Nobody can write
        # through it, and we never do.
        array = data
    else:
        array = _copy_data(data)
    return _check_data(array)


def _copy_data(data: object) -> np.ndarray:
    try:
        return np.array(data, dtype=np.float64, copy=True, order="C")
    except (TypeError, ValueError) as exc:
        raise MotionValidationError(f"data is not a numeric array: {exc}", field="data") from None


def _check_data(array: np.ndarray) -> np.ndarray:
    if array.ndim != 2:
        raise MotionValidationError(
            f"data must have shape (n_channels, n_frames); got {array.ndim} dimension(s)",
            field="data",
        )
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise MotionValidationError(
            f"the motion is empty: shape {array.shape} (need ≥ 1 channel and ≥ 1 frame)",
            field="data",
        )
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Motion:
    """A motion: ``data`` (n_channels, n_frames) float64, read-only.

    Parameters
    ----------
    data : array_like [shape=(n_channels, n_frames)]
    channels : sequence of str, unique, one per row of ``data``
    frame_time : float, seconds per frame, > 0 (kept exactly as given)
    skeleton : Skeleton or None; when given, its channel names must equal
        ``channels`` in order (so the motion can be written back as BVH).
    source_precision : int or None; the number of decimals the source text
        used, when known (lets an unchanged motion be written as it came).

    ``data`` is copied into a read-only float64 C-ordered array, except when
    it already is one (read-only, owning its memory or viewing a read-only
    array): then it is shared, so ``with_data(other.data)`` and the BVH reader
    cost no copy. (Additive to the original contract: nothing can write
    through either reference.)
    """

    data: np.ndarray
    channels: tuple[str, ...]
    frame_time: float
    skeleton: Skeleton | None = None
    source_precision: int | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        data = _as_data(self.data)
        object.__setattr__(self, "data", data)
        channels = tuple(map(str, self.channels))
        object.__setattr__(self, "channels", channels)
        if len(channels) != data.shape[0]:
            raise MotionValidationError(
                f"{len(channels)} channel names for {data.shape[0]} data rows", field="channels"
            )
        if len(set(channels)) != len(channels):
            # (One set in C for the usual case; the loop only to name the duplicate.)
            seen: set[str] = set()
            for name in channels:
                if name in seen:
                    raise MotionValidationError(f"duplicate channel name {name!r}", field="channels")
                seen.add(name)
        # Every sample finite and within ±VALUE_LIMIT, named by channel and frame.
        check_finite_frames(data, channels=channels)
        frame_time = positive_number(self.frame_time, "frame_time", unit=" s", error=MotionValidationError)
        check_frame_time(frame_time)
        object.__setattr__(self, "frame_time", frame_time)
        if self.skeleton is not None and self.skeleton.channel_names() != channels:
            raise MotionValidationError(
                "the skeleton's channels do not match the motion's channels", field="skeleton"
            )

    # -- derived quantities -------------------------------------------------
    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def n_channels(self) -> int:
        return self.data.shape[0]

    @property
    def n_frames(self) -> int:
        return self.data.shape[1]

    @property
    def duration_s(self) -> float:
        """n_frames × frame_time (the span the samples cover)."""
        return self.n_frames * self.frame_time

    # -- construction helpers ------------------------------------------------
    @classmethod
    def from_fps(
        cls, data: object, channels: Iterable[str], *, fps: float, skeleton: Skeleton | None = None
    ) -> "Motion":
        fps = positive_number(fps, "fps", error=MotionValidationError)
        return cls(data=data, channels=tuple(channels), frame_time=1.0 / fps, skeleton=skeleton)

    def with_data(self, data: object, *, frame_time: float | None = None) -> "Motion":
        """The same skeleton and channels with new data (any number of frames)."""
        return Motion(
            data=data,
            channels=self.channels,
            frame_time=self.frame_time if frame_time is None else frame_time,
            skeleton=self.skeleton,
        )

    def channel_index(self, name: str) -> int:
        try:
            return self.channels.index(name)
        except ValueError:
            raise MotionValidationError(f"no channel named {name!r}", field="channels") from None

    def channel_indices(self, names: Sequence[str]) -> list[int]:
        return [self.channel_index(n) for n in names]
