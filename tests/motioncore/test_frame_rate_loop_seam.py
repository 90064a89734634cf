"""A loop sampled at another rate heads past its last frame for its next pass.

A loop's last frame leads into its first: sampled on the circle, the curves
between the last frame and the wrap head for the next pass's first frames
(``pose_signals.next_pass_start``). Every joint, the root's height and tilt
too, repeats its first frames; the root's heading and ground position, which
move on from pass to pass, continue the last step (a walker on a circle: the
next pass is the first turned by the pass's turn). The reference is analytic:
a walker on a circle whose pass is a rigid motion of the one before (its root
rotation ``Ry(heading)·tilt``), bobbing and tilting twice a pass, sampled at
its own 30 fps and at 75 fps (two output frames fall between the last frame
and the wrap). When the root's height and tilt continued their last step
there too, they were 0.13 units and 0.10° off the walker at the seam (the
ground 0.03), and the spline through them 0.015 units off inside the loop;
now 0.0003 units and 0.003° (the ground 0.001, the heading 0.007°).
"""

from __future__ import annotations

import numpy as np

from motioncore import Joint, Motion, Skeleton
from motioncore.frame_rate import resample_frame_rate
from motioncore.pose_signals import next_pass_start

N = 40  # frames a pass, at 30 fps
TURN = 90.0 / N  # degrees a frame: a quarter turn a pass, the heading winding past 180°
STEP = 2.0  # ground units a frame
SKELETON = Skeleton((
    Joint("Hips", None, (0.0, 90.0, 0.0), ("Xposition", "Yposition", "Zposition",
                                           "Yrotation", "Xrotation", "Zrotation")),
    Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), ("Xrotation", "Yrotation", "Zrotation"), end_site=(0.0, -40.0, 0.0)),
))


def walker(frames: np.ndarray) -> np.ndarray:
    """Every channel [shape=(9, frames.size)] at input frame positions ``frames``."""
    phase = 2.0 * np.pi * frames / N
    heading = 160.0 + TURN * frames
    radius = STEP / np.radians(TURN)  # forward (sin h, cos h) on the ground, STEP a frame
    return np.stack([
        10.0 - radius * np.cos(np.radians(heading)), 90.0 + 3.0 * np.cos(2 * phase),
        5.0 + radius * np.sin(np.radians(heading)),
        heading, 6.0 * np.sin(2 * phase), 4.0 * np.cos(phase),
        25.0 * np.sin(phase), 5.0 * np.cos(phase), 3.0 * np.sin(2 * phase)])


def test_the_next_pass_starts_where_the_walker_goes_on():
    data = walker(np.arange(N, dtype=np.float64))
    out, want = next_pass_start(data, SKELETON.channel_names()), walker(np.array([N, N + 1.0]))
    np.testing.assert_array_equal(out[[1, 6, 7, 8]], data[[1, 6, 7, 8], :2])  # height, the leg: the first frames'
    # The heading (the twist about +Y, which the tilt moves a little) continues its
    # last step: 0.011° off the walker's, 0.002 units on the ground; the tilt is the first frames'.
    np.testing.assert_allclose(out[[0, 2]], want[[0, 2]], rtol=0, atol=0.005)
    np.testing.assert_allclose(out[3:6], want[3:6], rtol=0, atol=0.02)
    # The last step, at the seam, does not jump: on the walker's branch, 250° (not −110°).
    assert abs(out[3, 0] - 250.0) < 0.02


def test_a_root_without_a_heading_continues_its_ground_step_and_repeats_its_height():
    data = walker(np.arange(N, dtype=np.float64))[[0, 1, 2, 6, 7, 8]]
    channels = tuple(f"Hips.{c}" for c in ("Xposition", "Yposition", "Zposition")) + tuple(
        f"LeftUpLeg.{a}rotation" for a in "XYZ")
    out = next_pass_start(data, channels)
    step = data[[0, 2], -1] - data[[0, 2], -2]
    np.testing.assert_allclose(out[[0, 2], 0], data[[0, 2], -1] + step, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[[0, 2], 1] - out[[0, 2], 0], data[[0, 2], 1] - data[[0, 2], 0], atol=1e-12)
    np.testing.assert_array_equal(out[1:2], data[1:2, :2])
    np.testing.assert_array_equal(out[3:], data[3:, :2])


def test_a_loop_at_a_higher_rate_follows_the_walker_through_its_seam():
    loop = Motion(walker(np.arange(N, dtype=np.float64)), SKELETON.channel_names(), 1.0 / 30.0, skeleton=SKELETON)
    out = resample_frame_rate(loop, fps=75.0, loop=True)
    assert out.n_frames == 100
    want = walker(np.arange(100) * 0.4)
    seam = slice(98, 100)  # input positions 39.2 … 39.6 … 39.8: past the last frame
    err = np.abs(out.data - want)
    assert err[1, seam].max() < 0.01, err[1, seam]  # height
    assert err[4:6, seam].max() < 0.05, err[4:6, seam]  # tilt (degrees)
    assert err[[0, 2], seam].max() < 0.01 and err[3, seam].max() < 0.01  # ground and heading
    assert err[6:, seam].max() < 0.1  # the leg
    # Everywhere else as close: the seam is no worse than the loop's inside.
    assert err[1].max() < 0.01 and err[4:6].max() < 0.05
