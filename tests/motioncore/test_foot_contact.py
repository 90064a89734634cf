"""Planted feet (motioncore.foot_contact): the root path is corrected so a stance foot stays put."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from motioncore import Joint, Motion, Skeleton, prepare_retime, retime
from motioncore.foot_contact import plant_feet
from motioncore.kinematics import chain_positions, find_feet, forward_kinematics
from motioncore.pose_quality import foot_slide, pose_clip, pose_figures

from tests.conftest import read_corpus_motion

FPS = 60.0
PERIOD = 60  # frames per stride
LEG = 90.0
AMPLITUDE = np.radians(25.0)


def _skeleton() -> Skeleton:
    rot = ("Zrotation", "Xrotation", "Yrotation")
    return Skeleton((
        Joint("Hips", None, (0.0, 0.0, 0.0), ("Xposition", "Yposition", "Zposition") + rot),
        Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), rot),
        Joint("LeftFoot", 1, (0.0, -LEG, 0.0), ("Yposition",) + rot, (0.0, -5.0, 10.0)),
        Joint("RightUpLeg", 0, (-10.0, 0.0, 0.0), rot),
        Joint("RightFoot", 3, (0.0, -LEG, 0.0), ("Yposition",) + rot, (0.0, -5.0, 10.0)),
    ))


def _walker(n_frames: int, *, in_place: bool = False) -> Motion:
    """A walker along +Z whose stance foot is exactly planted: each leg swings
    about X (the legs in anti-phase) and telescopes so that the stance foot stays
    on the ground (length ``LEG / cos θ``), the swing foot lifts, and the root
    moves forward by what the stance leg sweeps back (``in_place``: the root
    stays and the stance foot slides back)."""
    t = np.arange(n_frames)
    theta = AMPLITUDE * np.sin(2 * np.pi * t / PERIOD)  # the left leg; the right is −θ
    phase = np.cos(2 * np.pi * t / PERIOD)  # > 0 while θ grows: the left foot is planted
    lift_left, lift_right = 8.0 * np.maximum(0.0, -phase), 8.0 * np.maximum(0.0, phase)
    # Rx(θ)·(0, −L, 0) = (0, −L cos θ, −L sin θ): with L = LEG / cos θ the foot is
    # at the ground and LEG·tan θ behind the hips; the stance foot's sweep is the advance
    sweep = np.where(phase > 0, LEG * np.tan(theta), LEG * np.tan(-theta))
    step = np.zeros(n_frames)
    step[1:] = np.where((phase[1:] > 0) == (phase[:-1] > 0), np.diff(sweep), 0.0)
    step = np.abs(step)
    data = np.zeros((6 + 3 + 4 + 3 + 4, n_frames))
    data[1] = LEG
    data[2] = 0.0 if in_place else np.cumsum(step)
    data[7] = np.degrees(theta)  # LeftUpLeg.Xrotation
    data[9] = -LEG / np.cos(theta) + lift_left  # LeftFoot.Yposition
    data[14] = np.degrees(-theta)  # RightUpLeg.Xrotation
    data[16] = -LEG / np.cos(theta) + lift_right  # RightFoot.Yposition
    skeleton = _skeleton()
    return Motion(data, skeleton.channel_names(), 1.0 / FPS, skeleton)


def _kneed(walker: Motion) -> Motion:
    """The walker with a knee half way down each leg (straight, three rotation
    channels): the same poses, a chain the leg IK can bend."""
    rot = ("Zrotation", "Xrotation", "Yrotation")
    skeleton = Skeleton((
        Joint("Hips", None, (0.0, 0.0, 0.0), ("Xposition", "Yposition", "Zposition") + rot),
        Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), rot),
        Joint("LeftLeg", 1, (0.0, -LEG / 2, 0.0), rot),
        Joint("LeftFoot", 2, (0.0, -LEG / 2, 0.0), ("Yposition",) + rot, (0.0, -5.0, 10.0)),
        Joint("RightUpLeg", 0, (-10.0, 0.0, 0.0), rot),
        Joint("RightLeg", 4, (0.0, -LEG / 2, 0.0), rot),
        Joint("RightFoot", 5, (0.0, -LEG / 2, 0.0), ("Yposition",) + rot, (0.0, -5.0, 10.0)),
    ))
    d = walker.data
    data = np.zeros((26, d.shape[1]))
    data[:9] = d[:9]  # Hips, LeftUpLeg
    data[12:16] = d[9:13]  # LeftFoot (its Yposition: the shin's telescoping)
    data[16:19] = d[13:16]  # RightUpLeg
    data[22:26] = d[16:20]  # RightFoot
    data[12] += LEG / 2
    data[22] += LEG / 2
    return Motion(data, skeleton.channel_names(), 1.0 / FPS, skeleton)


def _slide(motion: Motion, data: np.ndarray | None = None) -> float:
    return foot_slide(pose_clip(motion, data))


def test_the_synthetic_walker_is_planted_and_its_feet_are_found() -> None:
    motion = _walker(6 * PERIOD)
    feet = find_feet(forward_kinematics(motion))
    assert {f.side for f in feet} == {"left", "right"}
    speed = np.diff(motion.data[2]).mean() * FPS
    assert speed > 20.0
    assert _slide(motion) < 0.02 * speed


def test_sliding_feet_get_planted_and_only_the_root_path_changes() -> None:
    motion = _walker(6 * PERIOD)
    sliding = motion.data.copy()
    t = np.arange(motion.n_frames)
    # the root surges to and fro at the stride rate and drifts sideways: both feet slide
    sliding[2] += 3.0 * np.sin(2 * np.pi * 2 * t / PERIOD)
    sliding[0] += 2.0 * np.sin(2 * np.pi * t / (3 * PERIOD))
    before = _slide(motion, sliding)
    planted, info = plant_feet(motion, sliding)
    after = _slide(motion, planted)
    assert info.ran and info.contact_intervals >= 10
    assert before > 10 * _slide(motion)
    assert after < 0.2 * before
    # the surge made the root over 2% faster than the walker; planted, it walks at its speed
    def speed(d: np.ndarray) -> float:
        return float(np.hypot(np.diff(d[0]), np.diff(d[2])).mean())

    assert speed(sliding) > 1.02 * speed(motion.data)
    assert abs(speed(planted) / speed(motion.data) - 1.0) <= 0.03
    assert info.speed_change < -0.02
    # poses and height untouched; only Hips X and Z move, and not on the first frame
    untouched = [i for i in range(motion.n_channels) if i not in (0, 2)]
    np.testing.assert_array_equal(planted[untouched], sliding[untouched])
    np.testing.assert_array_equal(planted[:, 0], sliding[:, 0])
    assert not np.shares_memory(planted, sliding)
    assert info.max_correction > 1.0
    assert "feet planted: root path (Hips X/Z) corrected on" in info.note()


def test_a_knee_skeleton_is_the_same_walker() -> None:
    walker = _walker(2 * PERIOD)
    kneed = _kneed(walker)
    a = forward_kinematics(walker).positions
    b = forward_kinematics(kneed).positions
    names_a, names_b = forward_kinematics(walker).names, forward_kinematics(kneed).names
    for name in ("Hips", "LeftFoot", "RightFoot"):
        np.testing.assert_allclose(b[:, names_b.index(name)], a[:, names_a.index(name)], atol=1e-9)


def test_where_the_root_may_not_take_it_the_leg_ik_holds_the_foot() -> None:
    motion = _kneed(_walker(6 * PERIOD))
    fast = motion.data.copy()
    # the legs sweep 8% less while the root keeps its speed (a blend of two cycles
    # a little out of step): every stance foot slides forward
    for c in ("LeftUpLeg.Xrotation", "RightUpLeg.Xrotation"):
        fast[motion.channel_index(c)] *= 0.92
    root_only, info_root = plant_feet(motion, fast, ik=False)
    both, info = plant_feet(motion, fast)
    assert info_root.ran and info_root.legs_pinned == 0
    assert info.legs_pinned == 2 and info.max_leg_shift > 0.5
    # the root takes what its speed bound allows (it must keep the input's speed
    # within 2%, or no further from it than it was), the IK the rest
    np.testing.assert_array_equal(both[[0, 2]], root_only[[0, 2]])
    # (the root alone cannot plant legs that sweep too little: it would have to slow down)
    assert _slide(motion, both) < 0.3 * min(_slide(motion, root_only), _slide(motion, fast))
    legs = [i for i, c in enumerate(motion.channels)
            if c.split(".")[0] in ("LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg", "RightLeg",
                                   "RightFoot") and c.endswith("rotation")]
    others = [i for i in range(motion.n_channels) if i not in legs]
    np.testing.assert_array_equal(both[others], root_only[others])
    np.testing.assert_array_equal(both[:, 0], fast[:, 0])
    # bones keep their lengths (the IK turns joints, it stretches nothing)
    kin = forward_kinematics(motion, both)
    thigh = np.linalg.norm(kin.positions[:, 2] - kin.positions[:, 1], axis=1)
    np.testing.assert_allclose(thigh, LEG / 2, rtol=1e-9)
    assert "stance legs held by two-bone IK" in info.note()


def test_two_bone_ik_reaches_a_target_and_keeps_the_bones() -> None:
    from motioncore.foot_contact import _two_bone
    from motioncore.kinematics import rotate_by_quat

    rng = np.random.default_rng(3)
    n = 50
    hip = rng.normal(size=(3, n))
    knee = hip + np.array([[0.0], [-1.0], [0.3]]) + 0.05 * rng.normal(size=(3, n))
    ankle = knee + np.array([[0.0], [-1.0], [-0.4]]) + 0.05 * rng.normal(size=(3, n))
    # moves across the leg (the knee hardly bends: the hip's swing does it) reach the
    # target; moves along it bend the knee by at most about MAX_KNEE_DEG, so they fall short
    leg = (ankle - hip) / np.linalg.norm(ankle - hip, axis=0)
    across = np.cross(leg, rng.normal(size=(3, n)), axis=0)
    target = ankle + 0.05 * across / np.linalg.norm(across, axis=0)
    bend, swing = _two_bone(hip, knee, ankle, target, np.tile([[1.0], [0.0], [0.0]], (1, n)))
    new_knee = hip + rotate_by_quat(swing, knee - hip)
    new_ankle = new_knee + rotate_by_quat(swing, rotate_by_quat(bend, ankle - knee))
    assert np.abs(new_ankle - target).max() < 1e-4
    np.testing.assert_allclose(np.linalg.norm(new_knee - hip, axis=0),
                               np.linalg.norm(knee - hip, axis=0), rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(new_ankle - new_knee, axis=0),
                               np.linalg.norm(ankle - knee, axis=0), rtol=1e-9)
    shorter = ankle - 0.2 * leg  # 10% shorter: more bend than the knee is allowed
    bend, swing = _two_bone(hip, knee, ankle, shorter, np.tile([[1.0], [0.0], [0.0]], (1, n)))
    new_ankle = hip + rotate_by_quat(swing, knee - hip + rotate_by_quat(bend, ankle - knee))
    gain = np.linalg.norm(ankle - hip, axis=0) - np.linalg.norm(new_ankle - hip, axis=0)
    assert np.all(gain > 0) and np.all(gain < 0.2)


def test_a_loop_correction_loops() -> None:
    motion = _walker(6 * PERIOD)
    sliding = motion.data.copy()
    t = np.arange(motion.n_frames)
    sliding[2] += 3.0 * np.sin(2 * np.pi * 2 * t / PERIOD)
    planted, info = plant_feet(motion, sliding, loop=True)
    c = planted[[0, 2]] - sliding[[0, 2]]
    assert info.ran and info.max_correction > 1.0
    # c(0) = 0 and the step after the last frame brings c back to 0: the last
    # frame's correction is about one step's, not the correction's size
    assert np.all(c[:, 0] == 0.0)
    largest_step = np.hypot(*np.diff(c, axis=1)).max()
    assert np.hypot(*c[:, -1]) <= 1.01 * largest_step < 0.5 * info.max_correction
    assert _slide(motion, planted) < 0.3 * _slide(motion, sliding)


def test_an_in_place_clip_is_left_as_it_is() -> None:
    motion = _walker(6 * PERIOD, in_place=True)
    planted, info = plant_feet(motion, motion.data)
    assert not info.ran and "in-place" in info.reason
    np.testing.assert_array_equal(planted, motion.data)
    assert info.note().startswith("feet not planted:")


def test_a_root_without_x_and_z_positions_is_skipped() -> None:
    rot = ("Zrotation", "Xrotation", "Yrotation")
    skeleton = Skeleton((Joint("Hips", None, (0.0, 90.0, 0.0), rot),
                         Joint("LeftFoot", 0, (0.0, -90.0, 0.0), rot)))
    motion = Motion(np.zeros((6, 40)), skeleton.channel_names(), 1.0 / FPS, skeleton)
    out, info = plant_feet(motion, motion.data)
    assert not info.ran and "position" in info.reason
    np.testing.assert_array_equal(out, motion.data)


def test_chain_positions_are_forward_kinematics() -> None:
    motion = _walker(2 * PERIOD)
    kin = forward_kinematics(motion, end_sites=False)
    points = [2, 4, 0]
    np.testing.assert_allclose(chain_positions(motion, points), kin.positions[:, points],
                               atol=1e-9)
    other = motion.data[:, ::2] + 1.0
    np.testing.assert_allclose(chain_positions(motion, [4], other),
                               forward_kinematics(motion, other).positions[:, [4]], atol=1e-9)


def test_the_undos_rotations_pose_the_output_as_its_angles_do() -> None:
    """A retime's undo hands the feet stage the rotations it wrote as angles
    (issue 14: no float64 trig round trip); they pose the same chains, and a
    plant given them is the plant without them, to rounding."""
    from motioncore.kinematics import chain_pose
    from motioncore.pose_signals import from_pose_signals_and_rotations, to_pose_signals

    motion = _kneed(_walker(4 * PERIOD))
    x, pose = to_pose_signals(motion.data, motion.channels, fps=FPS)
    y = x[:, ::2] * 1.1  # some other signals: a retime's output
    data, rotations = from_pose_signals_and_rotations(y, pose, ("Hips", "LeftUpLeg", "LeftLeg", "Nope"))
    np.testing.assert_array_equal(data, from_pose_signals_and_rotations(y, pose, ())[0])
    # (the knee is held straight: a still joint, whose angles are written as they are)
    assert set(rotations) == {"Hips", "LeftUpLeg"}
    chain = [0, 1, 2, 3]
    pos, rot = chain_pose(motion, chain, data)
    pos_given, rot_given = chain_pose(motion, chain, data, rotations=rotations)
    np.testing.assert_allclose(pos_given, pos, atol=1e-9)
    # the same rotations, up to the sign of q
    np.testing.assert_allclose(np.abs((rot_given * rot).sum(axis=0)), 1.0, atol=1e-12)
    planted, _ = plant_feet(motion, data)
    planted_given, _ = plant_feet(motion, data, rotations=rotations)
    # (a straight knee's angle is an arccos near −1: a change of its positions in
    # the last bits moves its bend by about 1e-6°)
    np.testing.assert_allclose(planted_given, planted, atol=1e-5)
    assert not np.allclose(planted, data, atol=1e-3)  # the stage did move something


def test_retime_runs_the_stage_on_a_motion_and_says_so() -> None:
    motion = _walker(8 * PERIOD)
    result = retime(motion, factor=2.0)
    assert any(n.startswith("feet planted: root path (Hips X/Z)") for n in result.report.notes)
    bare = retime(motion.data, fps=FPS, factor=2.0, channels=motion.channels)
    assert not any(n.startswith("feet") for n in bare.report.notes)
    # factor 1 still gives the input back
    np.testing.assert_array_equal(retime(motion, factor=1.0).data, motion.data)


@pytest.mark.corpus
def test_a_pfnn_jog_retimed_x2_keeps_its_feet_planted() -> None:
    motion = read_corpus_motion("pfnn_LocomotionFlat04_000_jog.bvh")
    motion = motion.with_data(motion.data[:, :2326])  # the frozen pose after a jump (a data defect)
    result = retime(motion, factor=2.0)
    figures = pose_figures(pose_clip(motion), pose_clip(motion, result.data), 2.0,
                           with_novelty=False)
    assert figures["foot_slide_ratio"] <= 2.0
    assert abs(figures["root_speed_ratio"] - 1.0) <= 0.03
    assert any(n.startswith("feet planted") for n in result.report.notes)


def test_an_ik_shift_keeps_the_ankle_inside_the_inputs_heading_frame_range() -> None:
    from motioncore.foot_contact import _local_xz, _within_range

    n = 5
    yaw = np.linspace(0.0, np.pi / 2, n)  # turning: the heading frame rotates
    root = np.zeros((n, 3))
    ankle = np.zeros((n, 3))
    ankle[:, 2] = 0.5  # world z; the heading-frame (x, z) turns with the walker
    frame = (root, yaw)
    now = _local_xz(ankle, frame)
    bounds = np.array([[-1.0, 1.0], [-1.0, 1.0]])
    big = np.tile([[0.0, 5.0]], (n, 1))  # a world shift that would leave the range
    kept = _within_range(big, ankle, frame, bounds)
    after = _local_xz(ankle + np.insert(kept, 1, 0.0, axis=1), frame)
    assert np.all(after >= -1.0 - 1e-9) and np.all(after <= 1.0 + 1e-9)
    assert np.all(np.abs(after - now).max(axis=1) > 0.4)  # it still moves, up to the bound
    small = np.tile([[0.1, -0.1]], (n, 1))  # inside: untouched
    np.testing.assert_allclose(_within_range(small, ankle, frame, bounds), small, atol=1e-12)


def test_a_plan_keeps_the_feet_analysis_and_the_answer_is_the_same() -> None:
    """prepare_retime keeps the stage's input side (issue 14: a warm retime
    does only what depends on its length); the answer is bit for bit the one
    without a plan."""
    motion = _walker(8 * PERIOD)
    plan = prepare_retime(motion)
    assert plan.feet is not None and plan.feet.skip is None
    for kw in ({"factor": 2.0}, {"factor": 0.5}, {"factor": 2.0, "loop": True}):
        with_plan, without = retime(motion, plan=plan, **kw), retime(motion, **kw)
        np.testing.assert_array_equal(with_plan.data, without.data)
        assert with_plan.report.notes == without.report.notes


@pytest.mark.corpus
def test_a_plan_is_not_used_for_another_skeletons_feet() -> None:
    """The same channels on legs half as long again: the plan's feet analysis
    (made for the first skeleton) is not used, so the answer is the one
    without a plan."""
    motion = read_corpus_motion("cmu_12_01_walk")
    plan = prepare_retime(motion)
    joints = [dataclasses.replace(j, offset=tuple(1.5 * v for v in j.offset))
              if "Leg" in j.name else j for j in motion.skeleton.joints]
    other = Motion(motion.data, motion.channels, motion.frame_time, Skeleton(tuple(joints)))
    assert not np.array_equal(retime(other, factor=2.0).data, retime(motion, factor=2.0).data)
    np.testing.assert_array_equal(retime(other, factor=2.0, plan=plan).data,
                                  retime(other, factor=2.0).data)


def test_the_stages_percentiles_and_median_are_numpys_bit_for_bit() -> None:
    # The feet stage's own percentile (one partition, no dispatch) must give
    # np.percentile's values exactly, signed zeros and NaN columns included.
    from motioncore.foot_contact import _median, _percentiles

    rng = np.random.default_rng(7)
    for trial in range(300):
        n, k = int(rng.integers(1, 400)), int(rng.integers(1, 5))
        a = rng.standard_normal((n, k)) * 10.0 ** rng.uniform(-4, 4)
        if trial % 3 == 0:
            a = np.round(a, 1)  # ties, and zeros of both signs
        if trial % 7 == 0:
            a[rng.integers(0, n), rng.integers(0, k)] = np.nan
        for qs in ((95,), (5, 95), (0, 50, 100), (37.5,)):
            want = np.percentile(a, list(qs), axis=0)
            got = np.stack(_percentiles(a, qs))
            assert np.array_equal(got, want, equal_nan=True), (trial, qs)
            assert np.array_equal(np.signbit(got), np.signbit(want)), (trial, qs)
        want_median, got_median = float(np.median(a[:, 0])), _median(a[:, 0])
        assert want_median == got_median or (np.isnan(want_median) and np.isnan(got_median))
        assert np.signbit(want_median) == np.signbit(got_median), trial
