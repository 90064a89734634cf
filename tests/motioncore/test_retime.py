"""retime(): LCT dilation against analytic signals, real walks and bad parameters."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import scipy.fft

from motioncore import Joint, Motion, ParameterError, Skeleton, read_bvh, retime
from motioncore import quality as q

FPS = 120.0


def _sines(n: int, period: float, phases=(0.0,), harmonics: float = 0.3) -> np.ndarray:
    t = np.arange(n)
    rows = [
        np.sin(2 * np.pi * t / period + ph) + harmonics * np.sin(4 * np.pi * t / period + 2 * ph + 1)
        for ph in phases
    ]
    return np.stack(rows)


@pytest.mark.parametrize("factor", [2.0, 0.5, 3.3])
def test_non_integer_period_is_kept_with_exact_length(factor: float) -> None:
    x = _sines(600, 37.3, phases=(0.0, 1.0, 2.5))
    result = retime(x, fps=FPS, factor=factor)
    y = result.data
    assert y.shape == (3, round(factor * 600))
    assert result.report.method == "lct"
    # one cycle ≥ 37.3 frames, rounded up to a fast (11-smooth) DCT length
    assert result.report.block_length == scipy.fft.next_fast_len(38)
    err = q.period_error(x, y)
    assert np.all(np.abs(err) < 0.005), err


def test_a_pure_sine_continues_without_drift() -> None:
    # Every one-cycle block of a sine is the same packet: the retimed sine must
    # be the same sine, phase-continuous, however many blocks are replicated.
    period = 97.3
    n = 700
    x = np.sin(2 * np.pi * np.arange(n) / period)[None, :]
    y = retime(x, fps=FPS, factor=3.3).data[0]
    reference = np.sin(2 * np.pi * np.arange(y.size) / period)
    assert np.max(np.abs(y - reference)) < 0.01


def test_continuity_at_block_borders_and_ends() -> None:
    x = _sines(500, 41.7, phases=(0.0, 0.7))
    for factor in (0.5, 2.0, 3.3):
        result = retime(x, fps=FPS, factor=factor)
        y = result.data
        assert np.all(q.jump_ratio(x, y) <= 1.02)
        assert np.all(q.acceleration_ratio(x, y) <= 1.05)
        report = result.report.quality
        assert report.jump_ratio_at_borders["max"] <= 1.02
        assert report.acceleration_ratio_at_borders["max"] <= 1.05


def test_start_pose_is_kept() -> None:
    x = _sines(400, 33.3, phases=(0.3, 1.9)) + np.array([[5.0], [-2.0]])
    for method in ("lct", "reparam", "resample"):
        y = retime(x, fps=FPS, factor=2.0, method=method).data
        np.testing.assert_allclose(y[:, 0], x[:, 0], atol=1e-9)


def test_pendulum_with_friction_still_decays_stretched() -> None:
    # Paper Fig. 10: one frequency whose amplitude decays; retimed ×2 the
    # oscillation keeps its period and the decay takes twice as long.
    n, period = 900, 45.5
    t = np.arange(n)
    x = ((1.0 - t / (1.15 * n)) ** 2 * np.cos(2 * np.pi * t / period))[None, :]
    y = retime(x, fps=FPS, factor=2.0).data
    assert abs(q.period_error(x, y)[0]) < 0.005
    assert q.envelope_error(x, y, window_frames=period)[0] < 0.1
    first = np.abs(y[0, : 2 * int(period)]).max()
    last = np.abs(y[0, -2 * int(period) :]).max()
    assert last < 0.2 * first


def test_loop_is_seamless_and_exact_length() -> None:
    x = _sines(520, 37.3, phases=(0.0, 2.0))
    for factor in (0.5, 2.0, 3.3):
        result = retime(x, fps=FPS, factor=factor, loop=True)
        y = result.data
        assert y.shape[1] == round(factor * 520)
        seam = q.loop_seam(y)
        assert np.all(seam.step_ratio <= 1.1)
        assert np.all(seam.velocity_change_ratio <= 1.5)
        rep = result.report
        assert rep.loop and rep.loop_cycles == max(1, round(y.shape[1] / 37.3))
        assert rep.loop_period_frames == pytest.approx(y.shape[1] / rep.loop_cycles)
        assert rep.quality.seam_step_ratio["max"] <= 1.1


@pytest.mark.parametrize("factor", [2.0, 3.3])
def test_output_stays_in_the_input_range_when_cycles_differ(factor: float) -> None:
    # A cycle of 40 frames under slow random wander (real captures never close
    # a cycle exactly): a block next to a copy of itself must not add the
    # mirrored alias of another part of the clip (the LCT inverse put up to 6%
    # of the range outside it here; every output sample is a convex mix now).
    from scipy.ndimage import gaussian_filter1d

    rng = np.random.default_rng(3)
    t = np.arange(110)
    x = np.sin(2 * np.pi * t / 40.0)[None] + 3.0 * gaussian_filter1d(
        rng.standard_normal((16, t.size)), 4, axis=1)
    y = retime(x, fps=FPS, factor=factor, method="lct").data
    assert np.nanmax(q.overshoot(x, y)) <= 0.005
    np.testing.assert_allclose(y[:, 0], x[:, 0], atol=1e-12)


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_a_changing_pace_keeps_its_local_period(factor: float) -> None:
    # Period 40 → 60 frames over 1800 frames: one block length for the whole
    # clip would give every output cycle ~50 frames (a local error of ~5%);
    # the period track's warp gives each local cycle one block.
    n, p0, p1 = 1800, 40.0, 60.0
    k = (p1 - p0) / n
    phase = 2 * np.pi * np.log1p(k * np.arange(n) / p0) / k
    x = np.stack([np.sin(phase), np.cos(phase) + 0.5 * np.sin(2 * phase + 1)])
    result = retime(x, fps=FPS, factor=factor, method="lct")
    assert any(note.startswith("pace changes") for note in result.report.notes)
    err = q.local_period_error(x, result.data, window_frames=300)
    assert np.all(err < 0.01), err
    assert np.nanmax(q.overshoot(x, result.data)) < 0.005
    np.testing.assert_allclose(result.data[:, 0], x[:, 0], atol=1e-9)


def test_a_compressed_pendulum_decays_from_its_start() -> None:
    # ×0.25 of a 7.5-cycle decaying pendulum: output block 1 must already show
    # the source at 4× speed (it used to be source block 1 whatever the
    # factor, holding the start's large swings back: envelope error 0.65).
    t = np.arange(900)
    pend = ((1.0 - t / (1.15 * t.size)) ** 2 * np.cos(2 * np.pi * t / 120.0))[None]
    y = retime(pend, fps=FPS, factor=0.25, method="lct").data
    assert q.envelope_error(pend, y, window_frames=120.0)[0] < 0.3
    assert y[0, 0] == pytest.approx(pend[0, 0], abs=1e-12)


def test_phase_relation_between_coupled_channels_is_kept() -> None:
    period = 52.9
    t = np.arange(600)
    left = np.sin(2 * np.pi * t / period)
    right = np.sin(2 * np.pi * t / period - 2 * np.pi * 0.3) + 0.2 * np.sin(4 * np.pi * t / period)
    x = np.stack([left, right])
    for factor in (0.5, 2.0, 3.3):
        y = retime(x, fps=FPS, factor=factor).data
        change = q.phase_coupling_change(x[0], x[1], y[0], y[1], period_frames_x=period)
        assert abs(change) < 0.01


def _walker(n: int = 600, period: float = 61.3, speed_per_s: float = 150.0) -> Motion:
    t = np.arange(n)
    frame_time = 1.0 / FPS
    hips_x = speed_per_s * t * frame_time + 2.0 * np.sin(2 * np.pi * t / period)
    hips_y = 90.0 + 1.5 * np.sin(4 * np.pi * t / period)
    hips_z = 0.5 * np.sin(2 * np.pi * t / period + 1.0)
    # a yaw that crosses ±180° (wrapped as BVH writes it)
    yaw = 175.0 + 20.0 * np.sin(2 * np.pi * t / period)
    yaw = (yaw + 180.0) % 360.0 - 180.0
    pitch = 10.0 * np.sin(2 * np.pi * t / period + 0.5)
    roll = np.zeros(n)
    leg = 30.0 * np.sin(2 * np.pi * t / period + 2.0)
    data = np.stack([hips_x, hips_y, hips_z, yaw, pitch, roll, leg, 0.5 * leg, 0 * leg])
    skeleton = Skeleton(
        joints=(
            Joint("Hips", None, (0.0, 0.0, 0.0),
                  ("Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation", "Zrotation")),
            Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), ("Xrotation", "Yrotation", "Zrotation"),
                  end_site=(0.0, -40.0, 0.0)),
        )
    )
    return Motion(data=data, channels=skeleton.channel_names(), frame_time=frame_time,
                  skeleton=skeleton)


def test_root_keeps_walking_forward_and_euler_is_written_back_valid() -> None:
    motion = _walker()
    before = motion.data.copy()
    result = retime(motion, factor=2.0)
    assert np.array_equal(motion.data, before)  # input untouched
    out = result.motion
    assert out is not None and out.skeleton == motion.skeleton
    assert out.channels == motion.channels and out.frame_time == motion.frame_time
    hips_x = out.data[0]
    steps = np.diff(hips_x)
    # forward at the input's speed, never back (the sway is smaller than a step)
    assert steps.min() > 0
    assert steps.mean() == pytest.approx(150.0 / FPS, rel=0.01)
    assert hips_x[-1] - hips_x[0] == pytest.approx(2 * (motion.data[0, -1] - motion.data[0, 0]),
                                                    rel=0.02)
    rot = [i for i, c in enumerate(out.channels) if c.endswith("rotation")]
    # Euler written on the branch that follows the input's first frame: no
    # channel jumps by 360° (the yaw crossing ±180° is one smooth path)
    assert np.abs(out.data[rot, 0] - before[rot, 0]).max() < 1e-6
    assert np.abs(np.diff(out.data[rot], axis=1)).max() < 90.0
    yaw = out.data[3]
    assert np.abs(np.diff(yaw)).max() <= 1.02 * np.abs(np.diff(np.unwrap(before[3], period=360))).max()
    assert result.report.root_velocity_per_s["Hips.Xposition"] == pytest.approx(150.0, rel=0.01)


def test_auto_falls_back_to_reparametrization_for_a_non_cyclic_clip() -> None:
    t = np.linspace(0.0, 1.0, 300)
    jump = np.stack([np.exp(-((t - 0.5) / 0.08) ** 2) * 40.0, 10.0 * t**2])
    result = retime(jump, fps=FPS, factor=2.0)
    assert result.report.method == "reparam"
    assert "reparametrization" in result.report.reason
    assert result.data.shape == (2, 600)
    # time scaling: the bump is twice as wide, same height, start and end kept
    np.testing.assert_allclose(result.data[:, [0, -1]], jump[:, [0, -1]], atol=1e-9)
    assert result.data[0].max() == pytest.approx(40.0, rel=0.01)
    # forcing the LCT on a clip too short to hold a replicable cycle is an error
    short = np.sin(2 * np.pi * np.arange(100) / 80.0)[None, :]
    with pytest.raises(ParameterError, match="lct"):
        retime(short, fps=FPS, factor=2.0, method="lct")
    forced = retime(jump, fps=FPS, factor=2.0, method="lct") if np.isfinite(
        result.report.period_frames or np.nan) else None
    if forced is not None:
        assert forced.report.method == "lct" and "unreliable" in forced.report.reason


def test_lengths_by_frames_and_duration_and_json_report() -> None:
    x = _sines(480, 40.4)
    by_frames = retime(x, fps=FPS, frames=1000)
    assert by_frames.data.shape == (1, 1000)
    by_time = retime(x, fps=FPS, duration_s=7.3)
    assert by_time.data.shape == (1, round(7.3 * FPS))
    report = by_time.report.to_dict()
    text = json.dumps(report, allow_nan=False)
    assert json.loads(text)["n_frames_out"] == round(7.3 * FPS)
    assert report["cycle"]["period_frames"] == pytest.approx(40.4, rel=0.005)
    assert report["lct"]["block_length"] == scipy.fft.next_fast_len(41)
    assert report["method"] == "lct" and "cyclic" in report["reason"]
    with pytest.raises(Exception):
        by_time.data[0, 0] = 1.0  # read-only result


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"factor": 2.0, "frames": 100},
        {"factor": 2.0, "duration_s": 1.0},
        {"factor": 0.1},
        {"factor": 9.0},
        {"factor": float("nan")},
        {"frames": 0},
        {"frames": 10.5},
        {"frames": 5000},
        {"duration_s": -1.0},
        {"factor": 2.0, "method": "wsola"},
        {"factor": 2.0, "loop": "yes"},
    ],
)
def test_bad_parameters_raise_parameter_error(kwargs: dict) -> None:
    x = _sines(300, 30.3)
    with pytest.raises(ParameterError):
        retime(x, fps=FPS, **kwargs)


def test_array_needs_fps_and_matching_channel_names() -> None:
    x = _sines(300, 30.3)
    with pytest.raises(ParameterError, match="fps"):
        retime(x, factor=2.0)
    with pytest.raises(ParameterError, match="channel"):
        retime(x, fps=FPS, factor=2.0, channels=["a", "b"])


def test_harmonic_method_is_wired() -> None:
    x = _sines(480, 40.4, phases=(0.0, 1.0))
    result = retime(x, fps=FPS, factor=2.0, method="harmonic")
    assert result.data.shape == (2, 960)
    assert result.report.method == "harmonic"


@pytest.mark.corpus
def test_corpus_walk_retimed(corpus_dir) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        motion = read_bvh(corpus_dir / "cmu_12_01_walk.bvh")
    for factor in (0.5, 2.0):
        result = retime(motion, factor=factor)
        rep = result.report
        assert result.data.shape == (motion.n_channels, round(factor * motion.n_frames))
        assert rep.method == "lct" and rep.is_cyclic
        assert rep.period_frames == pytest.approx(154, rel=0.02)  # the manifest's stride
        assert rep.quality.jump_ratio["median"] <= 1.05
        assert rep.quality.acceleration_ratio["median"] <= 1.05
        assert rep.quality.overshoot["p90"] <= 0.05
        z = result.motion.data[motion.channel_index("Hips.Zposition")]
        # walks forward (along +Z here) the whole time, at the input's speed
        speed_in = (motion.data[2, -1] - motion.data[2, 0]) / motion.n_frames
        assert (z[-1] - z[0]) / z.size == pytest.approx(speed_in, rel=0.1)
    looped = retime(motion, factor=2.0, loop=True)
    assert looped.report.quality.seam_step_ratio["p90"] <= 1.1


def test_groups_are_reported_and_the_skeleton_shares_one_block() -> None:
    period = 44.4
    t = np.arange(500)
    legs = np.stack([np.sin(2 * np.pi * t / period), np.sin(2 * np.pi * t / period + np.pi)])
    bob = 0.5 * np.sin(4 * np.pi * t / period)[None, :]  # half-cycle bob
    x = np.concatenate([legs, bob])
    names = ["LeftUpLeg.Xrotation", "RightUpLeg.Xrotation", "Spine.Yposition"]
    result = retime(x, fps=FPS, factor=2.0, channels=names, groups={"legs": names[:2]})
    cycles = result.report.to_dict()["group_cycles"]
    assert set(cycles) == {"all", "legs"}
    assert cycles["legs"]["period_frames"] == pytest.approx(period, rel=0.01)
    # one block length for all three: the bob keeps its half-cycle, the legs their anti-phase
    assert result.report.block_length == scipy.fft.next_fast_len(45)
    y = result.data
    assert abs(q.phase_coupling_change(x[0], x[1], y[0], y[1], period_frames_x=period)) < 0.01
    assert abs(q.period_error(x[2:], y[2:])[0]) < 0.005


def test_measure_false_skips_the_quality_figures() -> None:
    x = _sines(400, 40.4)
    fast = retime(x, fps=FPS, factor=2.0, measure=False)
    full = retime(x, fps=FPS, factor=2.0)
    assert fast.report.quality is None and fast.report.to_dict()["quality"] is None
    np.testing.assert_array_equal(fast.data, full.data)
    assert full.report.quality is not None


def test_static_root_above_moving_hips_gets_the_trend() -> None:
    # Bandai-Namco layout: a static ROOT with position channels, the walker's
    # translation on the hips below it.
    t = np.arange(480)
    period = 40.4
    hips_z = 2.0 * t + 3.0 * np.sin(2 * np.pi * t / period)
    data = np.stack([np.zeros_like(t, dtype=float), hips_z,
                     20.0 * np.sin(2 * np.pi * t / period)])
    names = ["joint_Root.Zposition", "Hips.Zposition", "Hips.Xrotation"]
    y = retime(data, fps=FPS, factor=2.0, channels=names).data
    assert np.diff(y[1]).min() > 0  # keeps walking forward, no jump back
    assert (y[1, -1] - y[1, 0]) == pytest.approx(2.0 * (y.shape[1] - 1), rel=0.02)


@pytest.mark.parametrize("method", ["auto", "lct", "reparam", "resample", "harmonic"])
@pytest.mark.parametrize("factor", [1.0, 2.0])
def test_rotation_rows_stay_on_the_inputs_branch_and_the_input_array_is_untouched(
    method: str, factor: float
) -> None:
    # Beyond ±180° in value. Issue 12: the output follows the input's branch
    # (no 360° jump; it was wrapped into (−180, 180] before, which made one
    # wherever a channel crossed ±180°); factor 1 is the input itself.
    t = np.arange(240)
    x = np.stack([100.0 + 150.0 * np.sin(2 * np.pi * t / 40.0),
                  -120.0 + 90.0 * np.cos(2 * np.pi * t / 40.0),
                  20.0 * np.sin(2 * np.pi * t / 40.0)])
    before = x.copy()
    names = ["J.Zrotation", "J.Xrotation", "J.Yrotation"]
    result = retime(x, fps=FPS, channels=names, factor=factor, method=method)
    assert np.array_equal(x, before)
    out = np.asarray(result.data)
    assert out.shape == (3, round(240 * factor))
    if factor == 1.0:
        np.testing.assert_array_equal(out, x)
    np.testing.assert_allclose(out[:, 0], x[:, 0], atol=1e-6)
    assert np.abs(np.diff(out, axis=1)).max() < 60.0
    assert out[0].max() > 180.0


def test_a_loop_fitted_to_whole_cycles_says_its_steps_changed() -> None:
    """A loop holds whole cycles, so a length between two counts changes the
    step duration: the report says so (it said "kept" before)."""
    fps, period = 120.0, 100.0
    t = np.arange(500)
    x = np.stack([np.sin(2 * np.pi * t / period), np.cos(2 * np.pi * t / period)])
    report = retime(x, fps=fps, frames=240, loop=True).report
    assert report.loop_cycles == 2 and report.loop_period_frames == 120.0
    assert report.cadence.startswith("fitted to the loop") and "slower" in report.cadence
    fitted = retime(x, fps=fps, frames=300, loop=True).report
    assert fitted.cadence.startswith("kept")


def test_has_cycle_is_the_answer_retime_gives() -> None:
    """The service refuses an lct job before queueing it with has_cycle: it must
    say what retime itself decides (the same analysis), both ways."""
    from motioncore.retime import has_cycle

    t = np.arange(400)
    walk = np.stack([np.sin(2 * np.pi * t / 50.0), np.cos(2 * np.pi * t / 50.0)])
    ramp = np.stack([t / 400.0, (t / 400.0) ** 2])
    assert has_cycle(walk, fps=100.0)
    assert retime(walk, fps=100.0, factor=2, method="lct").report.path == "overlap-add"
    assert not has_cycle(ramp, fps=100.0)
    with pytest.raises(ParameterError, match="needs a cycle"):
        retime(ramp, fps=100.0, factor=2, method="lct")
