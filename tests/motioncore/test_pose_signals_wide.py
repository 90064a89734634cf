"""A joint whose rotation strays far from its mean (issue 12, "a reference
rotation chosen so that the log stays far from π"): referred to its minimax
centre it stays a log map, so a blend of two frames is a blend of rotations."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from motioncore.pose_signals import from_pose_signals, to_pose_signals

CHANNELS = ("Arm.Zrotation", "Arm.Xrotation", "Arm.Yrotation")


def _twist_flip(n: int = 400, flipped: slice = slice(300, 400), twist_deg: float = 170.0
                ) -> np.ndarray:
    """An arm swinging about Z, twisted by ``twist_deg`` about its bone axis
    (tilted off the Euler axes) for a stretch of the capture, as a capture
    flips a twist: Euler ZXY rows [shape=(3, n)]."""
    t = np.arange(n) / 60.0
    swing = np.stack([20.0 * np.sin(2 * np.pi * t), np.zeros(n), np.zeros(n)], axis=1)
    twist = np.zeros(n)
    twist[flipped] = np.radians(twist_deg)
    bone = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    r = Rotation.from_euler("ZXY", swing, degrees=True) * Rotation.from_rotvec(twist[:, None] * bone)
    return r.as_euler("ZXY", degrees=True).T


def test_a_joint_far_from_its_mean_keeps_a_log_map_about_its_minimax_centre() -> None:
    data = _twist_flip()
    # its mean sits with the majority of frames: the flipped ones are ~170° away
    mean = Rotation.from_euler("ZXY", data.T, degrees=True).mean()
    far = (mean.inv() * Rotation.from_euler("ZXY", data.T, degrees=True)).magnitude()
    assert np.degrees(far.max()) > 150.0
    x, pose = to_pose_signals(data, CHANNELS, fps=60.0)
    assert [jr.joint for jr in pose.wide] == ["Arm"]
    assert pose.euler_rows.size == 0  # not the unwrapped-Euler fallback
    # every frame within ~90° of the reference: far from the log's wrap at 180°
    assert np.sqrt((x**2).sum(axis=0)).max() < 100.0
    back = from_pose_signals(x, pose)
    a = Rotation.from_euler("ZXY", data.T, degrees=True)
    b = Rotation.from_euler("ZXY", back.T, degrees=True)
    assert (a.inv() * b).magnitude().max() < 1e-9


def test_the_mix_of_two_frames_across_the_flip_is_the_rotation_between_them() -> None:
    data = _twist_flip()
    x, pose = to_pose_signals(data, CHANNELS, fps=60.0)
    i, j = 240, 360  # the same swing phase, before and inside the flipped stretch
    mixed = from_pose_signals(np.repeat(0.5 * (x[:, i:i + 1] + x[:, j:j + 1]), 2, axis=1), pose)
    m = Rotation.from_euler("ZXY", mixed[:, 0], degrees=True)
    ri, rj = (Rotation.from_euler("ZXY", data[:, k], degrees=True) for k in (i, j))
    # halfway in angle from each (the mix of the unwrapped Euler triples: 94° and 92°
    # from them, against 85°)
    half = np.degrees((ri.inv() * rj).magnitude()) / 2
    assert abs(np.degrees((ri.inv() * m).magnitude()) - half) < 1.0
    assert abs(np.degrees((rj.inv() * m).magnitude()) - half) < 1.0


def test_a_joint_near_its_mean_keeps_its_mean_as_reference() -> None:
    data = _twist_flip(twist_deg=60.0)
    _, pose = to_pose_signals(data, CHANNELS, fps=60.0)
    assert pose.wide == ()
