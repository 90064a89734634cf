"""BVH text in and out: ``parse_bvh``, ``read_bvh``, ``format_bvh``, ``write_bvh``.

Reading is two passes of very different cost:

1. the HIERARCHY (a few kB) goes through a small tokenizer that knows the line
   and column of every token, so every error in it names its place;
2. the MOTION block (megabytes) is read in pieces of about 128 KiB cut at
   line breaks, each by one vectorised NumPy call: ``np.loadtxt`` (a strict
   C reader) on the piece's bytes, written straight into its columns of the
   (n_channels, n_frames) result, for the usual one-frame-per-line layout;
   for frames split across or joined on lines (or lone-CR endings) the
   pieces are re-laid out one value per line and read again. Only when that
   fails, or the value count does not divide into frames, does a slow
   diagnostic pass walk the pieces line by line to say exactly which row,
   line and column is wrong. Pieces bound every C call (no regex, decode or
   reader call spans a whole upload holding the GIL), and every pattern is
   linear in its input (possessive, unambiguous): a hostile file costs time
   in proportion to its size (``tests/motioncore/test_bvh_hostile.py``).

Writing formats ``%.{precision}f`` with a vectorised digit matrix (no Python
object per value), falling back to printf-style formatting for huge values
and for ``precision=None`` (shortest exact repr). Peak memory of a read is
about 2.5× the float64 array (the file's bytes, the array, one piece's temporaries);
``bench/bvh_io.py`` measures it beside ``np.loadtxt``.

The ``Frames:`` header is never used to allocate anything: the rows win, and a
:class:`BVHWarning` says when the header disagrees with them.

Nothing is lost: per-joint channel order (rotations may come before
positions, orders may differ per joint), any channel count on any joint,
several ROOTs, End Sites with their offsets, leaf joints with channels and no
End Site, the frame time exactly as written (``0.0083333`` stays
``0.0083333``).
"""

from __future__ import annotations

import io
import math
import os
import re
import warnings
from typing import Callable, Iterator

import numpy as np

from .errors import BVHParseError, MotionValidationError
from ._checks import VALUE_LIMIT
from .motion import FRAME_TIME_RANGE, POSITION_CHANNELS, ROTATION_CHANNELS, Joint, Motion, Skeleton

__all__ = ["BVHWarning", "parse_bvh", "read_bvh", "format_bvh", "write_bvh"]

