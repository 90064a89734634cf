"""Retiming a clip that is itself one cycle (a game loop asset): detect_cycles'
whole-clip seam → retime lays whole cycles end to end (on a circle in loop mode)."""

from __future__ import annotations
import re

import numpy as np
import pytest

from motioncore import Motion, detect_cycles, retime, split_root_translation, unwrap_rotations
from motioncore import quality as q

from .test_cycles import _one_cycle_skeleton
from tests.conftest import read_corpus_motion

TRAVEL = 200.0  # root advance per cycle, as in the Bandai-Namco run


def _residual(motion_in: Motion, result) -> np.ndarray:
    """Unwrapped output with the ROOT travel retime kept (report.root_velocity_per_s) removed:
    in loop mode the root is not looped, a game applies it as root motion."""
    out = unwrap_rotations(result.data, motion_in.channels)
    t_s = np.arange(out.shape[1]) / motion_in.fps
    for name, velocity in result.report.root_velocity_per_s.items():
        out[motion_in.channel_index(name)] -= velocity * t_s
    return out


def _assert_seamless(motion_in: Motion, result, *, bar: bool = True) -> None:
    """The step from the last frame to the first is an ordinary step of the loop:
    it departs from the steps beside it about as little as ordinary steps do
    from their own neighbours (continuous velocity), and, with ``bar``, it is at most
    1.1× the largest ordinary step (quality.loop_seam, every moving channel)."""
    residual = _residual(motion_in, result)
    # The root's rotation carries its heading, a turning rate integrated over
    # the loop (issue 12): a game applies the per-loop turn as root motion
    # (report.root_motion["per_cycle"]["turn_deg"]), so its seam is not judged here.
    root = (result.report.root_motion or {}).get("joint")
    residual = residual[[c.rpartition(".")[0] != root or not c.endswith("rotation")
                         for c in motion_in.channels]]
    # channels that move at least half a degree (or unit), as bench/retime_quality
    # counts them: below that, rounding noise of static offsets
    residual = residual[np.ptp(residual, axis=1) >= 0.5]
    steps = np.diff(residual, axis=1, append=residual[:, :1])  # circular; [-1] is the seam
    kink = np.abs(steps - 0.5 * (np.roll(steps, 1, axis=1) + np.roll(steps, -1, axis=1)))
    scale = np.abs(steps).max(axis=1)
    # (sampled at another phase of the cycle than the interior cycle borders,
    # the seam's kink may exceed theirs a little; a jump makes it several times larger)
    assert np.all(kink[:, -1] <= 1.25 * kink[:, :-1].max(axis=1) + 1e-9 * scale)
    if bar:
        assert np.nanmax(q.loop_seam(residual).step_ratio) <= 1.1


def _one_cycle_motion(duplicate_last: bool = False, period: int = 24) -> Motion:
    return _one_cycle_skeleton(period + (1 if duplicate_last else 0), period,
                               travel_per_cycle=TRAVEL)


@pytest.mark.parametrize("duplicate_last", [False, True])
def test_factor_two_tiles_the_cycle_and_keeps_walking(duplicate_last: bool) -> None:
    period = 24
    motion = _one_cycle_motion(duplicate_last, period)
    result = retime(motion, factor=2.0)
    report = result.report
    n_out = 2 * motion.n_frames
    assert result.data.shape == (motion.n_channels, n_out)
    assert report.method == "lct" and report.period_frames == period
    assert "one loopable cycle" in report.reason
    # Issue 13: tiling computes no LCT, and the report says so (it used to call
    # this "lct" with invented block geometry, block_length = P, 1 block).
    assert report.path == "tile" and report.block_length is None and report.n_blocks_in is None
    # The analytic continuation: the same generator on frames f … f + n_out − 1,
    # f the phase whose part cycle keeps the output's amplitude and speed (0
    # when the output is whole cycles: 48 frames of 24, or 50 of 25).
    said = re.search(r"from the cycle's frame (\d+)", report.reason)
    first = int(said.group(1)) if said else 0
    assert (first == 0) == (n_out % period == 0)
    expected = _one_cycle_skeleton(first + n_out, period, travel_per_cycle=TRAVEL).data[:, first:]
    rotations = np.array([c.endswith("rotation") for c in motion.channels])
    # (an open retime plays the cycle as it is: no seam closure)
    np.testing.assert_allclose(result.data[rotations], expected[rotations], atol=1e-9)
    # The root (travel per cycle D, no sideways drift): its steps exact when the
    # last frame repeats the first (D = x[n−1] − x[0]); else D is read off the
    # steps beside the seam, good to the third difference of the sway. The path
    # starts where the input's does; the height is played as it is.
    path = [motion.channel_index(f"Hips.{a}position") for a in "XZ"]
    np.testing.assert_allclose(result.data[path, 0], motion.data[path, 0], atol=1e-9)
    tol = 1e-9 if duplicate_last else 0.1
    np.testing.assert_allclose(np.diff(result.data[path]), np.diff(expected[path]), atol=tol)
    height = motion.channel_index("Hips.Yposition")
    np.testing.assert_allclose(result.data[height], expected[height], atol=tol)
    z = motion.channel_index("Hips.Zposition")
    assert np.all(np.diff(result.data[z]) > 0)  # keeps walking forward
    assert report.root_velocity_per_s["Hips.Zposition"] == pytest.approx(
        TRAVEL / period * motion.fps, rel=2e-3)  # the mean over 50 frames (2.08 cycles), sway included
    # (the mean over 2.08 cycles: the sideways sway's part cycle is in it)
    assert abs(report.root_velocity_per_s["Hips.Xposition"]) < 0.5


