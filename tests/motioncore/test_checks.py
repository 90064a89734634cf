"""The shared input checks (motioncore/_checks.py) that the entry points call."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import Motion, detect_cycles, lct, retime
from motioncore._checks import as_frames, check_finite_frames, motion_input, positive_number
from motioncore.errors import MotionValidationError, ParameterError


@pytest.mark.parametrize("value", ["fast", None, [1.0], 0, -2.5, math.nan, math.inf])
def test_positive_number_rejects_with_the_value_and_name(value):
    with pytest.raises(ParameterError) as info:
        positive_number(value, "fps")
    assert info.value.parameter == "fps"
    assert repr(value) in str(info.value)


def test_positive_number_error_class_and_unit():
    with pytest.raises(MotionValidationError) as info:
        positive_number(-1, "frame_time", unit=" s", error=MotionValidationError)
    assert info.value.field == "frame_time"
    assert "> 0 s" in str(info.value)
    assert positive_number("2.5", "fps") == 2.5


def test_as_frames_shapes_and_no_copy():
    x = np.arange(6.0)
    out = as_frames(x)
    assert out.shape == (1, 6) and np.shares_memory(out, x)
    y = np.ones((2, 3))
    assert as_frames(y) is y
    with pytest.raises(MotionValidationError, match=r"\(2, 2, 2\)"):
        as_frames(np.zeros((2, 2, 2)))
    with pytest.raises(ParameterError) as info:
        as_frames([["a", "b"]], error=ParameterError, name="x")
    assert info.value.parameter == "x"


def test_check_finite_frames_names_channel_and_frame():
    data = np.zeros((3, 5))
    data[2, 4] = np.nan
    with pytest.raises(MotionValidationError, match="channel 2, frame 4"):
        check_finite_frames(data)
    check_finite_frames(np.zeros((3, 5)))  # finite: no error


def test_entry_points_share_one_fps_message():
    x = np.sin(np.linspace(0, 12 * np.pi, 240))[None, :]
    messages = []
    for call in (
        lambda: detect_cycles(x, fps=-30.0),
        lambda: lct(x, block_length=8, fps=-30.0),
        lambda: Motion.from_fps(x, ["a"], fps=-30.0),
    ):
        with pytest.raises(ValueError) as info:
            call()
        messages.append(str(info.value))
    assert messages == ["fps must be a finite number > 0, got -30.0"] * 3


def test_retime_reports_the_non_finite_sample():
    x = np.zeros((2, 50))
    x[1, 7] = np.inf
    with pytest.raises(MotionValidationError, match=r"\(inf\) at channel 1, frame 7"):
        retime(x, fps=30.0, factor=2.0)


def test_check_finite_frames_refuses_values_beyond_the_limit_by_channel_name():
    from motioncore._checks import VALUE_LIMIT

    data = np.zeros((2, 4))
    data[1, 3] = -1e308
    with pytest.raises(MotionValidationError, match=r"-1e\+308 at channel 'b' \(1\), frame 3.*±1e\+09"):
        check_finite_frames(data, channels=("a", "b"))
    data[1, 3] = -VALUE_LIMIT  # the bound itself is inside
    check_finite_frames(data, channels=("a", "b"))


def test_motion_refuses_out_of_range_values_and_frame_times():
    with pytest.raises(MotionValidationError, match="channel 'x' .0., frame 1") as info:
        Motion(np.array([[0.0, 2e9]]), ("x",), 0.1)
    assert info.value.field == "data"
    for frame_time in (1e-300, 1e-7, 3601.0):
        with pytest.raises(MotionValidationError, match=r"outside \[1e-06, 3600\] s") as info:
            Motion(np.zeros((1, 3)), ("x",), frame_time)
        assert info.value.field == "frame_time"
    assert Motion(np.zeros((1, 3)), ("x",), 1e-6).fps == pytest.approx(1e6)


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_positive_number_refuses_a_bool(value):
    # fps=True is a mistake, not 1 fps (retime refused it; now every entry point does).
    with pytest.raises(ParameterError, match=r"fps must be a number > 0, got"):
        positive_number(value, "fps")


def test_motion_input_reads_a_motion_without_copying_and_checks_its_fps():
    m = Motion.from_fps(np.arange(12.0).reshape(2, 6), ["a", "b"], fps=120.0)
    data, fps, names = motion_input(m, None)
    assert data is m.data and fps == 120.0 and names == ("a", "b")
    assert motion_input(m, 120.0 * (1 + 1e-12))[1] == 120.0  # the motion's own rate, not the rounding
    with pytest.raises(ParameterError, match=r"fps=120\.00012 contradicts the motion's frame time \(120 fps\)"):
        motion_input(m, 120.00012)  # 1e-6 relative: allowed by harmonics before, a conflict now
    with pytest.raises(ParameterError, match="channels") as info:
        motion_input(m, None, ["b", "a"])
    assert info.value.parameter == "channels"


def test_motion_input_reads_an_array():
    x = np.arange(5.0)
    data, fps, names = motion_input(x, 30)
    assert data.shape == (1, 5) and np.shares_memory(data, x) and fps == 30.0 and names is None
    assert motion_input(np.zeros((2, 3)), 30, ["p", "q"])[2] == ("p", "q")
    with pytest.raises(ParameterError, match="fps is required for an array input"):
        motion_input(x, None)
    with pytest.raises(ParameterError, match="2 channel names for 1 channels"):
        motion_input(x, 30, ["p", "q"])
    with pytest.raises(MotionValidationError, match=r"both ≥ 1, got \(1, 0\)") as info:
        motion_input(np.zeros(0), 30)
    assert info.value.field == "data"