_KNOWN_CHANNELS = {c.upper(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}
_TOKEN = re.compile(r"\S+")
# What a BVH number may look like: the strict C reader's grammar, minus
# nan/inf. Python's float() would also take "1_0" and non-ASCII digits.
# Written so that no character can be matched two ways (the integer digits
# only by the first run, the fraction's only after the point) and with
# possessive quantifiers, so a failed match never backtracks: linear in the
# token's length. ``\d+\.?\d*`` let a run of n digits split n ways between
# its two digit runs, and a long digit run ending in a letter took O(n²)
# (16k digits: 26 s, holding the GIL; issue 15).
_NUM = r"[-+]?+(?:\d++(?:\.\d*+)?+|\.\d++)(?:[eE][-+]?+\d++)?+"
_NUMBER = re.compile(_NUM + r"\Z", re.ASCII)
# Longest token an error message quotes whole; a longer one is cut (a 5 MB
# token must not come back as a 5 MB message).
_QUOTE_CHARS = 40
_NON_BLANK_BYTE = re.compile(rb"\S")
_MAX_HEADER_TOKEN = 4096  # characters; no keyword, name or number of a HIERARCHY is longer
_MAX_DEPTH = 256  # joints nested deeper than this are a broken file, not a skeleton
# A fixed-point number (no exponent): lets us learn the source's decimals.
_FIXED = re.compile(r"[-+]?+\d*+\.(\d++)\Z", re.ASCII)
# Values are formatted this many at a time (whole frames), so the
# temporaries of one chunk, not of the whole file, bound format_bvh's memory.
_WRITE_CHUNK_VALUES = 16384
_MAX_PRECISION = 17


class BVHWarning(UserWarning):
    """A BVH file that reads, but not quite as it says (``Frames:`` count off)."""


# --------------------------------------------------------------------------
# tokenizer for the hierarchy
# --------------------------------------------------------------------------
class _Tokens:
    """Whitespace-separated tokens of ``text`` with 1-based line/column.

    Line breaks are LF, CRLF or a lone CR. One regex walks breaks and tokens
    alike, so the line number is a counter, never a recount; the walk stops
    where the caller stops asking (the header), not at the end of the text.
    """

    # Tokens are matched at most _MAX_HEADER_TOKEN characters at a time (a
    # longer one is refused in peek): no regex call runs over a huge token.
    _WALK = re.compile(r"(\r\n|\r|\n)|\S{1,%d}" % _MAX_HEADER_TOKEN)

    def __init__(self, text: str) -> None:
        self.text = text
        self._iter: Iterator[re.Match[str]] = self._WALK.finditer(text)
        self._peeked: re.Match[str] | None = None
        self._exhausted = False
        self._walk_line = 1  # line and line start where the walk has got to
        self._walk_line_start = 0
        self._peeked_line = 1
        self._peeked_line_start = 0
        self.end = 0  # offset just past the last consumed token
        self._line = 1  # line of the last consumed token, and where that line starts
        self._line_start = 0

    def where(self, pos: int) -> tuple[int, int]:
        """Line and column of offset ``pos`` (at or after the last consumed token)."""
        segment = self.text[self.end : pos]
        line, line_start = self._line, self._line_start
        n_breaks = segment.count("\n") + segment.count("\r") - segment.count("\r\n")
        if n_breaks:
            line += n_breaks
            line_start = self.end + max(segment.rfind("\n"), segment.rfind("\r")) + 1
        return line, pos - line_start + 1

    def peek(self) -> re.Match[str] | None:
        if self._peeked is None and not self._exhausted:
            for match in self._iter:
                if match.group(1) is None:
                    if match.end() - match.start() == _MAX_HEADER_TOKEN and not self.text[
                        match.end() : match.end() + 1
                    ].isspace() and match.end() < len(self.text):
                        line = self._walk_line
                        raise BVHParseError(
                            f"a token of more than {_MAX_HEADER_TOKEN} characters "
                            f"({_q(match.group())})", line=line,
                            column=match.start() - self._walk_line_start + 1,
                            expected="a keyword, name or number")
                    self._peeked = match
                    self._peeked_line = self._walk_line
                    self._peeked_line_start = self._walk_line_start
                    break
                self._walk_line += 1
                self._walk_line_start = match.end()
            else:
                self._exhausted = True
        return self._peeked

    def next(self, expected: str) -> tuple[str, int, int]:
        """The next token with its line and column; at the end, a parse error."""
        match = self.peek()
        if match is None:
            line, column = self.where(len(self.text))
            raise BVHParseError(
                "unexpected end of file", line=line, column=column, expected=expected
            )
        self._peeked = None
        self.end = match.end()
        self._line = self._peeked_line
        self._line_start = self._peeked_line_start
        return match.group(), self._line, match.start() - self._line_start + 1

    def same_line_rest(self, line: int) -> list[tuple[str, int, int]]:
        """The tokens left on ``line`` (a joint name may hold spaces)."""
        out = []
        length = 0
        while self.peek() is not None and self._peeked_line == line:
            tok, tok_line, column = self.next("a name")
            length += len(tok) + 1
            if length > _MAX_HEADER_TOKEN:
                # (a name of a million words would cost a Python step each)
                raise BVHParseError(f"a name of more than {_MAX_HEADER_TOKEN} characters",
                                    line=tok_line, column=column, expected="a shorter name")
            out.append((tok, tok_line, column))
        return out


def _error(message: str, line: int, column: int, expected: str | None = None) -> BVHParseError:
    return BVHParseError(message, line=line, column=column, expected=expected)


def _q(text: str) -> str:
    """``repr(text)``, cut to its first characters when long (what errors quote)."""
    if len(text) <= _QUOTE_CHARS:
        return repr(text)
    return f"{text[: _QUOTE_CHARS - 8]!r}… ({len(text)} characters)"


def _to_float(tok: str) -> float | None:
    """``tok`` as a float when it is a BVH number, else None."""
    if _NUMBER.match(tok) is None:
        return None
    return float(tok)


def _count(tok: str) -> int | None:
    """A whole number ≥ 0 written in ASCII digits (None otherwise)."""
    if not (tok.isascii() and tok.isdigit()):
        return None
    # Python refuses int() of > 4300 digits; such a count is absurd anyway.
    return int(tok) if len(tok) <= 30 else 10**30


def _float_token(tokens: _Tokens, what: str, *, limit: float = math.inf) -> float:
    tok, line, column = tokens.next(what)
    value = _to_float(tok)
    if value is None:
        raise _error(f"{_q(tok)} is not a number", line, column, what)
    if not math.isfinite(value):
        raise _error(f"{_q(tok)} is not a finite number", line, column, what)
    if not abs(value) <= limit:
        raise _error(f"{what} {_q(tok)} is outside ±{limit:g}", line, column, f"{what} within ±{limit:g}")
    return value


def _offset(tokens: _Tokens) -> tuple[float, float, float]:
    # Bounded as the samples are (the rig's length unit): forward kinematics
    # sums offsets and squares their differences, which overflow from ~1e154.
    return tuple(_float_token(tokens, "an OFFSET number", limit=VALUE_LIMIT)  # type: ignore[return-value]
                 for _ in range(3))


class _JointDraft:
    __slots__ = ("name", "parent", "offset", "channels", "end_site")

    def __init__(self, name: str, parent: int | None) -> None:
        self.name = name
        self.parent = parent
        self.offset: tuple[float, float, float] | None = None
        self.channels: tuple[str, ...] | None = None
        self.end_site: tuple[float, float, float] | None = None


def _open_block(tokens: _Tokens, keyword_line: int, keyword_column: int, what: str) -> str:
    """Read the joint name (the rest of the keyword's line) and its '{'."""
    parts = [tok for tok, _, _ in tokens.same_line_rest(keyword_line)]
    brace = bool(parts) and parts[-1] == "{"
    if brace:
        parts.pop()
    if not parts:
        raise _error(f"{what} without a name", keyword_line, keyword_column, "a joint name")
    if "{" in parts or "}" in parts:
        raise _error(f"a brace inside the name of a {what}", keyword_line, keyword_column, "a name")
    name = " ".join(parts)
    if not brace:
        tok, line, column = tokens.next("'{'")
        if tok != "{":
            raise _error(f"{_q(tok)} after {what} {_q(name)}", line, column, "'{'")
    return name


def _parse_end_site(tokens: _Tokens, line: int, column: int) -> tuple[float, float, float]:
    tok, l2, c2 = tokens.next("'{'")
    if tok != "{":
        raise _error(f"{_q(tok)} after End Site", l2, c2, "'{'")
    offset = None
    while True:
        tok, l2, c2 = tokens.next("OFFSET or '}'")
        upper = tok.upper()
        if upper == "OFFSET" and offset is None:
            offset = _offset(tokens)
        elif tok == "}":
            if offset is None:
                raise _error("End Site without an OFFSET", l2, c2, "OFFSET")
            return offset
        else:
            raise _error(f"unexpected {_q(tok)} in End Site", l2, c2, "OFFSET or '}'")


def _parse_joint(
    tokens: _Tokens, joints: list[_JointDraft], name: str, parent: int | None,
    line: int, column: int, names: dict[str, tuple[int, int]], depth: int = 0,
) -> None:
    if depth > _MAX_DEPTH:
        raise _error(f"joints nested more than {_MAX_DEPTH} deep", line, column, "'}'")
    if name in names:
        first = names[name]
        raise _error(
            f"duplicate joint name {_q(name)} (first at line {first[0]})", line, column,
            "a unique joint name",
        )
    names[name] = (line, column)
    index = len(joints)
    draft = _JointDraft(name, parent)
    joints.append(draft)
    while True:
        tok, l2, c2 = tokens.next("OFFSET, CHANNELS, JOINT, End Site or '}'")
        upper = tok.upper()
        if upper == "OFFSET":
            if draft.offset is not None:
                raise _error(f"second OFFSET in joint {_q(name)}", l2, c2, "one OFFSET per joint")
            draft.offset = _offset(tokens)
        elif upper == "CHANNELS":
            if draft.channels is not None:
                raise _error(f"second CHANNELS in joint {_q(name)}", l2, c2, "one CHANNELS per joint")
            draft.channels = _channel_list(tokens, name)
        elif upper == "JOINT":
            child = _open_block(tokens, l2, c2, "JOINT")
            _parse_joint(tokens, joints, child, index, l2, c2, names, depth + 1)
        elif upper in ("END", "ENDSITE"):
            if upper == "END":  # "End Site" as two tokens
                site, l3, c3 = tokens.next("Site")
                if site.upper() != "SITE":
                    raise _error(f"{_q(site)} after End", l3, c3, "Site")
            if draft.end_site is not None:
                raise _error(f"second End Site in joint {_q(name)}", l2, c2, "one End Site per joint")
            draft.end_site = _parse_end_site(tokens, l2, c2)
        elif tok == "}":
            if draft.offset is None:
                raise _error(f"joint {_q(name)} has no OFFSET", l2, c2, "OFFSET")
            if draft.channels is None:
                draft.channels = ()
            return
        elif upper == "MOTION":
            raise _error(f"MOTION inside joint {_q(name)}: unbalanced braces", l2, c2, "'}'")
        else:
            raise _error(
                f"unknown keyword {_q(tok)}", l2, c2, "OFFSET, CHANNELS, JOINT, End Site or '}'"
            )


def _channel_list(tokens: _Tokens, joint: str) -> tuple[str, ...]:
    """The channel names after ``CHANNELS`` (count, then names), canonical spelling."""
    count_tok, line, column = tokens.next("a channel count")
    count = _count(count_tok)
    if count is None:
        raise _error(f"{_q(count_tok)} is not a channel count", line, column, "a whole number ≥ 0")
    if count > len(_KNOWN_CHANNELS):
        shown = count_tok if len(count_tok) <= 24 else count_tok[:20] + "…"
        raise _error(f"{shown} channels on joint {_q(joint)}", line, column, "at most 6 channels")
    channels: list[str] = []
    for _ in range(count):
        ch, line, column = tokens.next("a channel name")
        canonical = _KNOWN_CHANNELS.get(ch.upper())
        if canonical is None:
            raise _error(
                f"unknown channel {_q(ch)}", line, column,
                "Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation",
            )
        if canonical in channels:
            raise _error(f"channel {_q(ch)} twice on joint {_q(joint)}", line, column, "distinct channels")
        channels.append(canonical)
    return tuple(channels)


def _header_value(
    tokens: _Tokens, words: tuple[str, ...], label: str, what: str
) -> tuple[str, int, int]:
    """The value after ``words`` + ':' however whitespace splits them.

    ``Frames: 5``, ``Frames:5``, ``Frames : 5``, ``Frame Time:\t0.04`` and
    ``FRAME TIME: 0.04`` all give the value token with its line and column.
    """
    want = "".join(words) + ":"
    tok, line, column = tokens.next(label)
    first_tok, first_line, first_column = tok, line, column
    glued = tok.upper()
    while not glued.startswith(want):
        if not want.startswith(glued):
            raise _error(f"unknown keyword {_q(first_tok)}", first_line, first_column, label)
        tok, line, column = tokens.next(label)
        glued += tok.upper()
    rest = len(glued) - len(want)  # characters of the value glued to the label
    if rest:
        return tok[len(tok) - rest :], line, column + len(tok) - rest
    return tokens.next(what)


def _parse_header(tokens: _Tokens) -> tuple[Skeleton, int, float]:
    tok, line, column = tokens.next("HIERARCHY")
    if tok.upper() != "HIERARCHY":
        raise _error(f"unknown keyword {_q(tok)}", line, column, "HIERARCHY")
    joints: list[_JointDraft] = []
    names: dict[str, tuple[int, int]] = {}
    while True:
        try:
            tok, line, column = tokens.next("ROOT or MOTION")
        except BVHParseError as exc:
            raise BVHParseError(
                "missing MOTION section", line=exc.line, column=exc.column, expected="MOTION"
            ) from None
        upper = tok.upper()
        if upper == "ROOT":
            name = _open_block(tokens, line, column, "ROOT")
            _parse_joint(tokens, joints, name, None, line, column, names)
        elif upper == "MOTION":
            if not joints:
                raise _error("MOTION before any ROOT", line, column, "ROOT")
            break
        elif tok == "}":
            raise _error("unbalanced '}'", line, column, "ROOT or MOTION")
        else:
            raise _error(f"unknown keyword {_q(tok)}", line, column, "ROOT or MOTION")
    n_frames_declared, frame_time = _frame_lines(tokens)
    skeleton = Skeleton(
        tuple(
            Joint(
                name=d.name,
                parent=d.parent,
                offset=d.offset,  # type: ignore[arg-type]
                channels=d.channels or (),
                end_site=d.end_site,
            )
            for d in joints
        )
    )
    return skeleton, n_frames_declared, frame_time


def _frame_lines(tokens: _Tokens) -> tuple[int, float]:
    """The ``Frames:`` count and the ``Frame Time:`` (s, within FRAME_TIME_RANGE) after MOTION."""
    # "Frames: N" (also "Frames:N", "Frames : N"; any capitalisation)
    count_tok, line, column = _header_value(tokens, ("FRAMES",), "Frames:", "a frame count")
    n_frames_declared = _count(count_tok)
    if n_frames_declared is None:
        raise _error(f"{_q(count_tok)} is not a frame count", line, column, "a whole number ≥ 0")
    # "Frame Time: t" (also "FrameTime:t")
    value_tok, line, column = _header_value(
        tokens, ("FRAME", "TIME"), "Frame Time:", "a frame time in seconds"
    )
    frame_time = _to_float(value_tok)
    if frame_time is None:
        raise _error(f"{_q(value_tok)} is not a number", line, column, "a frame time in seconds")
    if not math.isfinite(frame_time) or frame_time <= 0:
        raise _error(
            f"frame time {_q(value_tok)} is not a positive number of seconds", line, column,
            "a frame time > 0 s",
        )
    lo, hi = FRAME_TIME_RANGE
    if not lo <= frame_time <= hi:
        raise _error(
            f"frame time {_q(value_tok)} is outside [{lo:g}, {hi:g}] s", line, column,
            f"a frame time from {lo:g} s ({1 / lo:g} fps) to {hi:g} s",
        )
    return n_frames_declared, frame_time


# --------------------------------------------------------------------------
# the MOTION block
# --------------------------------------------------------------------------
# The block is read in pieces of about this many bytes, each ending at a line
# break (else at a blank): every C call (the C reader, a regex, a decode)
# then sees at most a piece, so no single call holds the GIL for long (an
# upload at the size limit must not freeze a server's event loop: issue 15),
# and no regex ever runs over a whole file.
_PIECE_BYTES = 1 << 17
_BLANK_BYTE = re.compile(rb"[ \t\r\n\f\v]")


def _lines(text: str) -> list[str]:
    """``text`` split at LF, CRLF and lone CR (str methods: several times faster
    than a regex split with the alternation, and as linear)."""
    return text.replace("\r\n", "\n").replace("\r", "\n").split("\n")


class _TokenTooLong(Exception):
    """No blank in a whole piece: one token longer than any number (at ``start``)."""

    def __init__(self, start: int) -> None:
        self.start = start


def _piece_bounds(raw: bytes, start: int) -> list[tuple[int, int]]:
    """``[a, b)`` spans covering ``raw[start:]``: about ``_PIECE_BYTES`` each,
    cut just after a line feed, else a carriage return, else a blank (a line
    longer than a piece); never inside a token."""
    end = len(raw)
    bounds = []
    a = start
    while end - a > 2 * _PIECE_BYTES:
        lo, hi = a + _PIECE_BYTES, a + 2 * _PIECE_BYTES
        cut = raw.find(b"\n", lo, hi)
        if cut < 0:
            cut = raw.find(b"\r", lo, hi)
            if cut >= 0 and raw[cut + 1 : cut + 2] == b"\n":
                cut += 1  # keep a CRLF together
        if cut < 0:
            blank = _BLANK_BYTE.search(raw, lo, hi)
            if blank is None:
                # A token at least a piece long: no number is; say where it starts.
                starts = [raw.rfind(c, a, lo) for c in (b" ", b"\t", b"\r", b"\n", b"\f", b"\v")]
                raise _TokenTooLong(max(starts) + 1 if max(starts) >= 0 else a)
            cut = blank.start()
        bounds.append((a, cut + 1))
        a = cut + 1
    if a < end:
        bounds.append((a, end))
    return bounds


def _where_in_block(raw: bytes, byte_start: int, pos: int, first_line: int, first_column: int) -> tuple[int, int]:
    """Line and column of byte ``pos`` of the block (counted piece by piece)."""
    breaks = 0
    last_break = -1
    for a in range(byte_start, pos, 1 << 23):
        b = min(pos, a + (1 << 23))
        breaks += raw.count(b"\n", a, b) + raw.count(b"\r", a, b) - raw.count(b"\r\n", a, b)
        last_break = max(last_break, raw.rfind(b"\n", a, b), raw.rfind(b"\r", a, b))
    if breaks == 0:
        return first_line, first_column + pos - byte_start
    return first_line + breaks, pos - last_break


def _rows_by_line(raw: bytes, bounds: list[tuple[int, int]], n_channels: int) -> np.ndarray | None:
    """The block as (n_channels, n_frames) when it is one frame per line, else None.

    Each piece goes through ``np.loadtxt`` (the strict C reader) and is written
    straight into its columns of the result: no transposed copy of the whole
    array. Raises ``_NotNumbers`` for a token that is no number (no re-layout
    can help then).
    """
    pieces = [(a, b) for a, b in bounds if _NON_BLANK_BYTE.search(raw, a, b) is not None]
    if not pieces:
        return np.empty((n_channels, 0))
    # Rows: the line feeds between the first value and the end, less those of
    # the trailing blank run (a blank line inside only over-counts: then copy).
    first = _NON_BLANK_BYTE.search(raw, *pieces[0]).start()  # type: ignore[union-attr]
    tail_start, tail_end = pieces[-1]
    tail = raw[max(tail_start, tail_end - 4096) : tail_end]
    trailing = tail[len(tail.rstrip()) :]
    n_rows = sum(raw.count(b"\n", max(a, first), b) for a, b in pieces) + 1 - trailing.count(b"\n")
    out = np.empty((n_channels, max(n_rows, 1)))
    filled = 0
    for a, b in pieces:
        try:
            part = np.loadtxt(io.BytesIO(raw[a:b]), dtype=np.float64, comments=None, ndmin=2)
        except (ValueError, TypeError, OverflowError) as exc:
            if "could not convert" in str(exc):
                raise _NotNumbers(bounds.index((a, b)), filled) from None
            return None  # uneven lines, lone-CR endings: the re-layout reads them
        if part.shape[1] != n_channels or filled + part.shape[0] > out.shape[1]:
            return None
        out[:, filled : filled + part.shape[0]] = part.T
        filled += part.shape[0]
    return out if filled == out.shape[1] else np.array(out[:, :filled], order="C")


def _relayout_values(raw: bytes, bounds: list[tuple[int, int]], codec: str) -> np.ndarray | None:
    """The block's numbers with any whitespace layout (frames split across or
    joined on lines, lone-CR endings), as one flat array; None when a token is
    no number. Piece by piece, re-laid out one value per line."""
    parts = []
    for a, b in bounds:
        text = raw[a:b].decode(codec, errors="replace").strip()
        if not text:
            continue
        # Non-ASCII characters become '?', which the strict C reader rejects.
        one_per_line = re.sub(r"\s+", "\n", text).encode("ascii", errors="replace")
        try:
            parts.append(np.loadtxt(io.BytesIO(one_per_line), dtype=np.float64, comments=None, ndmin=2).reshape(-1))
        except (ValueError, TypeError, OverflowError):
            return None
    return np.concatenate(parts) if parts else np.empty(0)


# A line of BVH numbers (ASCII blanks between them): matched in C, so the
# slow pass only walks token by token through the one line that fails it.
# Possessive throughout (see _NUM): a line that fails, fails in linear time.
_LINE_OK = re.compile(rf"[ \t\f\v]*+(?:{_NUM}(?:[ \t\f\v]++{_NUM})*+)?+[ \t\f\v]*+\Z", re.ASCII)
# A prefix of BVH numbers and the blanks after them: where it stops is the
# first token that is not a number (possessive, so linear; see _NUM).
_NUMBERS_PREFIX = re.compile(rf"[ \t\f\v]*+(?:{_NUM}(?=[ \t\f\v]|\Z)[ \t\f\v]*+)*+", re.ASCII)


def _bad_token_error(text: str, line_no: int, col0: int, seen: int, channels: tuple[str, ...]) -> BVHParseError:
    """The error for the first token of ``text`` (a line, or the part of one a
    piece holds) that is not a BVH number."""
    pos = _NUMBERS_PREFIX.match(text).end()  # type: ignore[union-attr]
    count = len(text[:pos].split())
    bad = _TOKEN.search(text, pos)
    if bad is not None and _to_float(bad.group()) is None:
        tok = bad.group()
        frame, channel = divmod(seen + count, len(channels))
        where = f"in frame {frame} (0-based; channel {channels[channel]!r})"
        column = col0 + bad.start()
        if tok.lstrip("+-").lower() in ("nan", "inf", "infinity"):
            return _error(f"{_q(tok)} {where} is not a finite number", line_no, column, "a finite number")
        return _error(f"{_q(tok)} {where} is not a number", line_no, column, "a number")
    # every token is a number: some other character separates them
    for offset in range(pos, len(text)):
        char = text[offset]
        if not (char.isascii() and (char.isdigit() or char in "+-.eE \t\f\v")):
            return _error(f"unexpected character {char!r}", line_no, col0 + offset, "a number or a blank")
    return _error("unreadable line", line_no, col0, "numbers")


class _Found(Exception):
    def __init__(self, error: BVHParseError) -> None:
        self.error = error


class _Diagnosis:
    """The slow pass's count of lines, rows and values, fed piece by piece.

    A line may span pieces (a line longer than a piece is cut at a blank):
    its parts are checked one by one, with the column carried over.
    """

    def __init__(self, channels: tuple[str, ...], first_line: int, first_column: int) -> None:
        self.channels = channels
        self.n_channels = len(channels)
        self.line_no = first_line
        self.col0 = first_column  # column of the next character of the current line
        self.line_count = 0  # values on the current line so far
        self.line_end = first_column  # column just past its last value
        self.seen = 0  # values before the current line
        # (the frame its row starts, line, count, end column) of the first row that is not whole frames
        self.short_row: tuple[int, int, int, int] | None = None
        self.last = (first_line, first_column)

    def feed(self, piece: str) -> None:
        for index, part in enumerate(_lines(piece)):
            if index:
                self.end_line()
            self._part(part)

    def _part(self, text: str) -> None:
        if _LINE_OK.match(text) is None:
            raise _Found(_bad_token_error(text, self.line_no, self.col0,
                                          self.seen + self.line_count, self.channels))
        count = len(text.split())
        if count:
            self.line_count += count
            self.line_end = self.col0 + len(text.rstrip())
        self.col0 += len(text)

    def end_line(self) -> None:
        count = self.line_count
        if count:
            if count % self.n_channels and self.short_row is None:
                self.short_row = (self.seen // self.n_channels, self.line_no, count, self.line_end)
            self.last = (self.line_no, self.line_end)
            self.seen += count
        self.line_no += 1
        self.col0 = 1
        self.line_count = 0


def _diagnose(raw: bytes, bounds: list[tuple[int, int]], codec: str, channels: tuple[str, ...],
              first_line: int, first_column: int, skip: _NotNumbers | None = None) -> BVHParseError:
    """The slow pass: the exact place of the first bad value or short row.

    Called only when the vectorised read failed. Rows are counted as the
    non-blank lines of the block (one frame per line is the BVH norm); when
    every line holds numbers but the total does not divide into frames, the
    error points at the first line whose count is not a whole number of
    frames, else at the end of the last, partial frame.
    """
    n_channels = len(channels)
    state = _Diagnosis(channels, first_line, first_column)
    start = 0
    if skip is not None and skip.piece:
        # The C reader read the pieces before ``skip.piece`` as whole frames, one
        # a line: start there, with their lines and frames counted in C.
        start = skip.piece
        _skip_pieces(state, raw, bounds, skip, first_line, first_column)
    try:
        for a, b in bounds[start:]:
            state.feed(raw[a:b].decode(codec, errors="replace"))
        state.end_line()
    except _Found as found:
        return found.error
    seen = state.seen
    if seen % n_channels:
        if state.short_row is not None:
            frame, line_no, count, column = state.short_row
            # Frames counted from 0, as every other message (a bad value's, a NaN's) counts them.
            return _error(
                f"the row of frame {frame} (0-based) has {count} values where {n_channels} were expected",
                line_no, column, f"{n_channels} values per frame",
            )
        return _error(
            f"the last frame, frame {seen // n_channels} (0-based), has {seen % n_channels} values where "
            f"{n_channels} were expected",
            state.last[0], state.last[1], f"{n_channels} values per frame",
        )
    return _out_of_range(raw, bounds, codec, channels, first_line, first_column)


def _skip_pieces(state: _Diagnosis, raw: bytes, bounds: list[tuple[int, int]], skip: _NotNumbers,
                 first_line: int, first_column: int) -> None:
    """Move ``state`` to the start of piece ``skip.piece``: its line, column and frames."""
    a0, b0 = bounds[0][0], bounds[skip.piece][0]
    breaks = sum(raw.count(b"\n", a, b) + raw.count(b"\r", a, b) - raw.count(b"\r\n", a, b)
                 for a, b in bounds[: skip.piece])
    state.line_no = first_line + breaks
    if breaks:
        state.col0 = 1 + b0 - max(raw.rfind(b"\n", a0, b0), raw.rfind(b"\r", a0, b0)) - 1
    else:
        state.col0 = first_column + b0 - a0
    state.seen = skip.rows_before * state.n_channels
    state.last = (state.line_no, state.col0)


def _out_of_range(raw: bytes, bounds: list[tuple[int, int]], codec: str, channels: tuple[str, ...],
                  first_line: int, first_column: int) -> BVHParseError:
    """The error at the first value that overflows float64 (1e999) or lies
    outside ±VALUE_LIMIT, in a block of numbers in whole frames."""
    n_channels = len(channels)
    seen = 0
    line, column0 = first_line, first_column
    for a, b in bounds:
        piece = raw[a:b].decode(codec, errors="replace")
        values = np.array(piece.split(), dtype=np.float64)
        bad = np.flatnonzero(~(np.abs(values) <= VALUE_LIMIT))
        if bad.size:
            # The place of the first overflowing token in this piece.
            k = int(bad[0])
            for index, match in enumerate(_TOKEN.finditer(piece)):
                if index == k:
                    head = _lines(piece[: match.start()])
                    if len(head) > 1:
                        line, column0 = line + len(head) - 1, 1
                    frame, channel = divmod(seen + k, n_channels)
                    where = f"in frame {frame} (0-based; channel {channels[channel]!r})"
                    if not np.isfinite(values[k]):
                        return _error(f"{_q(match.group())} {where} overflows float64",
                                      line, column0 + len(head[-1]), "a finite number")
                    return _error(f"{_q(match.group())} {where} is outside ±{VALUE_LIMIT:g}",
                                  line, column0 + len(head[-1]),
                                  f"a value within ±{VALUE_LIMIT:g} (degrees, or the rig's length unit)")
        seen += values.size
        parts = _lines(piece)
        if len(parts) > 1:
            line, column0 = line + len(parts) - 1, 1 + len(parts[-1])
        else:
            column0 += len(piece)
    return _error("the MOTION block could not be read as numbers", first_line, first_column, "numbers")


def _source_precision(block: str) -> int | None:
    """Decimals of the first frame's numbers when all are fixed-point, else None."""
    head = block[:4096].split()[:64]
    if not head:
        return None
    decimals = 0
    for tok in head:
        match = _FIXED.match(tok)
        if match is None:
            if tok.lstrip("+-").isdigit():
                continue
            return None
        decimals = max(decimals, len(match.group(1)))
    return decimals


_HEADER_PREFIX_BYTES = 1 << 16  # decoded first; a longer hierarchy decodes the whole file


def _decode_prefix(raw: bytes, start: int, length: int) -> tuple[str, str]:
    """Text of ``raw[start:start+length]`` and the codec that decoded it.

    UTF-8, or Latin-1 when the bytes are not UTF-8 (some exporters write
    Latin-1 joint names; the numbers are ASCII either way). A multi-byte
    character cut by the prefix end is dropped: the header ends before it.
    """
    chunk = raw[start : start + length]
    try:
        return chunk.decode("utf-8"), "utf-8"
    except UnicodeDecodeError as exc:
        if start + length < len(raw) and exc.start >= len(chunk) - 3 and exc.reason == "unexpected end of data":
            return chunk[: exc.start].decode("utf-8", errors="replace"), "utf-8"
        return raw[start:].decode("latin-1"), "latin-1"


class _NotNumbers(Exception):
    """The C reader met a token that is not a number, in piece ``piece`` of the
    block; the pieces before it held ``rows_before`` whole frames, one a line."""

    def __init__(self, piece: int = 0, rows_before: int = 0) -> None:
        self.piece = piece
        self.rows_before = rows_before


def _parse_raw(raw: bytes, *, source: str | None, on_warning: Callable[[str], None] | None = None) -> Motion:
    skeleton, n_frames_declared, frame_time, codec, byte_start, (data_line, data_column) = _read_header(raw)
    channels = skeleton.channel_names()
    data = _read_block(raw, byte_start, codec, channels, data_line, data_column)
    n_frames = data.shape[1]
    precision = _source_precision(raw[byte_start : byte_start + 4096].decode("latin-1"))
    del raw  # our reference only; frees the text when we own it
    if n_frames != n_frames_declared:
        message = (f"{source or 'BVH'}: header says Frames: {n_frames_declared} but the MOTION "
                   f"block holds {n_frames} frames; using {n_frames}")
        if on_warning is not None:
            on_warning(message)
        else:
            warnings.warn(message, BVHWarning, stacklevel=3)
    data.setflags(write=False)
    try:
        return Motion(
            data=data,
            channels=channels,
            frame_time=frame_time,
            skeleton=skeleton,
            source_precision=precision,
        )
    except MotionValidationError as exc:  # the checks above should make this unreachable
        raise BVHParseError(str(exc), line=data_line, column=data_column) from None


def _read_header(raw: bytes) -> tuple[Skeleton, int, float, str, int, tuple[int, int]]:
    """The hierarchy and frame lines: (skeleton, declared frames, frame time,
    codec, the MOTION values' first byte, and their (line, column)).

    Only a prefix of the file is decoded first; a hierarchy longer than it
    (or a Latin-1 file) decodes the whole file.
    """
    bom = 3 if raw.startswith(b"\xef\xbb\xbf") else 0
    limit = _HEADER_PREFIX_BYTES
    while True:
        head, codec = _decode_prefix(raw, bom, limit)
        whole = bom + limit >= len(raw) or codec == "latin-1"
        tokens = _Tokens(head)
        try:
            skeleton, n_frames_declared, frame_time = _parse_header(tokens)
        except BVHParseError:
            if whole:
                raise
            limit = len(raw)
            continue
        if tokens.end >= len(head) and not whole:
            limit = len(raw)  # the frame time token may continue past the prefix
            continue
        break
    byte_start = bom + len(head[: tokens.end].encode(codec))
    return skeleton, n_frames_declared, frame_time, codec, byte_start, tokens.where(tokens.end)


def _read_block(raw: bytes, byte_start: int, codec: str, channels: tuple[str, ...],
                data_line: int, data_column: int) -> np.ndarray:
    """The MOTION values from ``byte_start`` on, (n_channels, n_frames) float64
    within ±VALUE_LIMIT; else the :class:`BVHParseError` of the first bad place."""
    n_channels = len(channels)
    try:
        bounds = _piece_bounds(raw, byte_start)
    except _TokenTooLong as exc:
        line, column = _where_in_block(raw, byte_start, exc.start, data_line, data_column)
        raise _error(f"a token of more than {_PIECE_BYTES} bytes is not a number", line, column,
                     "a number") from None
    if n_channels == 0:
        if any(_NON_BLANK_BYTE.search(raw, a, b) is not None for a, b in bounds):
            raise _error(
                "the skeleton has no channels but MOTION has values", data_line, data_column,
                "no values",
            )
        raise _error("the skeleton has no channels", data_line, data_column, "CHANNELS")
    data: np.ndarray | None
    skip: _NotNumbers | None = None
    try:
        data = _rows_by_line(raw, bounds, n_channels)
        if data is None:
            values = _relayout_values(raw, bounds, codec)
            data = None
            if values is not None and values.size % n_channels == 0:
                data = np.ascontiguousarray(values.reshape(-1, n_channels).T)
            del values
    except _NotNumbers as exc:
        data, skip = None, exc
    # NaN fails both comparisons; two reductions, no temporary array.
    if data is None or (data.size and not (-VALUE_LIMIT <= data.min() and data.max() <= VALUE_LIMIT)):
        raise _diagnose(raw, bounds, codec, channels, data_line, data_column, skip)
    if data.shape[1] == 0:
        raise _error("the MOTION section has no frames", data_line, data_column, "frame values")
    return data


def parse_bvh(text: str, *, on_warning: Callable[[str], None] | None = None) -> Motion:
    """Parse BVH text into a :class:`Motion`.

    Parameters
    ----------
    text : str
        The whole file. LF, CRLF or CR line endings, tabs, a UTF-8 BOM.
    on_warning : callable(str) or None
        Receives each warning's message instead of :func:`warnings.warn`
        (the warnings filters are process-wide, so a server parsing in
        several threads collects its warnings this way).

    Returns
    -------
    Motion
        ``data`` [shape=(n_channels, n_frames)] float64, ``channels`` named
        ``"<Joint>.<Channel>"`` in file column order, ``frame_time`` in
        seconds exactly as written, ``skeleton`` with every joint, offset and
        End Site, ``source_precision`` (decimals the text used, or None).

    Raises
    ------
    BVHParseError
        (a ``ValueError``) naming line, column and what was expected.

    Warns
    -----
    BVHWarning
        when ``Frames:`` disagrees with the number of frames the rows hold
        (the rows win); sent to ``on_warning`` instead when it is given.
    """
    if isinstance(text, (bytes, bytearray, memoryview)):
        return _parse_raw(bytes(text), source=None, on_warning=on_warning)
    if not isinstance(text, str):
        raise BVHParseError(f"BVH text must be str or bytes, got {type(text).__name__}")
    # One encode (a memcpy for ASCII text) lets the numbers be read from
    # bytes by the C reader without slicing the text.
    return _parse_raw(text.encode("utf-8", errors="replace"), source=None, on_warning=on_warning)


def read_bvh(path: str | os.PathLike[str], *, on_warning: Callable[[str], None] | None = None) -> Motion:
    """Read a BVH file (see :func:`parse_bvh`, also for ``on_warning``); UTF-8 or Latin-1 names."""
    # No local name for the bytes: _parse_raw holds the only reference and
    # frees them before the transposed copy (peak memory).
    return _parse_raw(_read_bytes(path), source=os.fspath(path), on_warning=on_warning)


def _read_bytes(path: str | os.PathLike[str]) -> bytes:
    with open(path, "rb") as f:
        return f.read()


# --------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------
def _fmt_offset(values: tuple[float, ...]) -> str:
    return " ".join(_fmt_number(v) for v in values)


def _fmt_number(value: float) -> str:
    # Offsets are few: the shortest exact form, so they survive unchanged.
    text = repr(float(value))
    if text.endswith(".0"):
        text = text[:-2]
    return "0" if text == "-0" else text


def _hierarchy_lines(skeleton: Skeleton) -> tuple[list[str], list[int]]:
    """The HIERARCHY lines and the joint indices in the order they are written.

    Depth-first from each ROOT, children in index order; iterative, so a deep
    chain cannot overflow the stack. A skeleton whose parents do not form a
    forest (a cycle, a parent index out of range) is refused.
    """
    lines = ["HIERARCHY"]
    children: dict[int | None, list[int]] = {}
    n = len(skeleton.joints)
    for i, joint in enumerate(skeleton.joints):
        if joint.parent is not None and not (isinstance(joint.parent, int) and 0 <= joint.parent < n):
            raise MotionValidationError(f"joint {joint.name!r} has parent {joint.parent!r}", field="skeleton")
        children.setdefault(joint.parent, []).append(i)
    order: list[int] = []
    # stack items: ("open", index, depth) or ("close", index, depth)
    stack: list[tuple[str, int, int]] = [("open", r, 0) for r in reversed(children.get(None, []))]
    while stack:
        action, index, depth = stack.pop()
        joint = skeleton.joints[index]
        pad = "\t" * depth
        if action == "open":
            order.append(index)
            keyword = "ROOT" if joint.parent is None else "JOINT"
            lines.append(f"{pad}{keyword} {joint.name}")
            lines.append(f"{pad}{{")
            lines.append(f"{pad}\tOFFSET {_fmt_offset(joint.offset)}")
            if joint.channels or joint.parent is None:
                lines.append(f"{pad}\tCHANNELS {len(joint.channels)} {' '.join(joint.channels)}".rstrip())
            stack.append(("close", index, depth))
            stack.extend(("open", c, depth + 1) for c in reversed(children.get(index, [])))
        else:
            if joint.end_site is not None:
                lines.append(f"{pad}\tEnd Site")
                lines.append(f"{pad}\t{{")
                lines.append(f"{pad}\t\tOFFSET {_fmt_offset(joint.end_site)}")
                lines.append(f"{pad}\t}}")
            lines.append(f"{pad}}}")
    if len(order) != n:
        raise MotionValidationError(
            "the skeleton's parents do not form trees from its ROOTs (a cycle?)", field="skeleton"
        )
    return lines, order


def _default_skeleton(motion: Motion) -> Skeleton:
    """A skeleton for a motion that has none: one joint per channel prefix."""
    order: list[str] = []
    chans: dict[str, list[str]] = {}
    for name in motion.channels:
        joint, _, channel = name.rpartition(".")
        if not joint or channel not in _KNOWN_CHANNELS.values():
            raise MotionValidationError(
                f"channel {name!r} is not '<Joint>.<X|Y|Z><position|rotation>'; "
                "a motion without a skeleton needs such names to be written as BVH",
                field="channels",
            )
        if joint not in chans:
            order.append(joint)
            chans[joint] = []
        chans[joint].append(channel)
    names = tuple(f"{j}.{c}" for j in order for c in chans[j])
    if names != motion.channels:
        raise MotionValidationError(
            "a motion without a skeleton must list each joint's channels together",
            field="channels",
        )
    return Skeleton(
        tuple(Joint(name=j, parent=None, offset=(0.0, 0.0, 0.0), channels=tuple(chans[j])) for j in order)
    )


def _check_writable_name(name: str) -> None:
    """A joint name that reads back as itself: tokens joined by single spaces."""
    parts = name.split(" ")
    if not name or any(not p or not _TOKEN.fullmatch(p) or p in ("{", "}") for p in parts):
        raise MotionValidationError(
            f"joint name {name!r} cannot be written as BVH (empty, a brace, or whitespace "
            "other than single spaces)",
            field="skeleton",
        )


def format_bvh(motion: Motion, *, precision: int | str | None = 6) -> str:
    """BVH text of ``motion``.

    Parameters
    ----------
    motion : Motion
        Written with its skeleton (a motion without one gets a flat skeleton
        of ROOTs, one per channel prefix).
    precision : int, "source" or None
        Decimals of every value (``%.{precision}f``), default 6. ``"source"``
        uses the decimals the motion was read with (``motion.source_precision``)
        and falls back to exact when unknown; None writes the shortest exact
        form of each float (lossless, slower).
    """
    if precision == "source":
        precision = motion.source_precision
    if precision is not None:
        if isinstance(precision, bool) or not isinstance(precision, (int, np.integer)):
            raise MotionValidationError(
                f"precision must be an int, 'source' or None, got {precision!r}", field="precision"
            )
        if not 0 <= precision <= _MAX_PRECISION:
            raise MotionValidationError(
                f"precision must be within 0..{_MAX_PRECISION}, got {precision}", field="precision"
            )
    skeleton = motion.skeleton if motion.skeleton is not None else _default_skeleton(motion)
    for joint in skeleton.joints:
        _check_writable_name(joint.name)
    parts, order = _hierarchy_lines(skeleton)
    parts.append("MOTION")
    parts.append(f"Frames: {motion.n_frames}")
    parts.append(f"Frame Time: {motion.frame_time!r}")
    head = "\n".join(parts) + "\n"
    frames = motion.data.T  # (n_frames, n_channels), a view
    if order != sorted(order):
        # Joints not in depth-first order (a skeleton built by hand or from
        # JSON): write the columns in the order the hierarchy names them.
        column = {name: i for i, name in enumerate(motion.channels)}
        rows = [column[f"{skeleton.joints[j].name}.{c}"] for j in order for c in skeleton.joints[j].channels]
        frames = motion.data[rows].T
    chunks = [head]
    # Chunks of ~16k values: the digit matrices stay in cache and the
    # temporaries (Python floats for %-formatting) stay small.
    step = max(1, _WRITE_CHUNK_VALUES // motion.n_channels)
    for start in range(0, motion.n_frames, step):
        block = frames[start : start + step]
        text = None if precision is None else _format_fixed(block, int(precision))
        if text is None:
            text = _format_percent(block, precision)
        chunks.append(text)
    return "".join(chunks)


def _format_percent(block: np.ndarray, precision: int | None) -> str:
    """Rows of ``block`` (n_frames, n_channels) through one %-format call.

    The C formatter loops; used for exact output (``%r``) and for values too
    large for :func:`_format_fixed`.
    """
    cell = "%r" if precision is None else f"%.{precision}f"
    row = " ".join([cell] * block.shape[1]) + "\n"
    if precision is not None:
        # Round first so tiny negatives print "0.000000", not "-0.000000"
        # (adding 0.0 turns -0.0 into 0.0).
        block = np.round(block, precision) + 0.0
    return (row * block.shape[0]) % tuple(block.ravel().tolist())


def _format_fixed(block: np.ndarray, precision: int) -> str | None:
    """Rows of ``block`` (n_frames, n_channels) as ``%.{precision}f`` text, vectorised.

    Each value becomes the integer ``round(x · 10^p)``; its decimal digits are
    cut out column by column into a byte matrix (sign, digits, point,
    separator), unused leading columns hold NUL and are dropped at the end.
    No Python object per value, so it runs at NumPy speed. Rounding is of
    ``x · 10^p`` in binary, so a value within 1e-16 relative of a decimal tie
    may round the other way than printf would: still within half a unit of
    the last decimal. Returns None when a value is too large for exact
    integers (|x| · 10^p ≥ 2^53); the caller then uses printf formatting.
    """
    n_frames, n_channels = block.shape
    scaled = np.rint(block * (10.0**precision))
    if scaled.size == 0 or not np.all(np.abs(scaled) < 2.0**53):
        return None
    ints = scaled.astype(np.int64).ravel()
    negative = ints < 0
    magnitude = np.abs(ints)
    largest = int(magnitude.max())
    n_digits = max(precision + 1, len(str(largest)))  # all digit columns
    n_int = n_digits - precision  # integer-part columns (≥ 1)
    dot = 1 if precision else 0
    width = 1 + n_digits + dot + 1  # sign, digits, '.', separator
    chars = np.zeros((ints.size, width), dtype=np.uint8)
    # integer digits actually needed per value (≥ 1, the units digit)
    int_part = magnitude // (10**precision)
    used = np.ones(ints.size, dtype=np.int64)
    for k in range(1, n_int):
        used += int_part >= 10**k
    remaining = magnitude.copy()
    for column in range(n_digits - 1, -1, -1):  # least significant first
        remaining, digit = np.divmod(remaining, 10)
        target = 1 + column + (dot if column >= n_int else 0)
        chars[:, target] = digit + ord("0")
    for column in range(n_int - 1):  # blank the leading zeros of the integer part
        blank = used < n_int - column
        chars[blank, 1 + column] = 0
    if negative.any():
        rows = np.flatnonzero(negative)
        chars[rows, n_int - used[rows]] = ord("-")
    if dot:
        chars[:, 1 + n_int] = ord(".")
    separators = np.full(n_channels, ord(" "), dtype=np.uint8)
    separators[-1] = ord("\n")
    chars[:, -1] = np.tile(separators, n_frames)
    flat = chars.ravel()
    return flat[flat != 0].tobytes().decode("ascii")


def write_bvh(motion: Motion, path: str | os.PathLike[str], *, precision: int | str | None = 6) -> None:
    """Write ``motion`` as a BVH file (see :func:`format_bvh`)."""
    text = format_bvh(motion, precision=precision)
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(text)
