"""Root trend/residual split against analytic lines."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import Joint, Motion, Skeleton
from motioncore.errors import MotionValidationError, ParameterError
from motioncore.root_motion import join_root_translation, root_position_rows, split_root_translation


def _walk(n=240, fps=120.0, v=(0.5, 0.0, 150.0)):
    t = np.arange(n) / fps
    bounce = np.sin(2 * np.pi * 2.0 * t)
    pos = np.vstack([v[0] * t + 1.0, 90 + 3 * bounce, v[2] * t - 20.0])  # X and Z: pure lines
    rot = np.vstack([10 * bounce, 5 * t * 0, np.cos(2 * np.pi * t)])
    child = np.vstack([t * 30.0])  # a drifting non-root channel must be left alone
    skeleton = Skeleton(
        (
            Joint("Hips", None, (0, 0, 0), ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")),
            Joint("Hand", 0, (0, 1, 0), ("Xposition",)),
        )
    )
    return Motion(np.vstack([pos, rot, child]), skeleton.channel_names(), 1 / fps, skeleton=skeleton), t


def test_line_is_recovered_and_join_inverts():
    m, t = _walk()
    s = split_root_translation(m)
    np.testing.assert_array_equal(s.rows, [0, 1, 2])
    np.testing.assert_allclose(s.velocity_per_s[[0, 2]], [0.5, 150.0], atol=1e-9)
    slope_y, _ = np.polyfit(t, m.data[1], 1)  # the bounce: the reference least-squares slope
    assert s.velocity_per_s[1] == pytest.approx(slope_y, rel=1e-9)
    assert np.all(s.velocity_per_s[3:] == 0) and np.all(s.trend[3:] == 0)
    np.testing.assert_allclose(s.intercept[[0, 2]], [1.0, -20.0], atol=1e-9)
    np.testing.assert_array_equal(s.residual[3:], m.data[3:])
    np.testing.assert_allclose(join_root_translation(s.trend, s.residual), m.data, atol=1e-12)
    # residual of the forward channel is ~0 (pure line), of the bounce is the bounce
    np.testing.assert_allclose(s.residual[2], 0.0, atol=1e-9)


def test_trend_at_extends_the_line():
    m, t = _walk()
    s = split_root_translation(m)
    later = np.array([0.0, 5.0, 10.0])
    out = s.trend_at(later)
    assert out.shape == (m.n_channels, 3)
    np.testing.assert_allclose(out[2], 150.0 * later - 20.0, atol=1e-7)
    np.testing.assert_allclose(s.trend_frames(m.n_frames), s.trend)


def test_least_squares_against_polyfit_on_noisy_data():
    rng = np.random.default_rng(3)
    n = 500
    data = np.cumsum(rng.normal(size=(4, n)), axis=1)
    channels = ["R.Xposition", "R.Zposition", "R.Yrotation", "C.Xposition"]
    s = split_root_translation(data, channels, fps=60.0)
    t = np.arange(n) / 60.0
    for row in (0, 1):
        b, a = np.polyfit(t, data[row], 1)
        assert s.velocity_per_s[row] == pytest.approx(b, rel=1e-9)
        assert s.intercept[row] == pytest.approx(a, rel=1e-9, abs=1e-9)
    assert s.velocity_per_s[2] == 0 and s.velocity_per_s[3] == 0


def test_bare_array_needs_channels_and_fps():
    with pytest.raises(ParameterError):
        split_root_translation(np.zeros((1, 3)), ["R.Xposition"])
    with pytest.raises(ParameterError):
        split_root_translation(np.zeros((1, 3)), fps=30)
    with pytest.raises(MotionValidationError):
        join_root_translation(np.zeros((2, 3)), np.zeros((2, 4)))


def test_several_roots():
    sk = Skeleton((Joint("A", None, (0, 0, 0), ("Xposition",)), Joint("B", None, (0, 0, 0), ("Zposition", "Xrotation"))))
    m = Motion(np.ones((3, 4)), sk.channel_names(), 0.1, skeleton=sk)
    np.testing.assert_array_equal(root_position_rows(m), [0, 1])
    one_frame = split_root_translation(m.with_data(np.ones((3, 1))))
    np.testing.assert_array_equal(one_frame.residual[:2], 0.0)


def test_explicit_joints_for_a_static_root_with_a_moving_child():
    sk = Skeleton(
        (
            Joint("joint_Root", None, (0, 0, 0), ("Xposition", "Zposition")),
            Joint("Hips", 0, (0, 90, 0), ("Xposition", "Zposition", "Yrotation")),
        )
    )
    t = np.arange(30) / 30.0
    data = np.vstack([np.zeros(30), np.zeros(30), 0.2 * t, 200.0 * t, np.sin(t)])
    m = Motion(data, sk.channel_names(), 1 / 30, skeleton=sk)
    assert np.all(split_root_translation(m).velocity_per_s == 0)  # the ROOT is static
    s = split_root_translation(m, joints=["Hips"])
    np.testing.assert_array_equal(s.rows, [2, 3])
    np.testing.assert_allclose(s.velocity_per_s[[2, 3]], [0.2, 200.0], atol=1e-9)
    with pytest.raises(ParameterError):
        split_root_translation(m, joints=["Nobody"])
