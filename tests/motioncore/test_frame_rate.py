"""The frame-rate change: the same motion, sampled at another rate.

The reference is analytic: a synthetic walker whose every channel is a known
function of time, sampled at the input rate and, separately, at the output
rate. Resampling the first must give the second: the same duration, root
speed and turn rate, first pose, and joint rotations (compared as rotations,
by geodesic angle) at the instants both share.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motioncore import Joint, Motion, Skeleton, format_bvh, parse_bvh
from motioncore.errors import MotionError, ParameterError
from motioncore.frame_rate import (MAX_FPS, MIN_FPS, FrameRateChange, nominal_fps, plan_frame_rate,
                                   resample_frame_rate)

POS = ("Xposition", "Yposition", "Zposition")
SPEED = 120.0  # cm/s along the circle
TURN_DEG_S = 40.0  # the root's yaw rate
STEP_HZ = 0.9  # gait frequency

# Three joint orders, so the Euler write-back is checked in each.
SKELETON = Skeleton((
    Joint("Hips", None, (0.0, 90.0, 0.0), POS + ("Zrotation", "Xrotation", "Yrotation")),
    Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), ("Xrotation", "Yrotation", "Zrotation")),
    Joint("LeftLeg", 1, (0.0, -45.0, 0.0), ("Yrotation", "Xrotation", "Zrotation")),
    Joint("RightUpLeg", 0, (-10.0, 0.0, 0.0), ("Zrotation", "Xrotation", "Yrotation")),
    Joint("Spine", 0, (0.0, 10.0, 0.0), ("Zrotation", "Yrotation", "Xrotation"), end_site=(0.0, 20.0, 0.0)),
))


def _walker_channels(t: np.ndarray) -> dict[str, np.ndarray]:
    """Every channel as a function of time t (s): a root walking a circle at
    SPEED, yawing at TURN_DEG_S (winding past 180° unwrapped), legs swinging."""
    radius = SPEED / math.radians(TURN_DEG_S)
    yaw = TURN_DEG_S * t + 10.0
    w = 2 * np.pi * STEP_HZ * t
    return {
        "Hips.Xposition": radius * np.sin(np.radians(TURN_DEG_S * t)),
        "Hips.Yposition": 90.0 + 2.0 * np.cos(2 * w),
        "Hips.Zposition": radius * (1 - np.cos(np.radians(TURN_DEG_S * t))),
        "Hips.Zrotation": 3.0 * np.sin(w),
        "Hips.Xrotation": 2.0 * np.cos(w),
        "Hips.Yrotation": yaw,
        "LeftUpLeg.Xrotation": 30.0 * np.sin(w),
        "LeftUpLeg.Yrotation": 5.0 * np.cos(w),
        "LeftUpLeg.Zrotation": 4.0 * np.sin(2 * w),
        "LeftLeg.Yrotation": 3.0 * np.sin(w),
        "LeftLeg.Xrotation": 35.0 + 30.0 * np.sin(w - 1.0),
        "LeftLeg.Zrotation": 2.0 * np.cos(w),
        "RightUpLeg.Zrotation": 4.0 * np.sin(2 * w + 0.5),
        "RightUpLeg.Xrotation": -30.0 * np.sin(w),
        "RightUpLeg.Yrotation": 5.0 * np.cos(w + 0.3),
        "Spine.Zrotation": 6.0 * np.sin(w),
        "Spine.Yrotation": 8.0 * np.cos(w),
        "Spine.Xrotation": 4.0 * np.sin(2 * w),
    }


def walker(fps: float, duration_s: float, *, frame_time: float | None = None) -> Motion:
    """The walker sampled at ``fps`` over ``duration_s`` (frame i at i/fps)."""
    n = int(round(duration_s * fps))
    t = np.arange(n) / fps
    by_name = _walker_channels(t)
    channels = SKELETON.channel_names()
    data = np.stack([by_name[c] for c in channels])
    return Motion(data, channels, frame_time if frame_time is not None else 1.0 / fps, skeleton=SKELETON)


def _joint_rotations(motion: Motion) -> dict[str, Rotation]:
    out = {}
    for joint in SKELETON.joints:
        rows = [motion.channel_index(f"{joint.name}.{c}") for c in joint.channels if c.endswith("rotation")]
        out[joint.name] = Rotation.from_euler(joint.rotation_order, motion.data[rows].T, degrees=True)
    return out


def _geodesic_deg(a: Rotation, b: Rotation) -> np.ndarray:
    return np.degrees((a.inv() * b).magnitude())


def _root_speed(motion: Motion) -> float:
    x, z = motion.data[motion.channel_index("Hips.Xposition")], motion.data[motion.channel_index("Hips.Zposition")]
    return float(np.hypot(np.diff(x), np.diff(z)).mean() * motion.fps)


def _turn_rate(motion: Motion) -> float:
    """Mean |d heading/dt|, deg/s: heading from the root rotation's forward axis."""
    root = _joint_rotations(motion)["Hips"]
    forward = root.apply([0.0, 0.0, 1.0])
    heading = np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))
    return float(np.degrees(np.abs(np.diff(heading)).mean() * motion.fps))


