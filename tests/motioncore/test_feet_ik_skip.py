"""The feet stage's leg IK runs only where the root's correction leaves the output's
feet sliding more than the input's own; an input with no foot near the ground says so."""

from __future__ import annotations

import dataclasses

import numpy as np

from motioncore import Motion
from motioncore import foot_contact as fc
from motioncore.foot_contact import analyse_feet, plant_feet

from tests.motioncore.test_foot_contact import PERIOD, _kneed, _slide, _walker

LEG_ROTATIONS = ("LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg", "RightFoot")


def _with(motion: Motion, data: np.ndarray) -> Motion:
    return Motion(data, motion.channels, motion.frame_time, motion.skeleton)


def _slow_root_walker() -> Motion:
    """The knee walker whose root advances 10% less than its stance legs sweep: its
    own stance feet slide back a little (planted share about 0.04, under the 0.2
    that makes a clip in-place)."""
    walker = _kneed(_walker(6 * PERIOD))
    data = walker.data.copy()
    data[walker.channel_index("Hips.Zposition")] *= 0.9
    return _with(walker, data)


def _leg_rows(motion: Motion) -> list[int]:
    return [i for i, c in enumerate(motion.channels)
            if c.split(".")[0] in LEG_ROTATIONS and c.endswith("rotation")]


def test_feet_that_slide_no_more_than_the_inputs_keep_the_inputs_legs() -> None:
    motion = _slow_root_walker()
    fin = analyse_feet(motion)
    assert fin.skip is None and 0.02 < fin.planted_share < fc.PLANTED_SHARE
    out, info = plant_feet(motion, motion.data, feet_input=fin)
    root_only, _ = plant_feet(motion, motion.data, ik=False, feet_input=fin)
    assert info.ran and info.legs_pinned == 0 and info.max_leg_shift == 0.0
    np.testing.assert_array_equal(out, root_only)
    np.testing.assert_array_equal(out[_leg_rows(motion)], motion.data[_leg_rows(motion)])
    assert info.ik_skipped.startswith("after the root's correction the output's feet near the ground")
    assert f"no more than the input's {fin.planted_share:.3f}" in info.note()
    assert "; no leg IK: " in info.note() and "two-bone IK" not in info.note()
    # The same output held to stricter feet than the input's own: the IK would bend
    # both legs (what the skip saves), pinning them harder than the input pins its feet.
    strict, info_strict = plant_feet(motion, motion.data,
                                     feet_input=dataclasses.replace(fin, planted_share=0.0))
    assert info_strict.legs_pinned == 2 and not info_strict.ik_skipped
    assert not np.array_equal(strict[_leg_rows(motion)], motion.data[_leg_rows(motion)])
    assert _slide(motion, strict) < _slide(motion, out) < _slide(motion)


def test_feet_the_root_cannot_plant_still_get_the_ik() -> None:
    # exactly planted input, legs that sweep 8% less: the root's speed bound leaves
    # the feet sliding far more than the input's (about 0), so the legs are held
    motion = _kneed(_walker(6 * PERIOD))
    short = motion.data.copy()
    for c in ("LeftUpLeg.Xrotation", "RightUpLeg.Xrotation"):
        short[motion.channel_index(c)] *= 0.92
    out, info = plant_feet(motion, short)
    assert info.legs_pinned == 2 and info.ik_skipped == ""
    assert "two-bone IK" in info.note() and "no leg IK" not in info.note()


def test_ik_false_says_nothing_of_a_skip() -> None:
    motion = _slow_root_walker()
    _, info = plant_feet(motion, motion.data, ik=False)
    assert info.ran and info.ik_skipped == "" and "no leg IK" not in info.note()


def _rising_feet(n_frames: int) -> Motion:
    """The knee walker whose feet rise steadily: only the first few frames are
    near the ground."""
    walker = _kneed(_walker(n_frames))
    data = walker.data.copy()
    for c in ("LeftFoot.Yposition", "RightFoot.Yposition"):
        data[walker.channel_index(c)] += np.linspace(0.0, 30.0, n_frames)
    return _with(walker, data)


def test_no_foot_near_the_ground_for_6_frames_is_said_not_inf() -> None:
    motion = _rising_feet(20)
    feet = [i for i, j in enumerate(motion.skeleton.joints) if j.name.endswith("Foot")]
    assert fc._planted_share(fc.chain_positions(motion, feet)) == np.inf
    fin = analyse_feet(motion)
    assert fin.skip == ("the input's feet are not planted (no foot stays near the ground "
                        "for 6 frames); left as they are")
    out, info = plant_feet(motion, motion.data)
    assert not info.ran and "inf" not in info.note()
    assert info.note() == f"feet not planted: {fin.skip}"
    np.testing.assert_array_equal(out, motion.data)
