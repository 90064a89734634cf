"""Cycle detection (paper §5.1.2): synthetic periods, gait groups, corpus strides, non-cyclic inputs."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from motioncore import Motion, detect_cycles, default_joint_groups
from motioncore.cycles import CYCLIC_CONFIDENCE
from motioncore.errors import MotionValidationError, ParameterError

from ..conftest import CORPUS, corpus_manifest
from .synthetic import skeleton_like


def _harmonic(period_frames: float, n_frames: int, *, phase: float = 0.4) -> np.ndarray:
    t = np.arange(n_frames)
    w = 2 * np.pi * t / period_frames
    return np.sin(w + phase) + 0.5 * np.sin(2 * w + 1.0) + 0.3 * np.sin(3 * w + 2.0)


def _noisy(x: np.ndarray, seed: int, level: float = 0.05) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return x + level * x.std() * rng.standard_normal(x.shape)


# -- synthetic signals of known period ------------------------------------------


@pytest.mark.parametrize("period_frames", [12.7, 37.3, 61.9, 97.3, 150.4])
@pytest.mark.parametrize("cycles", [3.2, 6.7])
def test_synthetic_harmonics_with_noise_within_half_a_percent(
    period_frames: float, cycles: float
) -> None:
    x = _noisy(_harmonic(period_frames, int(period_frames * cycles)), seed=int(period_frames))
    result = detect_cycles(x, fps=30.0, track=False)
    assert abs(result.period_frames / period_frames - 1) < 0.005
    assert result.period_s == pytest.approx(result.period_frames / 30.0)
    assert result.is_cyclic and result.confidence > 0.9
    assert result.per_channel[0].period_frames == pytest.approx(result.period_frames, rel=1e-3)


@pytest.mark.parametrize("step", [1, 2, 3, 4, 5, 6, 7])
def test_short_non_integer_periods_are_not_doubled(step: int) -> None:
    """A skeleton-like clip (shared 97.3-frame cycle, three harmonics with random
    phases, 5% noise) decimated by ``step``: the cycle spans 97.3/step samples,
    and its sampled maxima must not rank a multiple above it (retime's report)."""
    period = 97.3
    x = skeleton_like(96, 7200, period, seed=0)
    result = detect_cycles(x[:, ::step], fps=120.0 / step, track=False, per_channel=False)
    assert abs(result.period_frames * step / period - 1) < 0.005


def test_pure_sine_is_exact_below_a_frame() -> None:
    period = 41.37
    x = np.cos(2 * np.pi * np.arange(500) / period)
    result = detect_cycles(x, fps=100.0, track=False)
    assert abs(result.period_frames - period) < 0.02
    assert result.confidence > 0.99


def test_strong_second_harmonic_still_gives_the_fundamental() -> None:
    period = 64.3
    w = 2 * np.pi * np.arange(int(period * 4)) / period
    x = _noisy(0.5 * np.sin(w) + 2.0 * np.sin(2 * w + 0.3), seed=2)
    result = detect_cycles(x, fps=60.0, track=False)
    assert abs(result.period_frames / period - 1) < 0.005


def test_windowed_maxima_decrease_at_the_multiples() -> None:
    """Fig. 7: the taper makes the maximum at P stand out above 2P, 3P."""
    period = 50.0
    result = detect_cycles(_harmonic(period, 400), fps=30.0, track=False)
    a = result.autocorrelation
    assert result.lags_frames.shape == a.shape == (400,)
    assert a[0] == pytest.approx(1.0)
    p1, p2, p3 = (int(round(k * period)) for k in (1, 2, 3))
    assert a[p1] > a[p2] > a[p3] > 0


# -- skeletons: groups, the gait cycle, drift, wraps ----------------------------


def _synthetic_walk(period: float = 88.6, n_frames: int = 400, seed: int = 4) -> Motion:
    """Legs in anti-phase at the stride; the hips bob twice per stride."""
    w = 2 * np.pi * np.arange(n_frames) / period
    rng = np.random.default_rng(seed)
    rows = {
        "Hips.Xposition": 0.3 * np.sin(w),
        # A big vertical bob at half the stride, and walking forward.
        "Hips.Yposition": 90.0 + 4.0 * np.cos(2 * w),
        "Hips.Zposition": 1.2 * np.arange(n_frames) + 0.5 * np.sin(2 * w + 0.2),
        "Hips.Yrotation": 5.0 * np.sin(w + 0.1),
        "LeftUpLeg.Xrotation": 30.0 * np.sin(w) + 5 * np.sin(2 * w),
        "RightUpLeg.Xrotation": 30.0 * np.sin(w + np.pi) + 5 * np.sin(2 * w + np.pi * 2),
        "LeftLeg.Xrotation": 40.0 * np.maximum(0, np.sin(w + 0.8)),
        "RightLeg.Xrotation": 40.0 * np.maximum(0, np.sin(w + 0.8 + np.pi)),
        "LeftArm.Zrotation": 15.0 * np.sin(w + np.pi),
        "RightArm.Zrotation": 15.0 * np.sin(w),
        "Spine.Yrotation": 3.0 * np.sin(w + 0.5),
    }
    data = np.array([_noisy(v, seed + i, 0.02) for i, v in enumerate(rows.values())])
    return Motion.from_fps(data, list(rows), fps=120.0)


def test_whole_skeleton_gives_the_stride_not_the_hip_bob() -> None:
    period = 88.6
    motion = _synthetic_walk(period)
    result = detect_cycles(motion, track=False)
    assert abs(result.period_frames / period - 1) < 0.005
    bob = result.per_channel[motion.channel_index("Hips.Yposition")]
    assert abs(bob.period_frames / (period / 2) - 1) < 0.01
    assert result.groups["all"].period_frames == result.period_frames
    assert result.groups["all"].channels == motion.channels


def test_named_groups_by_joint_or_channel_name() -> None:
    motion = _synthetic_walk()
    result = detect_cycles(
        motion,
        track=False,
        groups={"legs": ["LeftUpLeg", "RightUpLeg", "LeftLeg", "RightLeg"], "bob": ["Hips.Yposition"]},
    )
    legs = result.groups["legs"]
    assert legs.channels == (
        "LeftUpLeg.Xrotation",
        "RightUpLeg.Xrotation",
        "LeftLeg.Xrotation",
        "RightLeg.Xrotation",
    )
    assert abs(legs.period_frames / 88.6 - 1) < 0.005
    assert abs(result.groups["bob"].period_frames / 44.3 - 1) < 0.01
    with pytest.raises(ParameterError, match="Tail"):
        detect_cycles(motion, groups={"tail": ["Tail"]})
    with pytest.raises(ParameterError, match="all"):
        detect_cycles(motion, groups={"all": ["LeftLeg"]})


def test_root_drift_is_removed() -> None:
    period = 70.2
    t = np.arange(500)
    forward = 3.0 * t + 2.0 * np.sin(2 * np.pi * t / period)  # walking forward, with a surge
    result = detect_cycles(forward, fps=60.0, channels=["Hips.Zposition"], track=False)
    assert abs(result.period_frames / period - 1) < 0.005


def test_rotations_wrapping_through_180_are_unwrapped() -> None:
    period = 55.5
    t = np.arange(450)
    turning = 0.8 * t + 20.0 * np.sin(2 * np.pi * t / period)  # keeps turning: crosses ±180
    wrapped = (turning + 180.0) % 360.0 - 180.0
    result = detect_cycles(wrapped, fps=30.0, channels=["Hips.Yrotation"], track=False)
    assert abs(result.period_frames / period - 1) < 0.005
    # read as a position, the wraps are real jumps and the estimate is off
    as_position = detect_cycles(wrapped, fps=30.0, channels=["Hips.Xposition"], track=False)
    assert not (abs(as_position.period_frames / period - 1) < 0.005 and as_position.confidence > 0.9)


def test_input_is_not_modified() -> None:
    x = _harmonic(30.0, 200)[None, :].repeat(2, axis=0)
    copy = x.copy()
    detect_cycles(x, fps=30.0)
    np.testing.assert_array_equal(x, copy)


# -- the period track ---------------------------------------------------------


def test_track_follows_a_change_of_pace() -> None:
    slow, fast = 60.0, 36.0
    phase_slow = 2 * np.pi * np.arange(900) / slow
    phase_fast = phase_slow[-1] + 2 * np.pi * np.arange(1, 901) / fast
    x = _noisy(np.sin(np.concatenate([phase_slow, phase_fast])), seed=8)
    result = detect_cycles(x, fps=60.0, track_window_frames=240)
    frames = np.array([p.frame for p in result.track])
    periods = np.array([p.period_frames for p in result.track])
    assert frames[0] == 119 and frames[-1] == 1800 - 121
    assert np.all(np.diff(frames) > 0)
    first = periods[frames < 900 - 120]
    last = periods[frames > 900 + 120]
    assert first.size and last.size
    np.testing.assert_allclose(first, slow, rtol=0.01)
    np.testing.assert_allclose(last, fast, rtol=0.01)
    assert all(p.confidence > 0.9 for p in result.track if abs(p.frame - 900) > 120)
    assert detect_cycles(x, fps=60.0, track=False).track == ()


# -- non-cyclic and degenerate inputs -----------------------------------------


@pytest.mark.parametrize(
    "name",
    ["step", "pulse", "white_noise", "random_walk", "constant", "line", "punch_like"],
)
def test_non_cyclic_inputs_are_not_cyclic(name: str) -> None:
    rng = np.random.default_rng(11)
    t = np.arange(300.0)
    signals = {
        "step": np.tanh((t - 150) / 10)[None],
        "pulse": np.exp(-(((t - 150) / 15) ** 2))[None],
        "white_noise": rng.standard_normal((4, 300)),
        # Independent drifting channels, as a skeleton has many; one or a few
        # random walks alone look cyclic by chance ~14% of the time (see report).
        "random_walk": np.cumsum(rng.standard_normal((30, 300)), axis=1),
        "constant": np.full((3, 300), 7.0),
        "line": np.vstack([t, 2 * t + 1]),
        "punch_like": np.vstack([np.exp(-(((t - 100) / 8) ** 2)), -np.exp(-(((t - 104) / 9) ** 2))]),
    }
    result = detect_cycles(signals[name], fps=30.0)
    assert not result.is_cyclic
    assert result.confidence < CYCLIC_CONFIDENCE
    json.dumps(result.to_dict(), allow_nan=False)


@pytest.mark.parametrize("n_frames", [1, 2, 3, 4, 7])
def test_very_short_inputs_do_not_crash(n_frames: int) -> None:
    rng = np.random.default_rng(n_frames)
    result = detect_cycles(rng.standard_normal((3, n_frames)), fps=30.0)
    assert math.isnan(result.period_frames) and result.confidence == 0.0
    assert not result.is_cyclic
    assert len(result.per_channel) == 3
    payload = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert payload["period_frames"] is None
    one = detect_cycles(np.array([1.0] * n_frames), fps=30.0)
    assert not one.is_cyclic


def test_to_dict_is_plain_json() -> None:
    result = detect_cycles(_synthetic_walk(), groups={"legs": ["LeftUpLeg", "RightUpLeg"]})
    payload = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert payload["is_cyclic"] is True
    assert set(payload["groups"]) == {"all", "legs"}
    assert payload["track"] and set(payload["track"][0]) == {"frame", "period_frames", "confidence"}
    assert len(payload["per_channel"]) == 11
    assert len(payload["autocorrelation"]) == len(payload["lags_frames"]) == 400
    assert isinstance(payload["period_frames"], float)


def test_per_channel_can_be_skipped() -> None:
    motion = _synthetic_walk()
    fast = detect_cycles(motion, track=False, per_channel=False)
    full = detect_cycles(motion, track=False)
    assert fast.per_channel == ()
    assert fast.period_frames == full.period_frames


def test_period_range_arguments() -> None:
    x = _harmonic(40.0, 400)
    # forbid the true period: the half period is not invented as a cycle of its own
    capped = detect_cycles(x, fps=30.0, max_period_frames=30.0, track=False)
    assert not (abs(capped.period_frames - 40.0) < 1.0)
    with pytest.raises(ParameterError, match="max_period_frames"):
        detect_cycles(x, fps=30.0, min_period_frames=50, max_period_frames=20)
    with pytest.raises(ParameterError, match="min_period_frames"):
        detect_cycles(x, fps=30.0, min_period_frames=-1)
    with pytest.raises(ParameterError, match="track_window_frames"):
        detect_cycles(x, fps=30.0, track_window_frames=2)


def test_bad_inputs() -> None:
    x = np.ones((2, 50))
    x[1, 7] = np.nan
    with pytest.raises(MotionValidationError, match="channel 1, frame 7"):
        detect_cycles(x, fps=30.0)
    with pytest.raises(ParameterError, match="fps"):
        detect_cycles(np.ones(50))
    with pytest.raises(ParameterError, match="fps"):
        detect_cycles(np.ones(50), fps=0.0)
    with pytest.raises(MotionValidationError):
        detect_cycles(np.ones((2, 3, 4)), fps=30.0)
    with pytest.raises(MotionValidationError):
        detect_cycles(np.ones((0, 10)), fps=30.0)
    with pytest.raises(ParameterError, match="channel names"):
        detect_cycles(np.ones((2, 50)), fps=30.0, channels=["a"])


# -- joint groups -------------------------------------------------------------


def test_default_joint_groups_by_name() -> None:
    names = [
        "Hips.Xposition", "Hips.Zrotation", "LHipJoint.Zrotation", "LeftUpLeg.Xrotation",
        "LeftLeg.Xrotation", "LeftFoot.Xrotation", "LeftToeBase.Xrotation", "Spine.Xrotation",
        "Neck.Xrotation", "Head.Xrotation", "LeftShoulder.Xrotation", "LeftArm.Xrotation",
        "LeftForeArm.Xrotation", "LeftHand.Xrotation", "LeftHandIndex1.Xrotation",
        "mixamorig:RightUpLeg.Xrotation", "Tail.Xrotation",
    ]
    groups = default_joint_groups(names)
    assert groups["root"] == ["Hips"]
    assert groups["legs"] == ["LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "mixamorig:RightUpLeg"]
    assert groups["spine"] == ["Spine", "Neck", "Head"]
    assert groups["arms"] == ["LeftShoulder", "LeftArm", "LeftForeArm"]
    assert groups["hands"] == ["LeftHand", "LeftHandIndex1"]
    assert all("Tail" not in members for members in groups.values())


# -- the corpus ---------------------------------------------------------------


def _manifest_strides() -> list[tuple[str, float]]:
    out = []
    for row in corpus_manifest():
        found = re.search(r"stride\D{0,12}?(\d+(?:\.\d+)?)\s*fr", row["notes"])
        if found:
            out.append((row["local_file"], float(found.group(1))))
    return out


def _read(path):
    import warnings

    from motioncore import read_bvh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_bvh(path)


@pytest.mark.corpus
def test_manifest_lists_strides(corpus_dir) -> None:
    assert len(_manifest_strides()) >= 3


@pytest.mark.corpus
@pytest.mark.parametrize("local_file,stride_frames", _manifest_strides() or [("none", 0.0)])
def test_corpus_walk_stride_within_two_percent(corpus_dir, local_file: str, stride_frames: float) -> None:
    motion = _read(corpus_dir / local_file)
    result = detect_cycles(motion, track=False, groups=default_joint_groups(motion))
    assert result.is_cyclic
    assert abs(result.period_frames / stride_frames - 1) < 0.02
    # the legs alone agree with the whole skeleton
    assert abs(result.groups["legs"].period_frames / result.period_frames - 1) < 0.02


@pytest.mark.corpus
def test_corpus_hips_bob_is_half_the_stride(corpus_dir) -> None:
    motion = _read(corpus_dir / "cmu_12_01_walk.bvh")
    result = detect_cycles(motion, track=False)
    bob = result.per_channel[motion.channel_index("Hips.Yposition")]
    assert abs(bob.period_frames / (result.period_frames / 2) - 1) < 0.05


@pytest.mark.corpus
@pytest.mark.parametrize("local_file", ["xia_neutral_16_000_jump.bvh", "xia_depressed_18_000_punch.bvh"])
def test_corpus_non_cyclic_clips(corpus_dir, local_file: str) -> None:
    result = detect_cycles(_read(corpus_dir / local_file), track=False)
    assert not result.is_cyclic


@pytest.mark.corpus
def test_corpus_single_frame_clip(corpus_dir) -> None:
    result = detect_cycles(_read(corpus_dir / "odd_rest_pose_1frame_24fps.bvh"))
    assert not result.is_cyclic and math.isnan(result.period_frames)


@pytest.mark.corpus
def test_corpus_track_sees_jog_then_run(corpus_dir) -> None:
    """pfnn LocomotionFlat09: jog from frame 178, run from 673, stand at 1005."""
    motion = _read(corpus_dir / "pfnn_LocomotionFlat09_000_jog_run_walk.bvh")
    result = detect_cycles(motion)
    track = [(p.frame, p.period_frames) for p in result.track if math.isfinite(p.period_frames)]
    jog = [period for frame, period in track if 300 <= frame <= 500]
    run = [period for frame, period in track if 700 <= frame <= 900]
    assert jog and run
    assert np.median(run) < 0.95 * np.median(jog)


@pytest.mark.corpus
def test_corpus_mixamo_stride_divides_its_exact_lap(corpus_dir) -> None:
    """The circle walk repeats frame-exactly after one lap: the stride must divide it."""
    motion = _read(corpus_dir / "mixamo_walk_in_circle_60fps.bvh")
    x = np.unwrap(motion.data[6:], period=360.0, axis=-1)  # rotations (rows 0-5: root)
    n = x.shape[1]
    lags = np.arange(n // 3, 2 * n // 3)
    mismatch = [np.mean((x[:, lag:] - x[:, : n - lag]) ** 2) for lag in lags]
    lap = int(lags[int(np.argmin(mismatch))])
    result = detect_cycles(motion, track=False)
    strides = round(lap / result.period_frames)
    assert strides >= 3
    assert abs(result.period_frames / (lap / strides) - 1) < 0.01


# -- a clip that is itself one cycle (the whole-clip seam) ------------------------


def _one_cycle_skeleton(n_frames: int, period: float, *, seed: int = 3, noise: float = 0.0,
                        travel_per_cycle: float = 0.0) -> Motion:
    """A run-like skeleton over frames 0 … n_frames−1 with a cycle of ``period``
    frames: legs in anti-phase (odd harmonics), hips bobbing twice a cycle (even
    harmonics, so the autocorrelation's best maximum is the half cycle), arms,
    a root travelling forward ``travel_per_cycle`` per cycle with a surge."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.arange(n_frames) / period
    rows = {
        "Hips.Xposition": 1.5 * np.sin(w + 0.3),
        "Hips.Yposition": 90.0 + 4.0 * np.cos(2 * w) + 0.4 * np.sin(w),
        "Hips.Zposition": travel_per_cycle * np.arange(n_frames) / period + 0.8 * np.sin(2 * w + 0.2),
        "Hips.Yrotation": 6.0 * np.sin(w + 0.1),
        "LeftUpLeg.Xrotation": 35.0 * np.sin(w) + 6 * np.sin(3 * w + 0.5),
        "RightUpLeg.Xrotation": 35.0 * np.sin(w + np.pi) + 6 * np.sin(3 * (w + np.pi) + 0.5),
        "LeftLeg.Xrotation": 30.0 + 25.0 * np.sin(w + 0.8) + 8 * np.sin(2 * w + 0.4),
        "RightLeg.Xrotation": 30.0 + 25.0 * np.sin(w + 0.8 + np.pi) + 8 * np.sin(2 * w + 0.4),
        "LeftArm.Zrotation": 20.0 * np.sin(w + np.pi) + 3 * np.sin(2 * w),
        "RightArm.Zrotation": 20.0 * np.sin(w) + 3 * np.sin(2 * w),
        "Spine.Yrotation": 4.0 * np.sin(w + 0.5) + 2 * np.cos(2 * w),
    }
    data = np.array(list(rows.values()))
    if noise:
        data = data + noise * data.std(axis=1, keepdims=True) * rng.standard_normal(data.shape)
    return Motion.from_fps(data, list(rows), fps=30.0)


def test_exactly_one_cycle_sine_with_harmonics_is_the_whole_clip() -> None:
    """120 frames holding exactly one cycle (the frame after the last is frame 0)."""
    t = np.arange(120)
    x = np.vstack([_harmonic(120.0, 120), np.cos(2 * np.pi * t / 120) + 0.2 * np.sin(6 * np.pi * t / 120)])
    result = detect_cycles(x, fps=30.0, track=False)
    assert result.period_source == "seam"
    assert result.period_frames == 120.0 and result.period_s == pytest.approx(4.0)
    assert result.is_cyclic and result.confidence >= 0.8
    assert result.seam is not None and result.seam.accepted
    assert result.seam.convention == "wraps" and result.seam.period_frames == 120
    assert result.groups["all"].period_source == "seam"
    # the autocorrelation alone (half the clip at most) cannot see this cycle
    alone = detect_cycles(x, fps=30.0, track=False, max_period_frames=60)
    assert alone.seam is None and alone.period_source != "seam"
    assert not (abs(alone.period_frames - 120) < 1)


def test_first_frame_repeated_at_the_end_gives_n_minus_one() -> None:
    """The other convention: frame n−1 is frame 0 again, so the loop is n−1 frames."""
    x = _noisy(_harmonic(96.0, 97), seed=5, level=0.01)
    x[-1] = x[0]
    result = detect_cycles(x, fps=30.0, track=False)
    assert result.period_source == "seam" and result.period_frames == 96.0
    assert result.seam.convention == "first_equals_last"


@pytest.mark.parametrize("noise", [0.0, 0.03])
@pytest.mark.parametrize("duplicate_last", [False, True])
def test_one_cycle_run_beats_its_half_cycle_peak(noise: float, duplicate_last: bool) -> None:
    """A one-cycle run moving forward: the autocorrelation's maximum is the half
    cycle (and is confident); the seam says the whole clip is the cycle."""
    period = 24
    motion = _one_cycle_skeleton(period + (1 if duplicate_last else 0), period, noise=noise,
                                 travel_per_cycle=200.0)
    half = detect_cycles(motion, track=False, max_period_frames=motion.n_frames / 2)
    assert half.period_source == "autocorrelation"
    # (a 12-sample half cycle, seen about twice: the autocorrelation is rough here)
    assert abs(half.period_frames / (period / 2) - 1) < 0.1 and half.is_cyclic
    result = detect_cycles(motion, track=False, groups={"legs": ["LeftUpLeg", "RightUpLeg"]})
    assert result.period_source == "seam" and result.period_frames == period
    assert result.confidence >= 0.8 and result.is_cyclic
    assert result.seam.convention == ("first_equals_last" if duplicate_last else "wraps")
    assert "harmonic" in result.seam.reason
    assert result.groups["legs"].period_source == "seam"
    assert result.groups["legs"].period_frames == period
    payload = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert payload["period_source"] == "seam" and payload["seam"]["accepted"] is True


def test_a_clip_of_two_exact_cycles_keeps_the_cycle() -> None:
    """Its end meets its start too, but it repeats at half its length."""
    one = _one_cycle_skeleton(40, 40.0, seed=1)
    two = Motion.from_fps(np.tile(one.data, (1, 2)), one.channels, fps=30.0)
    result = detect_cycles(two, track=False)
    assert result.period_source == "autocorrelation"
    assert abs(result.period_frames / 40 - 1) < 0.01


def test_multi_cycle_clips_keep_their_autocorrelation_period() -> None:
    """Whole numbers of cycles loop at the clip's end; the fundamental stays the cycle."""
    for cycles in (3, 5):
        x = _noisy(_harmonic(50.0, 50 * cycles), seed=cycles)
        result = detect_cycles(x, fps=30.0, track=False)
        assert result.period_source == "autocorrelation"
        assert abs(result.period_frames / 50 - 1) < 0.005


@pytest.mark.parametrize("gesture", ["punch", "jump", "reach_and_return", "nod"])
def test_gestures_whose_end_resembles_their_start_stay_non_cyclic(gesture: str) -> None:
    """Rest → action → rest: the last pose is the first (the seam step is tiny),
    but the clip is still at its ends, with no motion across the seam: it must
    not become "one cycle"."""
    t = np.arange(90.0)
    bump = lambda centre, width: np.exp(-(((t - centre) / width) ** 2))  # noqa: E731
    if gesture == "punch":
        x = np.vstack([60 * bump(40, 7), -35 * bump(43, 8), 20 * bump(38, 10), 5 * bump(45, 5)])
    elif gesture == "jump":
        # crouch, push off and fly, land
        x = np.vstack([90 + 30 * bump(45, 8) - 8 * bump(30, 4), 30 * bump(30, 4) - 15 * bump(45, 8),
                       -25 * bump(47, 10)])
    elif gesture == "reach_and_return":
        # raise the arm, hold it up, lower it back to the start pose
        up = 0.5 * (np.tanh((t - 25) / 4) - np.tanh((t - 65) / 6))
        x = np.vstack([80 * up, -20 * up + 6 * bump(45, 5), 10 * up])
    else:
        # a deep nod and a small one
        x = np.vstack([30 * bump(35, 6) + 12 * bump(58, 5), -8 * bump(36, 8) - 4 * bump(59, 6)])
    names = [f"J{i}.Xrotation" for i in range(x.shape[0])]
    result = detect_cycles(x, fps=30.0, channels=names, track=False)
    assert result.seam is not None  # the seam test ran...
    assert result.seam.step_ratio < 1.0  # ...on an end that meets the start
    assert not result.seam.accepted and result.seam.confidence < 0.8
    assert result.seam.activity < 0.2
    assert result.period_source != "seam" and not result.is_cyclic


def test_a_drifting_clip_does_not_loop() -> None:
    """One cycle plus a steady turn of a non-root joint: its end does not meet its start."""
    motion = _one_cycle_skeleton(48, 48.0)
    data = motion.data.copy()
    data[motion.channel_index("Spine.Yrotation")] += np.linspace(0, 60, 48)
    data[motion.channel_index("LeftArm.Zrotation")] += np.linspace(0, 45, 48)
    data[motion.channel_index("LeftUpLeg.Xrotation")] += np.linspace(0, 50, 48)
    result = detect_cycles(motion.with_data(data), track=False)
    assert result.period_source != "seam"


def test_seam_test_follows_the_period_range() -> None:
    x = _harmonic(120.0, 120)
    assert detect_cycles(x, fps=30.0, track=False, max_period_frames=200).period_source == "seam"
    assert detect_cycles(x, fps=30.0, track=False, max_period_frames=100).seam is None
    assert detect_cycles(x, fps=30.0, track=False, min_period_frames=130).seam is None
    assert detect_cycles(x[:7], fps=30.0, track=False).seam is None


def _file_or_skip(corpus_dir, name: str):
    path = corpus_dir / name
    if not path.is_file():
        pytest.skip(f"{name} is not in the corpus")
    return _read(path)


@pytest.mark.corpus
def test_corpus_bandai_run_is_one_cycle_of_n_minus_one_frames(corpus_dir) -> None:
    """The Bandai-Namco run: frame 23 is frame 0's pose with the root 200 further."""
    motion = _file_or_skip(corpus_dir, "bandai_dataset-1_run_normal_001.bvh")
    change = motion.data[:, -1] - motion.data[:, 0]
    rotation = np.array([c.endswith("rotation") for c in motion.channels])
    change[rotation] = (change[rotation] + 180.0) % 360.0 - 180.0  # the same angle
    moved = [motion.channels[i] for i in np.flatnonzero(~rotation & (np.abs(change) > 1.0))]
    assert moved == ["joint_Root.Zposition"]
    # the pose is back: most angles exactly, none off by more than a few degrees
    assert np.median(np.abs(change[rotation])) < 1e-3 and np.abs(change[rotation]).max() < 5.0
    result = detect_cycles(motion, track=False, groups=default_joint_groups(motion))
    assert result.period_source == "seam"
    assert result.period_frames == motion.n_frames - 1
    assert result.seam.convention == "first_equals_last"
    assert result.is_cyclic and result.confidence >= 0.8
    assert result.groups["legs"].period_frames == motion.n_frames - 1


@pytest.mark.corpus
def test_corpus_mixamo_in_place_walk_is_one_cycle(corpus_dir) -> None:
    """31 frames, one in-place walk cycle, the frame after the last is frame 0."""
    motion = _file_or_skip(corpus_dir, "mixamo_walking_inplace_mixed6ch_30fps.bvh")
    result = detect_cycles(motion, track=False)
    assert result.period_source == "seam"
    assert result.period_frames == motion.n_frames
    assert result.seam.convention == "wraps" and result.is_cyclic


@pytest.mark.corpus
@pytest.mark.parametrize("local_file", [
    "xia_neutral_16_000_jump.bvh", "xia_depressed_18_000_punch.bvh",
    "mixamo_gangnam_style_60fps.bvh", "freebvh_mixamorig_sample.bvh",
    "odd_keyframes_frametime_1s.bvh", "mocapbank_sample_zxy.bvh",
    "cmu_08_01_walk_daz_zxy.bvh", "truebones_elephant_idle1_all6ch.bvh",
])
def test_corpus_clips_that_are_not_one_cycle(corpus_dir, local_file: str) -> None:
    """Gestures, a dance routine that loops as a whole, short unlabelled clips,
    multi-cycle walks and idles: none is reported as one whole-clip cycle."""
    result = detect_cycles(_file_or_skip(corpus_dir, local_file), track=False, per_channel=False)
    assert result.period_source != "seam"


def test_loop_cycle_travel_and_seam_closure() -> None:
    from motioncore.cycles import loop_cycle

    period = 40
    t = np.arange(period + 1)
    w = 2 * np.pi * t / period
    x = np.vstack([30 * np.sin(w) + 5 * np.sin(2 * w), 3.0 * t + 2 * np.sin(w)])  # row 1 travels
    cycle, drift = loop_cycle(x, period, travel_rows=[1], return_drift=True)
    assert cycle.shape == (2, period)
    assert drift[1] == pytest.approx(3.0 * period) and drift[0] == 0.0
    np.testing.assert_allclose(cycle[1], 2 * np.sin(w[:period]), atol=1e-12)
    # a loop already smooth at its seam is left as it is (to a thousandth of a degree)
    np.testing.assert_allclose(loop_cycle(x, period, travel_rows=[1], close_seam=True)[0], cycle[0],
                               atol=1e-3)
    # a kink (the last frames bent away from the start) is closed: the seam step
    # comes back to what the steps beside it lead to; the frames a quarter cycle
    # or more from the seam stay, and none moves by more than half the excess
    kinked = x.copy()
    kinked[0, period - 4 : period] += np.array([0.5, 1.5, 3.0, 5.0])
    closed = loop_cycle(kinked, period, close_seam=True)
    raw = loop_cycle(kinked, period)
    far = slice(period // 4, period - period // 4)
    np.testing.assert_array_equal(closed[:, far], raw[:, far])
    assert not np.array_equal(closed[0, :3], raw[0, :3])  # both sides take part
    seam_raw = abs(raw[0, 0] - raw[0, -1] - (raw[0, -1] - raw[0, -2]))
    seam_closed = abs(closed[0, 0] - closed[0, -1] - (closed[0, -1] - closed[0, -2]))
    assert seam_closed < 0.5 * seam_raw
    assert np.abs(closed[0] - raw[0]).max() <= 0.5 * seam_raw
    with pytest.raises(ParameterError, match="period_frames"):
        loop_cycle(x, period - 5)
    with pytest.raises(ParameterError, match="travel_rows"):
        loop_cycle(x, period, travel_rows=[5])


def test_a_motion_with_a_contradicting_fps_or_channels_is_refused() -> None:
    # One motion coercer (issue 13): an fps other than the motion's own would
    # scale every period in seconds (it used to be taken silently: period_s
    # doubled at half the fps), so it is refused, as by retime and harmonics.
    motion = _synthetic_walk(88.6)
    same = detect_cycles(motion, fps=120.0, track=False, per_channel=False)
    assert same.period_s == pytest.approx(detect_cycles(motion, track=False, per_channel=False).period_s)
    with pytest.raises(ParameterError, match=r"fps=60\.0 contradicts the motion's frame time \(120 fps\)"):
        detect_cycles(motion, fps=60.0)
    with pytest.raises(ParameterError, match="channels"):
        detect_cycles(motion, channels=[f"c{i}" for i in range(motion.n_channels)])
    with pytest.raises(ParameterError, match="fps is required"):
        detect_cycles(motion.data)
