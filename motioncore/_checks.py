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

__all__ = ["positive_number", "as_frames", "check_finite_frames"]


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
    """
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


def check_finite_frames(data: np.ndarray, *, name: str = "data") -> None:
    """Raise ``MotionValidationError`` at the first non-finite sample of a
    (n_channels, n_frames) array, naming its value, channel and frame."""
    if not np.isfinite(data).all():
        ch, fr = np.argwhere(~np.isfinite(data))[0]
        raise MotionValidationError(
            f"{name} holds a non-finite value ({data[ch, fr]}) at channel {ch}, frame {fr}",
            field=name,
        )
