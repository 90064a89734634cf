"""A loop's Euler channels end on its first frame's branch (pose_signals.loop_on_first_branch).

A rotation that winds round the gimbal pole over a loop closes as a rotation
but not in channel values: the PFNN NewCaptures10 11.01 s loop's
LeftForeArm went 2.7 → 542.5 (Z) and 10.5 → −529.1 (X) at the seam. The
branch change is moved to where the rotation passes nearest the pole, where
interpolating the channels barely turns the joint.
"""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import retime
from motioncore.pose_signals import loop_on_first_branch, quat_from_euler, root_motion_joint
from motioncore.rotations import rotation_rows
from tests.conftest import read_corpus_motion

CHANNELS = ("Hips.Xposition", "Hips.Yposition", "Hips.Zposition", "Hips.Zrotation", "Hips.Yrotation",
            "Hips.Xrotation", "LeftForeArm.Zrotation", "LeftForeArm.Yrotation", "LeftForeArm.Xrotation")
ARM = [6, 7, 8]
N = 240
NEAREST = 150  # the frame where the forearm passes nearest the pole


def winding_forearm(pole_deg: float = 0.3) -> np.ndarray:
    """A loop [shape=(9, N)] whose forearm (ZYX) turns once round the gimbal pole:
    Z gains 360° while X loses 360° (their sum, what the pole keeps, stays), Y
    passes ``pole_deg`` from −90° at frame NEAREST; the rotation closes (frame N is
    frame 0's rotation), its channels do not (as the undo writes them: continuous)."""
    t = np.arange(N) / N
    swing = np.clip((np.arange(N) - NEAREST) / 12.0, -1.0, 1.0)  # the turn is made near the pole
    phi = 180.0 * (swing + 1.0) + 20.0 * np.sin(2 * np.pi * t)
    phi -= phi[0]
    data = np.zeros((len(CHANNELS), N))
    data[0] = 10.0 * t  # the root walks on and turns: skipped
    data[1] = 90.0
    data[4] = 30.0 * t
    data[6] = 5.0 + phi
    data[7] = -90.0 + pole_deg + 30.0 * (1 - np.cos(2 * np.pi * (np.arange(N) - NEAREST) / N))
    data[8] = 12.0 - phi
    return data


def _same_rotations(a: np.ndarray, b: np.ndarray) -> float:
    """The largest angle (degrees) between the rotations of two ZYX triples [shape=(3, n)]."""
    dot = np.abs((quat_from_euler("ZYX", a) * quat_from_euler("ZYX", b)).sum(axis=0))
    return float(np.degrees(2 * np.arccos(np.minimum(dot, 1.0))).max())


def test_the_winding_closes_in_channel_values_and_the_rotations_stay():
    data = winding_forearm()
    before = data.copy()
    assert _same_rotations(data[ARM, :1], data[ARM, -1:]) < 5.0  # the rotation closes (within a step)
    assert abs(data[6, -1] - data[6, 0]) > 300  # the input's seam: a turn in Z and X
    out, changes = loop_on_first_branch(data, CHANNELS, skip=("Hips",))
    np.testing.assert_array_equal(data, before)  # the input is not modified
    assert np.abs(out[ARM, -1] - out[ARM, 0]).max() < 30  # one ordinary step at the seam
    assert _same_rotations(out[ARM], data[ARM]) < 1e-4  # not a pose changed (arccos rounding near 1)
    np.testing.assert_array_equal(out[:6], data[:6])  # the root is left as it is
    (change,) = changes
    assert change.joint == "LeftForeArm" and abs(change.frame - NEAREST) <= 2
    assert change.pole_deg < 1.0 and change.step_deg > 300
    # The jump left inside barely turns the arm where a tool interpolates channels;
    # at the seam, the same jump turned it far.
    assert change.turn_deg < 2.0 < 20.0 < change.seam_turn_deg
    assert "LeftForeArm" in change.words() and f"frame {change.frame}" in change.words()


def test_a_loop_that_closes_already_is_returned_as_it_is():
    data = winding_forearm()
    data[6] = 5.0 + 20 * np.sin(2 * np.pi * np.arange(N) / N)
    data[8] = 12.0 - 20 * np.sin(2 * np.pi * np.arange(N) / N)
    out, changes = loop_on_first_branch(data, CHANNELS)
    assert out is data and changes == ()


def test_the_further_from_the_pole_the_more_the_change_turns_and_the_words_say_so():
    turns = []
    for pole_deg in (0.3, 5.0, 20.0):
        (change,) = loop_on_first_branch(winding_forearm(pole_deg), CHANNELS, skip=("Hips",))[1]
        assert change.pole_deg == pytest.approx(pole_deg, abs=0.1)
        assert change.turn_deg < change.seam_turn_deg  # still less than leaving it at the seam
        assert f"at most {change.turn_deg:.2g}°" in change.words()
        turns.append(change.turn_deg)
    assert turns == sorted(turns) and turns[0] < 1.0 < 5.0 < turns[-1]


def test_the_nc10_loop_ends_on_its_first_frame_s_branch():
    motion = read_corpus_motion("pfnn_NewCaptures10_000_walk")  # skips without the corpus
    result = retime(motion, duration_s=11.01, loop=True)
    root = root_motion_joint(motion.data, motion.channels)
    rows = [i for i in rotation_rows(motion.channels) if not motion.channels[i].startswith(f"{root}.")]
    seam = np.abs(result.data[rows, -1] - result.data[rows, 0])
    assert seam.max() < 10.0, motion.channels[rows[int(np.argmax(seam))]]  # was 540° (LeftForeArm)
    (note,) = [n for n in result.report.notes if "change branch" in n]
    assert note.startswith("LeftForeArm:")
    turned = float(note.split("at most ")[1].split("°")[0])
    assert turned < 2.0


@pytest.mark.parametrize("fps", [60.0])
def test_the_flat04_loop_at_fps_closes_in_channel_values(fps):
    motion = read_corpus_motion("pfnn_LocomotionFlat04_000_jog")  # skips without the corpus
    from motioncore.frame_rate import resample_frame_rate

    looped = retime(motion, duration_s=9.08, loop=True).motion
    out = resample_frame_rate(looped, fps=fps, loop=True)
    root = root_motion_joint(motion.data, motion.channels)
    rows = [i for i in rotation_rows(motion.channels) if not motion.channels[i].startswith(f"{root}.")]
    assert np.abs(out.data[rows, -1] - out.data[rows, 0]).max() < 20.0  # was 720° (RightForeArm)