@pytest.mark.parametrize("factor,duration_s", [(None, 3.7), (0.5, None), (2.0, None), (3.3, None)])
def test_loop_mode_gives_whole_cycles_seamlessly(factor, duration_s) -> None:
    motion = _one_cycle_motion(period=24)
    kwargs = {"duration_s": duration_s} if duration_s is not None else {"factor": factor}
    result = retime(motion, loop=True, **kwargs)
    n_out = int(round(duration_s * motion.fps)) if duration_s else int(round(factor * motion.n_frames))
    assert result.data.shape[1] == n_out  # exact length
    report = result.report
    assert report.method == "lct" and report.loop
    assert report.loop_cycles == max(1, round(n_out / 24))
    assert report.loop_period_frames == pytest.approx(n_out / report.loop_cycles)
    # Fewer frames than one cycle (×0.5: 12 for 24) sample it coarsely: the seam
    # may then be the loop's fastest step, so only continuity is asserted.
    compressed = n_out < 24
    _assert_seamless(motion, result, bar=not compressed)
    if not compressed:
        assert report.quality.seam_step_ratio["max"] <= 1.1
    z = motion.channel_index("Hips.Zposition")
    assert result.data[z, -1] - result.data[z, 0] > 0.9 * TRAVEL * (n_out - 1) / 24


