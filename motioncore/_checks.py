"""Input checks the core's entry points share (private).

One wording for one mistake: a bad fps, frame time or other positive
quantity reads the same whichever operation was called, and a non-finite
sample is reported with its channel and frame. Each check raises a
``motioncore.errors`` subclass (a ``ValueError``) naming the argument.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import MotionError, MotionValidationError, ParameterError

__all__ = ["VALUE_LIMIT", "positive_number", "as_frames", "check_finite_frames", "motion_input"]

#: The largest magnitude a motion sample may have (degrees, or the rig's
#: length unit). Joint angles and positions of any rig lie far below (1e9 mm
#: is 1000 km; 1e9 degrees is 2.8 million turns of an unwrapped angle). Every
#: operation was measured finite on motions at 1e12 (squares and sums of
#: squares stay far inside float64); at 1e100 cycle detection already fails,
#: and at 1e200 harmonics gave null phases, at 1e308 a 500 (issue 15).
VALUE_LIMIT = 1e9


def _error(error: type[MotionError], message: str, name: str) -> MotionError:
    # MotionValidationError names a field of the motion, ParameterError a keyword.
    if issubclass(error, MotionValidationError):
        return error(message, field=name)
    if issubclass(error, ParameterError):
        return error(message, parameter=name)
    return error(message)


def positive_number(
    value: object, name: str, *, unit: str = "", error: type[MotionError] = ParameterError
) -> float:
    """``value`` as a finite float > 0.

    ``unit`` (e.g. ``" s"``) follows the bound in the message; ``error`` is
    the class raised (``ParameterError`` for a keyword argument,
    ``MotionValidationError`` for a member of a motion), naming ``name``.
    A bool is not a number here (``fps=True`` is a mistake, not 1 fps).
    """
    if isinstance(value, (bool, np.bool_)):
        raise _error(error, f"{name} must be a number > 0{unit}, got {value!r}", name)
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise _error(error, f"{name} must be a number > 0{unit}, got {value!r}", name) from None
    if not math.isfinite(v) or v <= 0:
        raise _error(error, f"{name} must be a finite number > 0{unit}, got {value!r}", name)
    return v


def as_frames(x: object, *, error: type[MotionError] = MotionValidationError, name: str = "data") -> np.ndarray:
    """``x`` as a float64 (n_channels, n_frames) array; a 1-D ``x`` is one channel.

    Not copied when it already is float64 (never write to the result). Only
    the type and the number of dimensions are checked here: emptiness and
    finiteness are each caller's, as their rules differ.
    """
    try:
        array = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise _error(error, f"{name} is not a numeric array: {exc}", name) from None
    if array.ndim == 1:
        array = array[np.newaxis, :]
    if array.ndim != 2:
        raise _error(error, f"{name} must have shape (n_channels, n_frames) or (n_frames,), got {array.shape}", name)
    return array


def check_finite_frames(
    data: np.ndarray, *, name: str = "data", channels: tuple[str, ...] | None = None,
    limit: float = VALUE_LIMIT,
) -> None:
    """Raise ``MotionValidationError`` at the first sample of a (n_channels,
    n_frames) array that is non-finite or beyond ±``limit``, naming its value,
    channel (by name when ``channels`` are given) and frame (0-based)."""
    if data.size == 0:
        return
    # Two reductions, no temporary the size of the data (NaN fails both).
    if -limit <= data.min() and data.max() <= limit:
        return
    ch, fr = np.argwhere(~(np.abs(data) <= limit))[0]
    value = data[ch, fr]
    where = f"channel {channels[ch]!r} ({ch})" if channels is not None else f"channel {ch}"
    if not np.isfinite(value):
        message = f"{name} holds a non-finite value ({value}) at {where}, frame {fr} (0-based)"
    else:
        message = (f"{name} holds {value:.6g} at {where}, frame {fr} (0-based): motion values must lie within "
                   f"±{limit:g} (degrees, or the rig's length unit)")
    raise MotionValidationError(message, field=name)


def motion_input(
    data_or_motion: object, fps: object = None, channels: object = None
) -> tuple[np.ndarray, float, tuple[str, ...] | None]:
    """(data (n_channels, n_frames) float64, fps, channel names or None) of a
    :class:`~motioncore.Motion` or an array: the one reading of an entry
    point's motion argument (retime, prepare_retime, detect_cycles,
    decompose_harmonics, retime_harmonic, lct, the filters).

    A Motion brings its own fps and names: an ``fps`` that contradicts its
    frame time (relative difference over 1e-9), or ``channels`` other than its
    own, is a ``ParameterError`` (not silently used: a wrong fps would scale
    every period in seconds). An array needs ``fps``; ``channels``, when given,
    names each row; a 1-D array is one channel. The data must be non-empty
    and finite within ±VALUE_LIMIT (else ``MotionValidationError``, field
    ``"data"``, naming the channel and frame). Never copied: never write to
    the result.
    """
    from .motion import Motion  # motion imports this module

    if isinstance(data_or_motion, Motion):
        motion = data_or_motion
        if fps is not None and abs(positive_number(fps, "fps") - motion.fps) > 1e-9 * motion.fps:
            raise ParameterError(f"fps={fps!r} contradicts the motion's frame time ({motion.fps:g} fps)",
                                 parameter="fps")
        if channels is not None and tuple(map(str, channels)) != motion.channels:  # type: ignore[call-overload]
            raise ParameterError("channels must not differ from the motion's own channel names",
                                 parameter="channels")
        return motion.data, motion.fps, motion.channels
    if fps is None:
        raise ParameterError("fps is required for an array input", parameter="fps")
    fps_value = positive_number(fps, "fps")
    data = as_frames(data_or_motion)
    if data.shape[0] == 0 or data.shape[1] == 0:
        raise MotionValidationError(
            f"data must have shape (n_channels, n_frames) with both ≥ 1, got {data.shape}", field="data")
    check_finite_frames(data)
    names = None
    if channels is not None:
        names = tuple(str(c) for c in channels)  # type: ignore[attr-defined]
        if len(names) != data.shape[0]:
            raise ParameterError(f"{len(names)} channel names for {data.shape[0]} channels",
                                 parameter="channels")
    return data, fps_value, names