# -- the analytic reference -------------------------------------------------------


@pytest.mark.parametrize("fps_in, fps_out", [(120, 30), (120, 60), (120, 50), (60, 120), (30, 120), (60, 24)])
def test_resampling_is_the_motion_sampled_at_the_new_rate(fps_in: float, fps_out: float) -> None:
    source = walker(fps_in, 6.0)
    out = resample_frame_rate(source, fps=fps_out)
    assert out.frame_time == 1.0 / fps_out and out.fps == pytest.approx(fps_out)
    assert out.n_frames == round(source.duration_s * fps_out)
    assert abs(out.duration_s - source.duration_s) <= 0.5 / fps_out
    assert out.channels == source.channels and out.skeleton is source.skeleton

    reference = walker(fps_out, out.duration_s)  # the same walker, sampled at fps_out
    # Not past the input's last frame (that tail is an extrapolation, tested below).
    inside = np.arange(out.n_frames) / fps_out <= (source.n_frames - 1) / fps_in + 1e-12
    got, want = _joint_rotations(out), _joint_rotations(reference)
    step_deg = max(float(np.max(_geodesic_deg(r[:-1], r[1:]))) for r in _joint_rotations(source).values())
    for name in got:
        angle = _geodesic_deg(got[name], want[name])[inside]
        # Between input frames the curve stays within 1.5% of a frame step of the true
        # rotation (the per-segment geodesic, slerp, is off by 2.3% at 30 -> 120).
        assert angle.max() < 0.015 * step_deg, (name, angle.max(), step_deg)
    pos_rows = [out.channel_index(f"Hips.{c}") for c in POS]
    np.testing.assert_allclose(out.data[pos_rows][:, inside], reference.data[pos_rows][:, inside], atol=0.05)


