"""The exceptions ``motioncore`` raises.

Every error the core raises for bad input is a ``ValueError`` subclass, so a
caller that only knows ``ValueError`` still catches it, and the service maps
the whole tree to RFC 9457 problem responses in one place::

    ValueError
    └── MotionError                 any bad input to the core
        ├── BVHParseError           malformed BVH text (has .line, .column)
        ├── MotionValidationError   a motion/JSON form that breaks the model
        └── ParameterError          a bad keyword argument (factor, fps, ...)
"""

from __future__ import annotations

__all__ = [
    "MotionError",
    "BVHParseError",
    "MotionValidationError",
    "ParameterError",
]


class MotionError(ValueError):
    """Base class of every input error raised by ``motioncore``."""


class BVHParseError(MotionError):
    """Malformed BVH text.

    ``line`` and ``column`` are 1-based and point at the offending token (or
    at the end of the text for a truncated file); ``expected`` says what the
    parser wanted there, when that is known.
    """

    def __init__(
        self,
        message: str,
        *,
        line: int | None = None,
        column: int | None = None,
        expected: str | None = None,
    ) -> None:
        self.line = line
        self.column = column
        self.expected = expected
        self.reason = message
        where = ""
        if line is not None:
            where = f"line {line}" + (f", column {column}" if column is not None else "")
        text = f"{where}: {message}" if where else message
        if expected:
            text += f" (expected {expected})"
        super().__init__(text)


class MotionValidationError(MotionError):
    """A motion (or its JSON form) that breaks the motion model.

    ``field`` names the offending member (``"data"``, ``"fps"``, ``"channels"``...)
    when there is one.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        self.field = field
        super().__init__(message)


class ParameterError(MotionError):
    """A bad keyword argument to a core operation (factor out of range, ...)."""

    def __init__(self, message: str, *, parameter: str | None = None) -> None:
        self.parameter = parameter
        super().__init__(message)
