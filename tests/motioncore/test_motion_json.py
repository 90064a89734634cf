"""The JSON form: exact round trip and validation naming the field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motioncore import MotionValidationError, format_bvh, motion_from_json, motion_to_json, parse_bvh, read_bvh


def _base(**changes):
    obj = {"fps": 120.0, "channels": ["Hips.Xposition", "Hips.Zrotation"], "data": [[0.0, 1.0, 2.0], [5.0, 6.0, 7.5]]}
    obj.update(changes)
    return obj


def test_minimal_form():
    m = motion_from_json(_base())
    assert m.data.shape == (2, 3) and m.fps == pytest.approx(120.0)
    assert m.skeleton is None
    np.testing.assert_array_equal(m.data[1], [5.0, 6.0, 7.5])
    # ints are numbers too
    assert motion_from_json(_base(data=[[0, 1, 2], [3, 4, 5]])).data.dtype == np.float64


def test_frame_time_wins_and_survives_exactly():
    m = motion_from_json(_base(fps=120.0, frame_time=0.0083333))
    assert m.frame_time == 0.0083333
    out = motion_to_json(m)
    assert out["frame_time"] == 0.0083333 and out["fps"] == pytest.approx(1 / 0.0083333)
    assert motion_from_json(json.loads(json.dumps(out))).frame_time == 0.0083333


def test_skeleton_lets_a_bvh_motion_go_back_to_bvh(fixtures_dir):
    m = read_bvh(fixtures_dir / "two_roots_end_site_case.bvh")
    obj = json.loads(json.dumps(motion_to_json(m)))
    joints = obj["skeleton"]["joints"]
    assert joints[0]["parent"] is None and joints[1]["parent"] == "Actor" and joints[2]["parent"] is None
    assert joints[1]["end_site"] == [1.0, 0.0, 0.0] and joints[0]["end_site"] is None
    back = motion_from_json(obj)
    assert format_bvh(back) == format_bvh(m)
    assert parse_bvh(format_bvh(back)).skeleton == m.skeleton


@pytest.mark.parametrize(
    "changes, field, words",
    [
        ({"data": [[0.0, 1.0, 2.0], [5.0, 6.0]]}, "data", "unequal length"),
        ({"data": [[0.0, 1.0, "2"], [5.0, 6.0, 7.0]]}, "data", "data[0][2] (channel 0, frame 2, 0-based) must be a number, got str"),
        ({"data": [[0.0, None, 2.0], [5.0, 6.0, 7.0]]}, "data", "data[0][1] (channel 0, frame 1, 0-based) must be a number, got NoneType"),
        ({"data": [[0.0, True, 2.0], [5.0, 6.0, 7.0]]}, "data", "bool"),
        ({"data": [[0.0, float("nan"), 2.0], [5.0, 6.0, 7.0]]}, "data", "non-finite value (nan) at channel 'Hips.Xposition' (0), frame 1"),
        ({"data": [[0.0, float("inf"), 2.0], [5.0, 6.0, 7.0]]}, "data", "non-finite value (inf)"),
        ({"data": [[0.0, 10**400, 2.0], [5.0, 6.0, 7.0]]}, "data", "range"),
        ({"data": [[], []]}, "data", "empty"),
        ({"data": []}, "data", "non-empty"),
        ({"data": [[1.0, 2.0, 3.0]]}, "data", "1 rows for 2 channels"),
        ({"data": "1 2 3"}, "data", "list of rows"),
        ({"data": [[[1.0], [2.0], [3.0]], [[1.0], [2.0], [3.0]]]}, "data", "number"),
        ({"channels": ["Hips.Xposition", "Hips.Xposition"]}, "channels", "duplicate channel name"),
        ({"channels": ["Hips.Xposition", 3]}, "channels", "channels[1]"),
        ({"channels": []}, "channels", "non-empty"),
        ({"fps": 0}, "fps", "> 0"),
        ({"fps": -30}, "fps", "> 0"),
        ({"fps": "fast"}, "fps", "must be a number"),
        ({"fps": None}, "fps", "missing"),
        ({"frame_time": 0.0}, "frame_time", "> 0"),
        ({"frame_time": [0.1]}, "frame_time", "must be a number"),
        ({"fps": 30.0, "frame_time": 1 / 120}, "frame_time", "fps 30 and frame_time 0.00833333333 s disagree"),
        ({"fps": 30.0, "frame_time": 1 / 29.97}, "frame_time", "disagree"),
        ({"fps": "fast", "frame_time": 1 / 120}, "fps", "must be a number"),
        ({"skeleton": {"joints": []}}, "skeleton.joints", "empty"),
        ({"skeleton": {"bones": []}}, "skeleton", "joints"),
        ({"skeleton": {"joints": [{"name": "Hips", "parent": "Nobody", "offset": [0, 0, 0], "channels": ["Xposition", "Zrotation"]}]}}, "skeleton.joints[0].parent", "Nobody"),
        ({"skeleton": {"joints": [{"name": "Hips", "parent": None, "offset": [0, 0], "channels": ["Xposition", "Zrotation"]}]}}, "skeleton.joints[0].offset", "3 numbers"),
        ({"skeleton": {"joints": [{"name": "Hips", "parent": None, "offset": [0, 0, 0], "channels": ["Xposition", "Wrotation"]}]}}, "skeleton.joints[0].channels", "Wrotation"),
        ({"skeleton": {"joints": [{"name": "Hips", "parent": None, "offset": [0, 0, 0], "channels": ["Xposition"]}]}}, "skeleton", "do not match"),
        ({"skeleton": {"joints": [{"name": "Hips", "parent": None, "offset": [0, 0, 0], "channels": ["Xposition", "Zrotation"], "end_site": "no"}]}}, "skeleton.joints[0].end_site", "3 numbers"),
    ],
)
def test_validation_names_the_field(changes, field, words):
    with pytest.raises(MotionValidationError) as info:
        motion_from_json(_base(**changes))
    assert info.value.field == field
    assert words in str(info.value)


@pytest.mark.parametrize("frame_time", [1 / 120, 0.0083333, 0.008333, 0.00833334])
def test_fps_beside_a_rounded_frame_time_is_one_frame_rate(frame_time):
    # Files write rounded frame times (BVH: 7 decimals); those agree with fps 120.
    m = motion_from_json(_base(fps=120.0, frame_time=frame_time))
    assert m.frame_time == frame_time  # frame_time is the exact one, as before
    again = motion_from_json(motion_to_json(m))  # and motion_to_json's pair reads back
    assert again.frame_time == m.frame_time


@pytest.mark.parametrize("obj", [None, [], "x", 3, {"channels": ["a"]}, {"data": [[1]]}])
def test_not_a_motion_object(obj):
    with pytest.raises(MotionValidationError):
        motion_from_json(obj)


def test_duplicate_joint_names_in_skeleton():
    joint = {"name": "Hips", "parent": None, "offset": [0, 0, 0], "channels": ["Xposition"]}
    obj = _base(channels=["Hips.Xposition", "Hips.Xposition"], skeleton={"joints": [joint, dict(joint)]})
    with pytest.raises(MotionValidationError, match="duplicate"):
        motion_from_json(obj)


def test_input_is_not_modified_and_output_is_plain_json():
    obj = _base()
    snapshot = json.dumps(obj)
    m = motion_from_json(obj)
    assert json.dumps(obj) == snapshot
    out = motion_to_json(m)
    assert json.loads(json.dumps(out))["data"] == obj["data"]
    assert not m.data.flags.writeable


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from motioncore import Motion  # noqa: E402

_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=20,
)
_keys = st.sampled_from(["fps", "frame_time", "channels", "data", "skeleton", "joints", "name", "parent", "offset", "end_site"])


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    st.fixed_dictionaries(
        {},
        optional={
            "fps": _json | st.floats(0.1, 500),
            "frame_time": _json,
            "channels": _json | st.just(["A.Xposition", "A.Zrotation"]),
            "data": _json | st.just([[1.0, 2.0], [3.0, 4.0]]),
            "skeleton": _json
            | st.fixed_dictionaries({"joints": st.lists(st.dictionaries(_keys, _json, max_size=6), max_size=3)}),
        },
    )
)
def test_arbitrary_json_gives_a_motion_or_a_validation_error(obj):
    try:
        m = motion_from_json(obj)
    except MotionValidationError:
        return
    assert isinstance(m, Motion) and m.frame_time > 0


def test_fps_and_values_outside_the_motion_range_name_their_field():
    base = {"fps": 30, "channels": ["a", "b"], "data": [[0.0, 1.0], [2.0, 3.0]]}
    with pytest.raises(MotionValidationError, match=r"fps 1e\+300 is outside") as info:
        motion_from_json({**base, "fps": 1e300})
    assert info.value.field == "fps"
    with pytest.raises(MotionValidationError, match="channel 'b' .1., frame 0") as info:
        motion_from_json({**base, "data": [[0.0, 1.0], [1e200, 3.0]]})
    assert info.value.field == "data"


@pytest.mark.parametrize("member", ["offset", "end_site"])
def test_an_offset_beyond_the_value_limit_is_refused_naming_its_field(fixtures_dir, member):
    """The core bounds a JSON skeleton's offsets as the BVH parser bounds OFFSETs
    (±1e9): forward kinematics overflows on ~1e154 and the pose report read nan."""
    obj = motion_to_json(read_bvh(fixtures_dir / "cmu_12_01_walk_40frames.bvh"))
    joint = next(i for i, j in enumerate(obj["skeleton"]["joints"]) if j.get(member) is not None)
    obj["skeleton"]["joints"][joint][member] = [0.0, 1e200, 0.0]
    with pytest.raises(MotionValidationError) as info:
        motion_from_json(obj)
    assert info.value.field == f"skeleton.joints[{joint}].{member}"
    assert "±1e+09" in str(info.value)
