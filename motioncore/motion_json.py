"""The JSON form of a motion: ``motion_to_json`` and ``motion_from_json``.

The form (channel-major, one row per channel, time along each row)::

    {
      "fps": 120.0,
      "frame_time": 0.0083333,          # optional; must agree with fps when both are given
      "channels": ["Hips.Xposition", ...],
      "data": [[...n_frames numbers...], ...],
      "skeleton": {                      # optional: lets the motion go back to BVH
        "joints": [{"name": "Hips", "parent": null, "offset": [0, 0, 0],
                    "channels": ["Xposition", ...], "end_site": null}, ...]
      }
    }

``frame_time`` is written beside ``fps`` because ``1 / (1 / 0.0083333)`` need
not be ``0.0083333`` again; reading prefers it so the exact frame time survives.
When both are given they must agree to ``FPS_FRAME_TIME_TOLERANCE`` (relative):
a contradiction is refused, naming both, rather than one silently winning.

``motion_from_json`` takes the *parsed* JSON (a dict) and raises
:class:`~motioncore.errors.MotionValidationError` whose ``field`` names the
offending member; it never lets a KeyError, IndexError or TypeError escape.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import MotionValidationError
from ._checks import VALUE_LIMIT
from .motion import FRAME_TIME_RANGE, POSITION_CHANNELS, ROTATION_CHANNELS, Joint, Motion, Skeleton

__all__ = ["motion_to_json", "motion_from_json", "skeleton_to_json", "skeleton_from_json"]

_CHANNEL_KINDS = frozenset(POSITION_CHANNELS + ROTATION_CHANNELS)


def skeleton_to_json(skeleton: Skeleton) -> dict[str, Any]:
    """``{"joints": [...]}`` with parents by name (null for a ROOT)."""
    joints = skeleton.joints
    return {
        "joints": [
            {
                "name": j.name,
                "parent": None if j.parent is None else joints[j.parent].name,
                "offset": [float(v) for v in j.offset],
                "channels": list(j.channels),
                "end_site": None if j.end_site is None else [float(v) for v in j.end_site],
            }
            for j in joints
        ]
    }


def motion_to_json(motion: Motion) -> dict[str, Any]:
    """The JSON form of ``motion`` (a dict ready for ``json.dumps``/orjson).

    ``data`` is a list of ``n_channels`` lists of ``n_frames`` floats.
    """
    out: dict[str, Any] = {
        "fps": motion.fps,
        "frame_time": motion.frame_time,
        "channels": list(motion.channels),
        "data": motion.data.tolist(),
    }
    if motion.skeleton is not None:
        out["skeleton"] = skeleton_to_json(motion.skeleton)
    return out


def _number(value: object, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MotionValidationError(
            f"{field} must be a number, got {type(value).__name__} {value!r:.40}", field=field
        )
    try:
        number = float(value)
    except OverflowError:
        raise MotionValidationError(f"{field} is out of range: {value!r:.40}", field=field) from None
    if not math.isfinite(number):
        raise MotionValidationError(f"{field} must be finite, got {number!r}", field=field)
    return number


def _offset(value: object, field: str) -> tuple[float, float, float]:
    """A joint's OFFSET or End Site: 3 finite numbers within ±VALUE_LIMIT, as the
    BVH parser bounds OFFSETs and every sample is (forward kinematics overflows on
    offsets from ~1e154: the pose report would read nan)."""
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise MotionValidationError(f"{field} must be a list of 3 numbers, got {value!r:.60}", field=field)
    numbers = tuple(_number(v, field) for v in value)
    if not all(abs(v) <= VALUE_LIMIT for v in numbers):
        raise MotionValidationError(f"{field} is {list(numbers)!r:.80}: each must be within "
                                    f"±{VALUE_LIMIT:g} (the rig's length unit)", field=field)
    return numbers  # type: ignore[return-value]


def skeleton_from_json(obj: object) -> Skeleton:
    """Inverse of :func:`skeleton_to_json`; parents must come before children."""
    if not isinstance(obj, dict) or not isinstance(obj.get("joints"), list):
        raise MotionValidationError(
            'skeleton must be an object {"joints": [...]}', field="skeleton"
        )
    entries = obj["joints"]
    if not entries:
        raise MotionValidationError("skeleton.joints is empty", field="skeleton.joints")
    index_of: dict[str, int] = {}
    joints: list[Joint] = []
    for i, entry in enumerate(entries):
        where = f"skeleton.joints[{i}]"
        if not isinstance(entry, dict):
            raise MotionValidationError(f"{where} must be an object", field=where)
        name = entry.get("name")
        if not isinstance(name, str) or not name.strip():
            raise MotionValidationError(f"{where}.name must be a non-empty string", field=f"{where}.name")
        if name in index_of:
            raise MotionValidationError(f"duplicate joint name {name!r}", field=f"{where}.name")
        parent_name = entry.get("parent")
        if parent_name is None:
            parent = None
        elif isinstance(parent_name, str) and parent_name in index_of:
            parent = index_of[parent_name]
        else:
            raise MotionValidationError(
                f"{where}.parent {parent_name!r} is not a joint listed before it (or null)",
                field=f"{where}.parent",
            )
        offset = _offset(entry.get("offset"), f"{where}.offset")
        channels = entry.get("channels", [])
        if not isinstance(channels, list) or not all(
            isinstance(c, str) and c in _CHANNEL_KINDS for c in channels
        ):
            raise MotionValidationError(
                f"{where}.channels must list names among {sorted(_CHANNEL_KINDS)}, got {channels!r:.80}",
                field=f"{where}.channels",
            )
        if len(set(channels)) != len(channels):
            raise MotionValidationError(f"{where}.channels repeats a channel", field=f"{where}.channels")
        end_site_value = entry.get("end_site")
        end_site = None if end_site_value is None else _offset(end_site_value, f"{where}.end_site")
        index_of[name] = i
        joints.append(Joint(name=name, parent=parent, offset=offset, channels=tuple(channels), end_site=end_site))
    return Skeleton(tuple(joints))


def _data(value: object, n_channels: int) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise MotionValidationError("data must be a non-empty list of rows (one per channel)", field="data")
    if len(value) != n_channels:
        raise MotionValidationError(
            f"data has {len(value)} rows for {n_channels} channels", field="data"
        )
    n_frames = None
    for i, row in enumerate(value):
        if not isinstance(row, list):
            raise MotionValidationError(
                f"data[{i}] must be a list of numbers, got {type(row).__name__}", field="data"
            )
        if n_frames is None:
            n_frames = len(row)
        elif len(row) != n_frames:
            raise MotionValidationError(
                f"rows of unequal length: data[0] has {n_frames} frames, data[{i}] has {len(row)}",
                field="data",
            )
    if not n_frames:
        raise MotionValidationError("the motion is empty: data rows have 0 frames", field="data")
    # One C-speed pass per row over the element types: a float dtype alone
    # would silently turn "1.5", True or nested lists into numbers.
    allowed = {float, int, np.float64, np.float32, np.int64, np.int32}
    for i, row in enumerate(value):
        if not set(map(type, row)) <= allowed:
            for j, item in enumerate(row):
                if type(item) not in allowed:
                    raise MotionValidationError(
                        f"data[{i}][{j}] (channel {i}, frame {j}, 0-based) must be a number, "
                        f"got {type(item).__name__} {item!r:.40}",
                        field="data",
                    )
    try:
        array = np.array(value, dtype=np.float64)
    except (OverflowError, ValueError, TypeError):
        raise MotionValidationError("data holds a number out of float64 range", field="data") from None
    # NaN and infinities: Motion() refuses them, naming the channel and frame,
    # in the same words as for a Motion built in code.
    array = np.ascontiguousarray(array, dtype=np.float64)
    array.setflags(write=False)
    return array


#: How far ``fps * frame_time`` may stray from 1: files write rounded frame times
#: (BVH's 0.0083333 for 120 fps is 4e-6 off), a real conflict (30 fps beside
#: 1/120 s, 29.97 beside 1/30 s) is 1e-3 or more.
FPS_FRAME_TIME_TOLERANCE = 1e-4


def _check_agree(fps: float, frame_time: float) -> None:
    """Both given: they must describe one frame rate, else neither may silently win."""
    if not abs(fps * frame_time - 1.0) <= FPS_FRAME_TIME_TOLERANCE:
        raise MotionValidationError(
            f"fps {fps:g} and frame_time {frame_time:.9g} s disagree (frame_time is {1.0 / frame_time:.6g} fps); "
            "give one of them, or both for the same frame rate",
            field="frame_time",
        )


def motion_from_json(obj: object) -> Motion:
    """A :class:`Motion` from its parsed JSON form (see the module docstring).

    Raises
    ------
    MotionValidationError
        with ``field`` set, for: a non-object, missing/duplicate/non-string
        channels, rows of unequal length, non-numbers, non-finite numbers,
        fps/frame_time ≤ 0, fps and frame_time that disagree, an empty motion, a skeleton that does not match.
    """
    if not isinstance(obj, dict):
        raise MotionValidationError(
            f"a motion must be a JSON object, got {type(obj).__name__}", field=None
        )
    channels = obj.get("channels")
    if not isinstance(channels, list) or not channels:
        raise MotionValidationError("channels must be a non-empty list of names", field="channels")
    seen: set[str] = set()
    for i, name in enumerate(channels):
        if not isinstance(name, str) or not name:
            raise MotionValidationError(f"channels[{i}] must be a non-empty string, got {name!r:.40}", field="channels")
        if name in seen:
            raise MotionValidationError(f"duplicate channel name {name!r}", field="channels")
        seen.add(name)
    if "data" not in obj:
        raise MotionValidationError("data is missing", field="data")
    data = _data(obj["data"], len(channels))

    if obj.get("frame_time") is not None:
        frame_time = _number(obj["frame_time"], "frame_time")
        if frame_time <= 0:
            raise MotionValidationError(f"frame_time must be > 0 s, got {frame_time!r}", field="frame_time")
        if obj.get("fps") is not None:
            _check_agree(_number(obj["fps"], "fps"), frame_time)
    elif obj.get("fps") is not None:
        fps = _number(obj["fps"], "fps")
        if fps <= 0:
            raise MotionValidationError(f"fps must be > 0, got {fps!r}", field="fps")
        frame_time = 1.0 / fps
        lo, hi = FRAME_TIME_RANGE
        if not math.isfinite(frame_time) or not lo <= frame_time <= hi:
            raise MotionValidationError(f"fps {fps!r} is outside [{1 / hi:.3g}, {1 / lo:g}]", field="fps")
    else:
        raise MotionValidationError("fps (or frame_time) is missing", field="fps")

    skeleton = None
    if obj.get("skeleton") is not None:
        skeleton = skeleton_from_json(obj["skeleton"])
        if skeleton.channel_names() != tuple(channels):
            raise MotionValidationError(
                "the skeleton's channels (joint.channel in joint order) do not match channels",
                field="skeleton",
            )
    return Motion(data=data, channels=tuple(channels), frame_time=frame_time, skeleton=skeleton)
