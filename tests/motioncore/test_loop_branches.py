"""A loop's Euler channels end on its first frame's branch (pose_signals.loop_on_first_branch).

A rotation that winds round the gimbal pole over a loop closes as a rotation
but not in channel values: the PFNN NewCaptures10 11.01 s loop's
LeftForeArm went 2.7 → 542.5 (Z) and 10.5 → −529.1 (X) at the seam. The
branch change is moved to where the rotation passes nearest the pole, where
interpolating the channels barely turns the joint.
"""

from __future__ import annotations

import sys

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


def _seam_deg(motion, data: np.ndarray) -> float:
    """The largest first-to-last difference of a non-root rotation channel."""
    root = root_motion_joint(motion.data, motion.channels)
    rows = [i for i in rotation_rows(motion.channels) if not motion.channels[i].startswith(f"{root}.")]
    return float(np.abs(data[rows, -1] - data[rows, 0]).max())


def _loop_with_and_without(monkeypatch, motion, duration_s: float):
    """The loop, and the same loop with loop_on_first_branch switched off (the undo alone)."""
    on = retime(motion, duration_s=duration_s, loop=True)
    with monkeypatch.context() as patch:
        patch.setattr(sys.modules["motioncore.retime"], "loop_on_first_branch",
                      lambda data, channels, skip=(): (data, ()))
        off = retime(motion, duration_s=duration_s, loop=True)
    return on, off


@pytest.mark.parametrize(("clip", "duration_s"), [("pfnn_NewCaptures10_000_walk", 11.01),
                                                  ("pfnn_LocomotionFlat04_000_jog", 6.6),
                                                  ("pfnn_LocomotionFlat04_000_jog", 4.4)])
def test_pfnn_loops_end_on_their_first_frame_s_branch(monkeypatch, clip, duration_s):
    motion = read_corpus_motion(clip)  # skips without the corpus
    on, off = _loop_with_and_without(monkeypatch, motion, duration_s)
    assert _seam_deg(motion, on.data) < 10.0  # NC10 11.01 s was 540° (LeftForeArm) on main at 954b9da
    notes = [n for n in on.report.notes if "change branch" in n]
    if _seam_deg(motion, off.data) > 300.0:  # the undo alone winds (Flat04 6.6 s: 540°, RightForeArm)
        (note,) = notes
        assert float(note.split("at most ")[1].split("°")[0]) < 2.0
        # only that joint's channels differ, and they are the same rotations
        joint = note.split(":")[0]
        rows = [i for i, c in enumerate(motion.channels) if c.startswith(f"{joint}.") and "rotation" in c]
        others = np.setdiff1d(np.arange(motion.n_channels), rows)
        np.testing.assert_array_equal(on.data[others], off.data[others])
        order = "".join(motion.channels[i].rpartition(".")[2][0] for i in rows)
        dot = np.abs((quat_from_euler(order, on.data[rows]) * quat_from_euler(order, off.data[rows])).sum(axis=0))
        assert dot.min() > 1 - 1e-12
    else:
        assert notes == [] and np.array_equal(on.data, off.data)


def test_a_flat04_loop_at_fps_closes_in_channel_values():
    motion = read_corpus_motion("pfnn_LocomotionFlat04_000_jog")  # skips without the corpus
    from motioncore.frame_rate import resample_frame_rate

    looped = retime(motion, duration_s=6.6, loop=True).motion
    out = resample_frame_rate(looped, fps=60.0, loop=True)
    assert _seam_deg(motion, out.data) < 20.0  # was 540° (RightForeArm)