def _bench_one_cycle_clip(n_frames: int = 120, n_joints: int = 32) -> Motion:
    """As bench/service.py builds it: root 6 channels + 30 joints × 3 rotations, every
    channel a1·sin(2πt/n + p1) + a2·sin(4πt/n + p2): exactly one cycle of n frames."""
    rng = np.random.default_rng(7)
    t = np.arange(n_frames) / n_frames
    names, rows = [], []
    joints = [("Hips", ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"])]
    joints += [(f"J{j}", ["Zrotation", "Xrotation", "Yrotation"]) for j in range(1, n_joints - 1)]
    for joint, channels in joints:
        for c in channels:
            names.append(f"{joint}.{c}")
            a1, a2 = rng.uniform(2, 30), rng.uniform(0, 8)
            p1, p2 = rng.uniform(0, 2 * np.pi, 2)
            base = 90.0 if c == "Yposition" else 0.0
            rows.append(base + a1 * np.sin(2 * np.pi * t + p1) + a2 * np.sin(4 * np.pi * t + p2))
    return Motion.from_fps(np.round(np.array(rows), 4), names, fps=120.0)


def test_service_benchmark_clip_is_one_cycle_and_loops_in_whole_cycles() -> None:
    motion = _bench_one_cycle_clip()
    assert motion.n_channels == 96
    analysis = detect_cycles(motion, track=False, per_channel=False)
    assert analysis.period_source == "seam" and analysis.period_frames == 120
    result = retime(motion, duration_s=3.7, loop=True)
    assert result.data.shape == (96, 444)
    assert result.report.loop_cycles == 4  # 444 / 120 = 3.7 → 4 whole cycles
    _assert_seamless(motion, result)
    plain = retime(motion, duration_s=3.7)
    assert plain.report.method == "lct" and plain.data.shape == (96, 444)
    # one cycle later the pose is the output's first one again (the period is
    # kept; the root's travel per cycle read off the steps beside the seam, to
    # 1e-3); 3.7 cycles start at the phase whose part cycle keeps the output's
    # amplitude and speed, an input frame
    said = re.search(r"from the cycle's frame (\d+)", plain.report.reason)
    first = int(said.group(1)) if said else 0
    rotations = np.array([c.endswith("rotation") for c in motion.channels])
    # (the root's heading, a turning rate, is read off the steps beside the seam too)
    np.testing.assert_allclose(plain.data[rotations, 120], plain.data[rotations, 0], atol=1e-3)
    np.testing.assert_allclose(plain.data[rotations, 120][3:], plain.data[rotations, 0][3:],
                               atol=1e-9)
    np.testing.assert_allclose(plain.data[rotations, 0][3:], motion.data[rotations, first][3:],
                               atol=1e-9)
    np.testing.assert_allclose(plain.data[~rotations, 120], plain.data[~rotations, 0], atol=2e-3)


def test_a_gesture_whose_end_meets_its_start_is_not_tiled() -> None:
    t = np.arange(90.0)
    bump = lambda centre, width: np.exp(-(((t - centre) / width) ** 2))  # noqa: E731
    x = np.vstack([60 * bump(40, 7), -35 * bump(43, 8), 20 * bump(38, 10)])
    result = retime(x, fps=30.0, factor=2.0, channels=["A.Xrotation", "B.Xrotation", "C.Xrotation"])
    assert result.report.method == "reparam" and not result.report.is_cyclic


def _corpus_motion(corpus_dir, name: str) -> Motion:
    return read_corpus_motion(name)


@pytest.mark.corpus
@pytest.mark.parametrize("local_file,period", [
    ("bandai_dataset-1_run_normal_001.bvh", "n-1"),
    ("mixamo_walking_inplace_mixed6ch_30fps.bvh", "n"),
])
def test_corpus_one_cycle_clips_retime_in_whole_cycles(corpus_dir, local_file: str, period: str) -> None:
    motion = _corpus_motion(corpus_dir, local_file)
    p = motion.n_frames - 1 if period == "n-1" else motion.n_frames
    doubled = retime(motion, factor=2.0)
    assert doubled.report.method == "lct" and doubled.report.period_frames == p
    assert doubled.data.shape[1] == 2 * motion.n_frames
    # the cycle is kept: one period later the pose is the first one again (the
    # input's frame f: a part cycle starts at the phase that keeps the output's
    # amplitude and speed, 0 when the output is whole cycles)
    said = re.search(r"from the cycle's frame (\d+)", doubled.report.reason)
    first = int(said.group(1)) if said else 0
    rotations = np.array([c.endswith("rotation") for c in motion.channels])
    # (the root's heading is a turning rate now: it advances by the clip's own
    # per-cycle turn, under a degree on these assets; every other joint exactly)
    root = np.array([c.rpartition(".")[0] == doubled.report.root_motion["joint"]
                     for c in motion.channels])
    turned = (doubled.data[rotations, p] - motion.data[rotations, first] + 180.0) % 360.0 - 180.0
    assert np.abs(turned[~root[rotations]]).max() < 1e-6
    assert np.abs(turned[root[rotations]]).max() < 1.0
    for kwargs in ({"duration_s": 3.7}, {"factor": 0.5}, {"factor": 2.0}, {"factor": 3.3}):
        looped = retime(motion, loop=True, **kwargs)
        n_out = (int(round(3.7 * motion.fps)) if "duration_s" in kwargs
                 else int(round(kwargs["factor"] * motion.n_frames)))
        assert looped.data.shape[1] == n_out
        assert looped.report.loop_cycles == max(1, round(n_out / p))
        if n_out >= p:
            _assert_seamless(motion, looped)
        # (×0.5 plays the cycle in fewer frames than it has — 12 of 23, 16 of 31 —
        # at double speed: a fast foot flick at the end of the mixamo cycle then
        # makes the seam the loop's largest step, 3.4× the next one; not asserted)
    split = split_root_translation(motion)
    if split.rows.size and np.ptp(motion.data[split.rows], axis=1).max() > 100:
        # Bandai: the root keeps running forward at its speed
        row = split.rows[np.argmax(np.ptp(motion.data[split.rows], axis=1))]
        looped = retime(motion, duration_s=3.7, loop=True)
        # Issue 12: a loop keeps the root's per-cycle travel (its K cycles take
        # n_out frames, within half a cycle of K·P, so its speed may differ by that)
        per_cycle = motion.data[row, -1] - motion.data[row, 0]
        travelled = looped.data[row, -1] - looped.data[row, 0]
        n_out, k = looped.data.shape[1], looped.report.loop_cycles
        assert travelled == pytest.approx(k * per_cycle * (n_out - 1) / n_out, rel=0.01)
