"""Forward kinematics, heading, feet and contacts (motioncore.kinematics)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motioncore import Joint, Motion, Skeleton, read_bvh
from motioncore.errors import MotionValidationError
from motioncore.kinematics import (
    find_feet,
    foot_contacts,
    forward_kinematics,
    heading,
    heading_frame_positions,
    hip_joints,
    stride_labels,
    touch_downs,
)

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "cmu_12_01_walk_40frames.bvh"


def _chain(data: np.ndarray) -> Motion:
    """ROOT (pos + ZXY) → Knee (ZXY, offset 0,-10,0) → End Site (0,-5,0)."""
    skeleton = Skeleton((
        Joint("Root", None, (0.0, 0.0, 0.0),
              ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")),
        Joint("Knee", 0, (0.0, -10.0, 0.0), ("Zrotation", "Xrotation", "Yrotation"), (0.0, -5.0, 0.0)),
    ))
    return Motion(data, skeleton.channel_names(), 1 / 30, skeleton)


def test_hand_computed_poses_of_a_two_bone_chain() -> None:
    data = np.zeros((9, 3))
    data[0], data[1], data[2] = 1.0, 2.0, 3.0  # root at (1, 2, 3)
    data[3, 1] = 90.0  # frame 1: root Z by 90°: the leg (0,-10,0) points along +X
    data[4, 2] = 90.0  # frame 2: root X by 90°: the leg points along -Z
    data[6, 2] = 90.0  # frame 2: knee Z by 90°, after the root's X
    kin = forward_kinematics(_chain(data))
    p = kin.positions
    assert kin.names == ("Root", "Knee", "Knee/End")
    np.testing.assert_allclose(p[0], [[1, 2, 3], [1, -8, 3], [1, -13, 3]], atol=1e-12)
    np.testing.assert_allclose(p[1], [[1, 2, 3], [11, 2, 3], [16, 2, 3]], atol=1e-12)
    # Rx(90)·(0,-10,0) = (0,0,-10); Rx(90)·Rz(90)·(0,-5,0) = Rx(90)·(5,0,0) = (5,0,0)
    np.testing.assert_allclose(p[2], [[1, 2, 3], [1, 2, -7], [6, 2, -7]], atol=1e-12)


def test_euler_order_is_the_channels_order() -> None:
    data = np.zeros((9, 1))
    data[6, 0], data[7, 0] = 90.0, 90.0  # knee: Z 90 then X 90, intrinsic ZXY
    kin = forward_kinematics(_chain(data))
    # Rz(90)·Rx(90)·(0,-5,0) = Rz(90)·(0,0,-5) = (0,0,-5)
    np.testing.assert_allclose(kin.positions[0, 2] - kin.positions[0, 1], [0, 0, -5], atol=1e-12)


def test_data_of_another_length_and_bad_shapes() -> None:
    motion = _chain(np.zeros((9, 2)))
    assert forward_kinematics(motion, np.zeros((9, 5))).positions.shape == (5, 3, 3)
    with pytest.raises(MotionValidationError):
        forward_kinematics(motion, np.zeros((8, 5)))
    with pytest.raises(MotionValidationError, match="skeleton"):
        forward_kinematics(Motion(np.zeros((2, 3)), ("a", "b"), 0.1))


def test_cmu_fixture_bones_keep_their_length_and_heading_frame_is_yaw_free() -> None:
    motion = read_bvh(FIXTURE)
    kin = forward_kinematics(motion)
    p = kin.positions
    for k, parent in enumerate(kin.parents):
        if parent < 0:
            continue
        length = np.linalg.norm(p[:, k] - p[:, parent], axis=-1)
        np.testing.assert_allclose(length, length[0], rtol=1e-9, atol=1e-9)
    left, right = hip_joints(kin)
    assert kin.names[left] == "LeftUpLeg" and kin.names[right] == "RightUpLeg"
    local = heading_frame_positions(kin)
    across = local[:, left] - local[:, right]
    # In the heading frame the hips' axis lies along +X (no Z component).
    np.testing.assert_allclose(across[:, 2], 0.0, atol=1e-9)
    assert np.all(across[:, 0] > 0)
    feet = find_feet(kin)
    assert {f.side for f in feet} == {"left", "right"}


def test_heading_follows_a_turn() -> None:
    motion = read_bvh(FIXTURE)
    data = np.array(motion.data)
    yaw_row = motion.channels.index("Hips.Yrotation")
    turn = np.linspace(0.0, 300.0, motion.n_frames)
    data[yaw_row] += turn
    base = heading(forward_kinematics(motion))
    turned = heading(forward_kinematics(motion, data))
    # A turn about +Y by the root's own yaw channel (the last of ZYX, so
    # applied first, but Z and X are small on this walk): heading follows it.
    np.testing.assert_allclose(np.degrees(turned - base), turn, atol=6.0)


def test_contacts_and_touch_downs_of_a_synthetic_foot() -> None:
    fps = 100.0
    t = np.arange(400) / fps
    phase = (t % 1.0)  # one stride per second
    swing = phase < 0.4
    height = np.where(swing, 5 * np.sin(np.pi * phase / 0.4), 0.0)
    speed = np.where(swing, 300.0 * np.sin(np.pi * phase / 0.4) ** 2, 0.0)
    x = np.cumsum(speed) / fps
    data = np.zeros((9, t.size))
    data[0], data[1] = x, 15.0 + height  # the "foot" is the end site, 15 below the root
    kin = forward_kinematics(_chain(data))
    contact = foot_contacts(kin, 2)
    stance = ~swing & (phase > 0.45) & (phase < 0.95)
    mid_swing = swing & (phase > 0.1) & (phase < 0.3)
    assert contact[stance].all() and not contact[mid_swing].any()
    td = touch_downs(contact, fps)
    np.testing.assert_array_equal(np.diff(td), 100)


@pytest.mark.corpus
def test_corpus_strides_of_the_circle_walk(corpus_dir) -> None:
    labels = stride_labels(forward_kinematics(read_bvh(corpus_dir / "mixamo_walk_in_circle_60fps.bvh")))
    # 753 frames, about 76 frames per stride (MANIFEST): both feet, 8-9 strides each.
    assert len(labels) >= 15
    np.testing.assert_allclose(np.median(labels[:, 1]), 76.0, rtol=0.03)
    assert set(labels[:, 2]) == {0.0, 1.0}


def test_chain_pose_of_a_whole_branching_skeleton_is_forward_kinematics() -> None:
    # Every joint of a real rig at once: depths whose joints (and parents) are
    # not side by side in file order, a ROOT with positions, both legs and arms.
    from motioncore.kinematics import chain_pose
    from tests.conftest import read_corpus_motion

    motion = read_corpus_motion("cmu_12_01_walk")
    data = motion.data[:, :40]
    kin = forward_kinematics(motion, data, end_sites=False)
    every = list(range(len(motion.skeleton.joints)))[::-1]  # any order of points
    pos, rot = chain_pose(motion, every, data)
    np.testing.assert_allclose(pos, kin.positions[:, every], atol=1e-9)
    assert rot.shape == (4, len(every), 40)
    np.testing.assert_allclose(np.linalg.norm(rot, axis=0), 1.0, atol=1e-12)
    # Each joint's world rotation is its chain's local Euler rotations composed
    # root first, as scipy composes them: the angle between the two is ~0.
    from scipy.spatial.transform import Rotation

    from tests.motioncore.test_feet_speed_paths import forward_kinematics_rotation

    for i, k in enumerate(every):
        want = Rotation.from_quat(forward_kinematics_rotation(motion, data, k))
        np.testing.assert_allclose((Rotation.from_quat(rot[:, i].T).inv() * want).magnitude(), 0.0, atol=1e-9,
                                   err_msg=motion.skeleton.joints[k].name)
