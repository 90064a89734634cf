"""Hostile BVH text (issue 15 §1): parsing is linear in the input for every
token kind, errors quote a bounded part of what they name, and reading the
MOTION block piece by piece gives exactly what one read of it gives."""

from __future__ import annotations

import time

import numpy as np
import pytest

from motioncore import bvh, format_bvh, parse_bvh
from motioncore.errors import BVHParseError
from tests.service.conftest import walk_motion

HEAD = (
    "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
    " End Site\n {\n OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n"
)


def _with(old: str, new: str) -> str:
    assert old in HEAD
    return HEAD.replace(old, new, 1) + "0 0 0\n"


# Each family: n -> a file about n characters long that must be refused (or
# read) in time linear in n. The first one is the issue's reproduction.
FAMILIES = {
    "motion_digit_run": lambda n: HEAD + "0 0 " + "9" * n + "x\n",
    "motion_fraction_run": lambda n: HEAD + "0 0 1." + "9" * n + "x\n",
    "motion_exponent_run": lambda n: HEAD + "0 0 1e" + "9" * n + "x\n",
    "motion_dots": lambda n: HEAD + "0 0 " + "1." * (n // 2) + "\n",
    "motion_signs": lambda n: HEAD + "0 0 " + "+-" * (n // 2) + "1\n",
    "motion_blank_run": lambda n: HEAD + "0 0 " + " \t" * (n // 2) + "x\n",
    "motion_many_values_then_bad": lambda n: HEAD + "0 " * (n // 2) + "x\n",
    "motion_many_lines_then_bad": lambda n: HEAD + "0 0 0\n" * (n // 6) + "0 0 x\n",
    "offset": lambda n: _with(" OFFSET 0 0 0", " OFFSET 0 0 " + "9" * n + "x"),
    "frame_time": lambda n: _with("0.033333", "9" * n + "x"),
    "frames": lambda n: _with("Frames: 1", "Frames: " + "9" * n + "x"),
    "joint_name": lambda n: _with("ROOT Hips", "ROOT " + "H" * n),
    "joint_name_words": lambda n: _with("ROOT Hips", "ROOT " + "H " * (n // 2)),
    "channel_count": lambda n: _with("CHANNELS 3", "CHANNELS " + "9" * n),
    "channel_name": lambda n: _with("Zposition", "Z" * n),
}


def _parse_seconds(text: bytes) -> float:
    """CPU seconds of this process: other work on a shared machine does not
    count (on the wall clock, a load of 13 once made 16x the input read 66x)."""
    start = time.process_time()
    try:
        parse_bvh(text)
    except BVHParseError:
        pass
    return time.process_time() - start


def _best_parse_seconds(text: bytes, repeat: int = 5) -> float:
    return min(_parse_seconds(text) for _ in range(repeat))


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_parse_time_grows_no_faster_than_the_input(family):
    """16× the input may take 16× the time (linear); allowed < 48× (a shared,
    noisy machine; caches). The old patterns took 256× (quadratic: 2k digits
    0.56 s, 16k digits 26 s). Sizes are timed in interleaved rounds, best of 7,
    so a burst of load hits both alike."""
    make = FAMILIES[family]
    small, large = make(1 << 13).encode(), make(1 << 17).encode()
    t_small = t_large = float("inf")
    for _ in range(7):
        t_small = min(t_small, _parse_seconds(small))
        t_large = min(t_large, _parse_seconds(large))
    floor = 5e-4  # below this, fixed costs and timer noise dominate a ratio
    assert t_large / max(t_small, floor) < 48, f"{family}: 8k chars {t_small:.5f} s, 128k chars {t_large:.5f} s"
    assert t_large < 1.0, f"{family}: 128k characters took {t_large:.2f} s"


def test_the_issue_reproduction_is_refused_at_once_naming_its_place():
    text = (HEAD + "0 0 " + "9" * 30000 + "x\n").encode()
    assert len(text) > 30000
    assert _best_parse_seconds(text, repeat=3) < 0.5
    with pytest.raises(BVHParseError) as info:
        parse_bvh(text)
    assert (info.value.line, info.value.column) == (14, 5)
    assert "30001 characters" in str(info.value) and "frame 0 (0-based" in str(info.value)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_errors_quote_a_bounded_part_of_the_input(family):
    try:
        parse_bvh(FAMILIES[family](1 << 18))
    except BVHParseError as exc:
        assert len(str(exc)) < 300, str(exc)[:400]


def test_long_header_tokens_and_names_are_refused_with_their_place():
    with pytest.raises(BVHParseError, match="more than 4096 characters") as info:
        parse_bvh(_with(" OFFSET 0 0 0", " OFFSET 0 0 " + "1" * 5000))
    assert (info.value.line, info.value.column) == (4, 13)
    with pytest.raises(BVHParseError, match="name of more than 4096") as info:
        parse_bvh(_with("ROOT Hips", "ROOT " + "ab " * 2000))
    assert info.value.line == 2
    # A long but sane name still reads.
    name = " ".join(["Hips"] * 100)
    assert parse_bvh(_with("ROOT Hips", "ROOT " + name)).skeleton.joints[0].name == name


def test_a_motion_token_longer_than_a_piece_is_refused_with_its_place(monkeypatch):
    monkeypatch.setattr(bvh, "_PIECE_BYTES", 64)
    text = HEAD + "1 2 3\n4 5 " + "7" * 300 + "\n7 8 9\n"
    with pytest.raises(BVHParseError, match="token of more than 64 bytes") as info:
        parse_bvh(text)
    assert (info.value.line, info.value.column) == (15, 5)


# -- pieces: the same answer as one read ---------------------------------------


@pytest.fixture
def small_pieces(monkeypatch):
    monkeypatch.setattr(bvh, "_PIECE_BYTES", 97)  # a few lines a piece, cut mid-line too


@pytest.mark.parametrize("layout", ["lf", "crlf", "cr", "two_lines_per_frame", "one_line", "blank_lines"])
def test_pieces_read_what_one_read_reads(small_pieces, layout):
    motion = walk_motion(40)
    text = format_bvh(motion)
    head, _, block = text.partition("Frame Time: ")
    frame_time, _, rows = block.partition("\n")
    lines = rows.strip("\n").split("\n")
    if layout == "crlf":
        rows = "\r\n".join(lines) + "\r\n"
    elif layout == "cr":
        rows = "\r".join(lines) + "\r"
    elif layout == "two_lines_per_frame":
        rows = "".join(" ".join(ln.split()[:7]) + "\n" + " ".join(ln.split()[7:]) + "\n" for ln in lines)
    elif layout == "one_line":
        rows = " ".join(lines) + "\n"
    elif layout == "blank_lines":
        rows = "\n\n".join(lines) + "\n\n\n"
    out = parse_bvh(head + "Frame Time: " + frame_time + "\n" + rows)
    expected = np.loadtxt(lines).T
    np.testing.assert_array_equal(out.data, expected)
    assert out.data.flags.c_contiguous and not out.data.flags.writeable


@pytest.mark.parametrize("bad_line", [3, 17, 39])
def test_pieces_keep_the_line_and_column_of_an_error(small_pieces, bad_line):
    motion = walk_motion(40)
    lines = format_bvh(motion).split("\n")
    first_row = lines.index("MOTION") + 3
    index = first_row + bad_line - 1
    values = lines[index].split(" ")
    values[10] = "oops"
    lines[index] = " ".join(values)
    with pytest.raises(BVHParseError) as info:
        parse_bvh("\n".join(lines))
    assert info.value.line == index + 1
    assert info.value.column == len(" ".join(values[:10])) + 2
    assert f"in frame {bad_line - 1} (0-based; " in str(info.value)


def test_pieces_find_a_short_row_and_an_overflow(small_pieces):
    motion = walk_motion(40)
    lines = format_bvh(motion).split("\n")
    first_row = lines.index("MOTION") + 3
    short = list(lines)
    short[first_row + 20] = " ".join(short[first_row + 20].split()[:-1])
    with pytest.raises(BVHParseError, match=r"the row of frame 20 \(0-based\) has 14 values where 15") as info:
        parse_bvh("\n".join(short))
    assert info.value.line == first_row + 21
    huge = list(lines)
    values = huge[first_row + 30].split(" ")
    values[4] = "1e999"
    huge[first_row + 30] = " ".join(values)
    with pytest.raises(BVHParseError, match=r"'1e999' in frame 30 \(0-based; channel 'Hips.Xrotation'\) overflows") as info:
        parse_bvh("\n".join(huge))
    assert (info.value.line, info.value.column) == (first_row + 31, len(" ".join(values[:4])) + 2)


# -- the valid range of a motion (issue 15 §2) ----------------------------------


@pytest.mark.parametrize("frame_time", ["1e-300", "1e-7", "3601", "1e300"])
def test_a_frame_time_outside_the_range_is_refused_with_its_place(frame_time):
    with pytest.raises(BVHParseError, match=r"outside \[1e-06, 3600\] s") as info:
        parse_bvh(_with("0.033333", frame_time))
    assert (info.value.line, info.value.column) == (13, 13)


@pytest.mark.parametrize("frame_time", ["1e-6", "0.000001", "3600"])
def test_the_frame_time_range_is_inclusive(frame_time):
    assert parse_bvh(_with("0.033333", frame_time)).frame_time == float(frame_time)


@pytest.mark.parametrize("value", ["1e308", "-1.5e9", "1000000001", "1e200"])
def test_a_value_outside_the_range_names_channel_frame_and_place(value):
    text = HEAD + "0 0 0\n1 2 3\n4 " + value + " 6\n"
    with pytest.raises(BVHParseError, match=r"in frame 2 \(0-based; channel 'Hips.Yposition'\) is outside ±1e\+09") as info:
        parse_bvh(text)
    assert (info.value.line, info.value.column) == (16, 3)


def test_values_at_the_bound_read():
    out = parse_bvh(HEAD + "1e9 -1e9 0\n")
    assert out.data[:, 0].tolist() == [1e9, -1e9, 0.0]


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
@pytest.mark.parametrize("bad", ["oops", "1e999", "short_row", "1e300"])
def test_small_pieces_report_what_one_piece_reports(monkeypatch, newline, bad):
    """Differential: the diagnosis that starts at the failing piece (the C reader
    read the ones before) names the same place as one walk from the start."""
    motion = walk_motion(40)
    lines = format_bvh(motion).split("\n")
    first = lines.index("MOTION") + 3
    index = first + 33
    values = lines[index].split(" ")
    if bad == "short_row":
        values = values[:-1]
    else:
        values[6] = bad
    lines[index] = " ".join(values)
    lines.insert(first + 10, "")  # a blank line among the rows
    text = newline.join(lines)
    errors = []
    for piece_bytes in (1 << 17, 97):
        monkeypatch.setattr(bvh, "_PIECE_BYTES", piece_bytes)
        with pytest.raises(BVHParseError) as info:
            parse_bvh(text)
        errors.append((str(info.value), info.value.line, info.value.column))
    assert errors[0] == errors[1]
    assert errors[0][1] == index + 2
