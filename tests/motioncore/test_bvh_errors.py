"""Malformed BVH: a BVHParseError (a ValueError) naming line, column and what was expected."""

from __future__ import annotations

import pytest

from motioncore import BVHParseError, parse_bvh

GOOD = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 3 Xposition Yposition Zposition
\tJOINT Head
\t{
\t\tOFFSET 0 1 0
\t\tCHANNELS 1 Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 1 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.04
1 2 3 4
5 6 7 8
9 10 11 12
"""


def _error(text: str) -> BVHParseError:
    with pytest.raises(BVHParseError) as info:
        parse_bvh(text)
    err = info.value
    assert isinstance(err, ValueError)
    assert f"line {err.line}" in str(err)
    return err


def test_good_text_parses():
    assert parse_bvh(GOOD).data.shape == (4, 3)


def test_unknown_keyword():
    err = _error(GOOD.replace("\t\tCHANNELS 1 Zrotation", "\t\tCHANELS 1 Zrotation"))
    assert (err.line, err.column) == (9, 3)
    assert "CHANELS" in str(err) and "CHANNELS" in err.expected


def test_unknown_channel_name():
    err = _error(GOOD.replace("CHANNELS 1 Zrotation", "CHANNELS 1 Wrotation"))
    assert (err.line, err.column) == (9, 14)
    assert "Wrotation" in str(err) and "Zrotation" in err.expected


def test_missing_closing_brace():
    text = GOOD.replace("\t}\n}\nMOTION", "\t}\nMOTION")
    err = _error(text)
    assert err.line == 15 and err.column == 1  # MOTION arrives while Hips is open
    assert err.expected == "'}'" and "unbalanced" in str(err)


def test_extra_closing_brace():
    err = _error(GOOD.replace("}\nMOTION", "}\n}\nMOTION"))
    assert (err.line, err.column) == (16, 1)
    assert "unbalanced" in str(err) and "MOTION" in err.expected


def test_missing_motion_section():
    err = _error(GOOD.split("MOTION")[0])
    assert err.expected == "MOTION" and "missing MOTION" in str(err)
    assert err.line == 16  # the end of the text


def test_short_row_names_row_line_and_counts():
    text = GOOD.replace("5 6 7 8\n", "5 6 7\n")
    err = _error(text)
    assert "the row of frame 1 (0-based) has 3 values where 4 were expected" in str(err)
    assert err.line == 20 and err.column == 6  # just past "5 6 7"


def test_truncated_last_frame():
    err = _error(GOOD.rstrip("\n")[:-3])  # the file ends in "9 10 1": 3 values of 4
    assert "the row of frame 2 (0-based) has 3 values where 4 were expected" in str(err)
    assert err.line == 21


@pytest.mark.parametrize("word", ["abc", "1_0", "0x10", "1.2.3", "--1", "١"])
def test_word_where_a_number_was_expected(word):
    err = _error(GOOD.replace("5 6 7 8", f"5 {word} 7 8"))
    assert (err.line, err.column) == (20, 3)
    assert repr(word) in str(err) and "frame 1 (0-based" in str(err)
    assert err.expected == "a number"


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-Infinity", "1e999"])
def test_non_finite_values(value):
    err = _error(GOOD.replace("9 10 11 12", f"9 10 {value} 12"))
    assert (err.line, err.column) == (21, 6)
    assert "finite" in err.expected


@pytest.mark.parametrize("frame_time", ["0", "-0.04", "0.0", "nan", "1e-400", "abc"])
def test_zero_negative_or_bad_frame_time(frame_time):
    err = _error(GOOD.replace("Frame Time: 0.04", f"Frame Time: {frame_time}"))
    assert (err.line, err.column) == (18, 13)
    assert "frame time" in err.expected


def test_offset_word_and_missing_offset():
    err = _error(GOOD.replace("OFFSET 0 1 0\n\t\tCHANNELS", "OFFSET 0 x 0\n\t\tCHANNELS"))
    assert (err.line, err.column) == (8, 12)
    err = _error(GOOD.replace("\t\tOFFSET 0 1 0\n\t\tCHANNELS", "\t\tCHANNELS"))
    assert err.expected == "OFFSET"


def test_bad_frames_header():
    err = _error(GOOD.replace("Frames: 3", "Frames: three"))
    assert (err.line, err.column) == (17, 9) and "whole number" in err.expected
    err = _error(GOOD.replace("Frames: 3", "Frams: 3"))
    assert (err.line, err.column) == (17, 1) and err.expected == "Frames:"


def test_frames_and_frame_time_forms():
    for a, b in [("Frames:3", "Frame Time:0.04"), ("FRAMES : 3", "FRAME TIME : 0.04"), ("Frames:\t3", "FrameTime:\t0.04")]:
        m = parse_bvh(GOOD.replace("Frames: 3", a).replace("Frame Time: 0.04", b))
        assert m.frame_time == 0.04 and m.n_frames == 3


def test_empty_and_headerless_texts():
    for text in ["", "   \n", "\ufeff", "MOTION\n"]:
        err = _error(text)
        assert err.expected in ("HIERARCHY", "ROOT")
    err = _error(GOOD.split("1 2 3 4")[0])
    assert "no frames" in str(err)


def test_duplicate_joint_names_and_channels():
    err = _error(GOOD.replace("JOINT Head", "JOINT Hips"))
    assert "duplicate joint name 'Hips'" in str(err) and err.line == 6
    err = _error(GOOD.replace("CHANNELS 3 Xposition Yposition Zposition", "CHANNELS 3 Xposition Xposition Zposition"))
    assert "twice" in str(err)


def test_too_deep_nesting_is_an_error_not_a_recursion_error():
    depth = 5000
    text = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n" + "JOINT j{}\n{\nOFFSET 0 0 0\n" * depth
    text = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n" + "".join(f"JOINT j{i}\n{{\nOFFSET 0 0 0\n" for i in range(depth))
    err = _error(text)
    assert "nested" in str(err)


def test_huge_counts_are_errors():
    err = _error(GOOD.replace("CHANNELS 1 Zrotation", "CHANNELS 99999999999999999999999 Zrotation"))
    assert "at most 6" in err.expected
    err = _error(GOOD.replace("CHANNELS 1 Zrotation", "CHANNELS " + "9" * 5000 + " Zrotation"))
    assert err.line == 9


def test_values_but_no_channels():
    text = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n1 2\n"
    assert "no channels" in str(_error(text))


@pytest.mark.parametrize("line, old, new, bad", [
    (4, "\tOFFSET 0 0 0", "\tOFFSET 0 1e300 0", "1e300"),
    (8, "\t\tOFFSET 0 1 0\n\t\tCHANNELS", "\t\tOFFSET -1.5e9 1 0\n\t\tCHANNELS", "-1.5e9"),
    (12, "\t\t\tOFFSET 0 1 0", "\t\t\tOFFSET 0 1 1000000001", "1000000001"),  # the End Site
])
def test_an_offset_outside_the_sample_bound_names_its_line(line, old, new, bad):
    from motioncore.motion import VALUE_LIMIT

    assert old in GOOD
    err = _error(GOOD.replace(old, new, 1))
    assert (err.line, err.column) == (line, new.index(bad) + 1)
    assert f"'{bad}' is outside ±{VALUE_LIMIT:g}" in str(err)


def test_an_offset_at_the_sample_bound_parses():
    motion = parse_bvh(GOOD.replace("\tOFFSET 0 0 0", "\tOFFSET 0 -1e9 1e9", 1))
    assert motion.skeleton.joints[0].offset == (0.0, -1e9, 1e9)