@pytest.mark.parametrize("fps_out", [30, 50, 60, 90, 240])
def test_first_pose_shared_instants_duration_speed_and_turning_are_kept(fps_out: float) -> None:
    source = walker(120, 5.0)
    out = resample_frame_rate(source, fps=fps_out)
    np.testing.assert_array_equal(out.data[:, 0], source.data[:, 0])  # the first pose, exactly
    # Instants both rates share (every 120/gcd input frames): the input's own frames, as rotations too.
    g = math.gcd(120, fps_out)
    shared_in, shared_out = np.arange(0, source.n_frames, 120 // g), np.arange(0, out.n_frames, fps_out // g)
    k = min(shared_in.size, shared_out.size)
    np.testing.assert_array_equal(out.data[:, shared_out[:k]], source.data[:, shared_in[:k]])
    rin, rout = _joint_rotations(source), _joint_rotations(out)
    for name in rin:
        assert _geodesic_deg(rin[name][shared_in[:k]], rout[name][shared_out[:k]]).max() < 1e-9
    assert abs(out.duration_s - source.duration_s) <= 0.5 / fps_out
    assert _root_speed(out) == pytest.approx(_root_speed(source), rel=0.01)
    assert _root_speed(out) == pytest.approx(SPEED, rel=0.01)
    assert _turn_rate(out) == pytest.approx(_turn_rate(source), rel=0.01)
    assert _turn_rate(out) == pytest.approx(TURN_DEG_S, rel=0.01)


def test_no_360_degree_jumps_where_the_input_has_none() -> None:
    # The root's yaw winds from 10° past 200° without wrapping: so must the output.
    source = walker(60, 5.0)
    yaw = source.channel_index("Hips.Yrotation")
    assert source.data[yaw].max() > 200
    for fps_out in (24, 120, 144):
        out = resample_frame_rate(source, fps=fps_out)
        assert np.abs(np.diff(out.data[yaw])).max() < 2 * TURN_DEG_S / min(fps_out, 60)
        # No channel steps further than the walker itself does at that rate.
        steps = np.abs(np.diff(out.data, axis=1)).max(axis=1)
        assert np.all(steps <= 1.05 * np.abs(np.diff(walker(fps_out, 5.0).data, axis=1)).max(axis=1) + 1e-9)


def test_an_input_that_wraps_keeps_its_branch() -> None:
    # The same walker written with angles wrapped into (-180, 180]: the output
    # stays on the input's branch (its values near the input's), wrapping where it does.
    source = walker(60, 5.0)
    wrapped = source.data.copy()
    rot = [i for i, c in enumerate(source.channels) if c.endswith("rotation")]
    wrapped[rot] = (wrapped[rot] + 180.0) % 360.0 - 180.0
    wrapped_motion = source.with_data(wrapped)
    out = resample_frame_rate(wrapped_motion, fps=120)
    yaw = source.channel_index("Hips.Yrotation")
    np.testing.assert_array_equal(out.data[yaw, ::2], wrapped[yaw])
    jumps_in = int((np.abs(np.diff(wrapped[yaw])) > 180).sum())
    jumps_out = int((np.abs(np.diff(out.data[yaw])) > 180).sum())
    assert jumps_in == jumps_out == 1
    assert np.all(np.abs(out.data[rot]) <= 181.0)
    # And as rotations it is the unwrapped walker's resampling.
    plain = resample_frame_rate(source, fps=120)
    for name, r in _joint_rotations(out).items():
        assert _geodesic_deg(r, _joint_rotations(plain)[name]).max() < 1e-9


def test_raising_the_rate_continues_the_last_step_past_the_last_frame() -> None:
    source = walker(30, 2.0)  # 60 frames: the last at 59/30 s; at 120 fps the last 3 frames fall after it
    out = resample_frame_rate(source, fps=120)
    assert out.n_frames == 240
    x = out.data[out.channel_index("Hips.Xposition")]
    tail = x[-4:]  # frame 236 is the input's last frame; 237..239 continue its velocity
    assert tail[0] == source.data[source.channel_index("Hips.Xposition"), -1]
    np.testing.assert_allclose(np.diff(tail), np.full(3, np.diff(source.data[0, -2:])[0] / 4), rtol=1e-9)
    # The root keeps turning at the last step's rate, too.
    yaw = out.data[out.channel_index("Hips.Yrotation")]
    np.testing.assert_allclose(np.diff(yaw[-4:]), TURN_DEG_S / 120, rtol=0.02)


# -- rates, frame counts, nominal frame times ---------------------------------------------


def test_a_frame_time_written_for_a_whole_rate_is_that_rate() -> None:
    assert nominal_fps(0.008333) == 120.0 and nominal_fps(0.0083333) == 120.0
    assert nominal_fps(0.016667) == 60.0 and nominal_fps(0.033333) == 30.0 and nominal_fps(1.0) == 1.0
    assert nominal_fps(1 / 29.97) == pytest.approx(29.97)  # NTSC: kept as written
    assert nominal_fps(0.0417083750417) == pytest.approx(1 / 0.0417083750417)


def test_asking_a_file_for_its_own_rate_keeps_its_data() -> None:
    source = walker(120, 2.0, frame_time=0.008333)
    out = resample_frame_rate(source, fps=120)
    np.testing.assert_array_equal(out.data, source.data)
    assert out.frame_time == 1 / 120
    # And 120 -> 30 is exact decimation even though 0.008333 is not exactly 1/120.
    np.testing.assert_array_equal(resample_frame_rate(source, fps=30).data, source.data[:, ::4])
    assert plan_frame_rate(source, fps=120).same_rate


def test_the_plan_states_the_frames_before_any_work() -> None:
    plan = plan_frame_rate(walker(120, 4.3666667), fps=30)
    assert isinstance(plan, FrameRateChange)
    assert (plan.n_frames, plan.input_fps, plan.n_frames_out) == (524, 120.0, 131)
    summary = plan.to_dict()
    assert summary["fps"] == 30.0 and summary["frame_time"] == 1 / 30 and summary["n_frames"] == 131
    assert summary["duration_s"] == pytest.approx(summary["duration_s_in"], abs=0.5 / 30)


def test_a_single_frame_is_held() -> None:
    source = walker(24, 1 / 24)
    out = resample_frame_rate(source, fps=60)  # 1/24 s at 60 fps: round(2.5) = 2 frames
    assert out.n_frames == 2
    np.testing.assert_array_equal(out.data, np.repeat(source.data, 2, axis=1))


def test_channels_that_are_not_angles_go_through_a_cubic_spline() -> None:
    # An LCT inverse's motion: channels "0", "1", no skeleton.
    t = np.arange(240) / 120
    data = np.stack([np.sin(2 * np.pi * 1.3 * t), np.cos(2 * np.pi * 0.7 * t) + t])
    out = resample_frame_rate(Motion(data, ("0", "1"), 1 / 120), fps=50)
    t_out = np.arange(out.n_frames) / 50
    np.testing.assert_allclose(out.data[0], np.sin(2 * np.pi * 1.3 * t_out), atol=1e-5)
    np.testing.assert_allclose(out.data[1], np.cos(2 * np.pi * 0.7 * t_out) + t_out, atol=1e-5)


def test_the_output_writes_as_bvh_with_the_new_frame_time() -> None:
    out = resample_frame_rate(walker(120, 1.0), fps=30)
    text = format_bvh(out)
    assert "Frame Time: 0.03333333333333333" in text
    again = parse_bvh(text)
    assert again.n_frames == 30 and again.frame_time == pytest.approx(1 / 30)


@pytest.mark.parametrize("bad", [0, -30, 0.5, 1000.5, 1e9, float("nan"), float("inf"), float("-inf"), "fast",
                                 None, True])
def test_a_bad_fps_is_a_parameter_error_naming_it(bad: object) -> None:
    with pytest.raises(ParameterError) as info:
        resample_frame_rate(walker(30, 1.0), fps=bad)  # type: ignore[arg-type]
    assert info.value.parameter == "fps"
    assert "fps" in str(info.value) and repr(bad) in str(info.value)
    assert isinstance(info.value, (ValueError, MotionError))


def test_an_array_is_a_parameter_error_not_an_attribute_error() -> None:
    # The frame rate keeps a duration: an array has no frame time to keep.
    with pytest.raises(ParameterError, match="needs a Motion, got ndarray") as info:
        resample_frame_rate(walker(30, 1.0).data, fps=60)  # type: ignore[arg-type]
    assert info.value.parameter == "motion"


def test_the_bounds_are_inclusive() -> None:
    source = walker(30, 1.0)
    assert resample_frame_rate(source, fps=MIN_FPS).n_frames == 1
    assert resample_frame_rate(source, fps=MAX_FPS).n_frames == 1000
