"""End segments that are not the motion (motioncore.clip_ends, issue 12): a bind
pose frame 0, a held pose after a jump at the end. The retime keeps them as
they were and retimes the motion between them; a loop leaves them out."""

from __future__ import annotations

import re

import numpy as np
import pytest

from motioncore import Motion, prepare_retime, retime
from motioncore import clip_ends
from motioncore.clip_ends import find_clip_ends, step_scores
from motioncore.pose_signals import quat_from_euler, to_pose_signals
from motioncore.rotations import joint_rotations
from tests.conftest import read_corpus_motion

FPS = 60.0
TAIL = 40


def _walker(n: int = 600, period: float = 60.0, seed: int = 0) -> np.ndarray:
    """A straight walker (n_channels, n) with its channel names: root travel and
    bob, legs in anti-phase, a knee and a spine, a little noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    ph = 2 * np.pi * t / period
    rows = {
        "Hips.Xposition": 0.3 * np.sin(ph / 2), "Hips.Yposition": 90 + 2 * np.cos(2 * ph),
        "Hips.Zposition": 1.5 * t,
        "Hips.Zrotation": 3 * np.sin(ph), "Hips.Yrotation": 5 * np.sin(ph),
        "Hips.Xrotation": 4 * np.sin(2 * ph),
        "LeftUpLeg.Zrotation": 5 * np.sin(ph), "LeftUpLeg.Yrotation": 2 * np.cos(ph),
        "LeftUpLeg.Xrotation": 30 * np.sin(ph),
        "RightUpLeg.Zrotation": -5 * np.sin(ph), "RightUpLeg.Yrotation": -2 * np.cos(ph),
        "RightUpLeg.Xrotation": -30 * np.sin(ph),
        "LeftLeg.Zrotation": 2 * np.sin(ph), "LeftLeg.Yrotation": np.cos(ph),
        "LeftLeg.Xrotation": 25 + 25 * np.sin(ph + 1),
        "RightLeg.Zrotation": -2 * np.sin(ph), "RightLeg.Yrotation": -np.cos(ph),
        "RightLeg.Xrotation": 25 - 25 * np.sin(ph + 1),
        "Spine.Zrotation": 2 * np.sin(ph), "Spine.Yrotation": 6 * np.sin(ph),
        "Spine.Xrotation": 8 + np.cos(2 * ph),
    }
    x = np.array(list(rows.values()))
    x[3:] += 0.05 * rng.standard_normal(x[3:].shape)
    return x, tuple(rows)


def _defective(n: int = 600) -> Motion:
    """The walker with a bind pose frame 0 (every joint turned 45° per axis from
    the walk's first pose, as a T-pose's arms are from a walk's) and, after its
    motion, a jump into a pose held for TAIL frames at the origin (a capture
    reset)."""
    x, names = _walker(n)
    bind = x[:, :1].copy()
    bind[3:] += 45.0
    held = np.repeat(x[:, n // 3 : n // 3 + 1], TAIL, axis=1)
    held[3:] += 40.0  # far from every pose of the walk
    held[0], held[2] = 0.0, 0.0
    return Motion.from_fps(np.concatenate([bind, x, held], axis=1), names, fps=FPS)


def _root(m: Motion):
    _, pose = to_pose_signals(m.data, m.channels, fps=m.fps)
    return pose.root


def _yaw(frame: np.ndarray, root) -> float:
    return clip_ends._heading(frame[list(root.rot.rows)], root)


def _assert_placed(out_seg: np.ndarray, in_seg: np.ndarray, out_anchor: np.ndarray,
                   in_anchor: np.ndarray, m: Motion) -> None:
    """A kept end segment: the input's own frames (a held pose over its output
    length by nearest frame), every channel but the root's rotation and
    horizontal position bit for bit; those turned and carried so that the step
    from the retimed motion's frame beside it (``out_anchor``) is the input's
    step from ``in_anchor``, seen as the retimed motion faces."""
    root = _root(m)
    moved = list(root.rot.rows) + [root.pos_rows[0], root.pos_rows[2]]
    rest = [i for i in range(m.n_channels) if i not in moved]
    held = clip_ends.held_frames(in_seg, out_seg.shape[1])
    _assert_same_pose(out_seg, held, rest, m)
    turn = _yaw(out_anchor, root) - _yaw(in_anchor, root)
    for k in range(out_seg.shape[1]):
        step_out = _yaw(out_seg[:, k], root) - _yaw(out_anchor, root)
        step_in = _yaw(held[:, k], root) - _yaw(in_anchor, root)
        assert np.isclose(np.remainder(step_out - step_in + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)
    xz = [root.pos_rows[0], root.pos_rows[2]]
    d_out, d_in = out_seg[xz] - out_anchor[xz, None], held[xz] - in_anchor[xz, None]
    c, s_ = np.cos(turn), np.sin(turn)
    assert np.allclose(d_out, [c * d_in[0] + s_ * d_in[1], -s_ * d_in[0] + c * d_in[1]], atol=1e-9)


def _assert_same_pose(a: np.ndarray, b: np.ndarray, rows: list[int], m: Motion) -> None:
    """Channels ``rows`` of two clips [shape=(c, k)] say the same: the joints'
    rotations the same rotations (their Euler angles may be another triple or
    turn, continued from the retimed motion's branch), every other row bit for bit."""
    joints = [jr for jr in joint_rotations(m.channels) if set(jr.rows) <= set(rows) and len(jr.rows) == 3]
    angles = {r for jr in joints for r in jr.rows}
    plain = [r for r in rows if r not in angles]
    assert np.array_equal(a[plain], b[plain])
    for jr in joints:
        qa = quat_from_euler(jr.order, a[list(jr.rows)])
        qb = quat_from_euler(jr.order, b[list(jr.rows)])
        assert np.allclose(np.abs((qa * qb).sum(axis=0)), 1.0, atol=1e-9), jr.joint


def _ends(m: Motion):
    x, pose = to_pose_signals(m.data, m.channels, fps=m.fps)
    return find_clip_ends(x, pose)


def test_finds_a_bind_pose_head_and_a_held_tail() -> None:
    m = _defective()
    e = _ends(m)
    assert e is not None
    assert (e.first, e.stop, e.head, e.tail) == (1, m.n_frames - TAIL, "outlier", "held")
    words = e.words(loop=False)
    assert "frame 0 is a bind pose outlier" in words and "kept as frame 0" in words
    assert f"held for the last {TAIL} frames" in words
    assert f"frames {m.n_frames - TAIL}…{m.n_frames - 1} are a held pose" in words
    assert words.endswith(f"the retime covers frames 1…{m.n_frames - TAIL - 1}")


def test_a_clean_clip_and_a_moving_end_have_no_end_segments() -> None:
    x, names = _walker()
    assert _ends(Motion.from_fps(x, names, fps=FPS)) is None
    # a jump followed by motion is the motion (a cut in the capture), not an end
    y = x.copy()
    y[3:, -TAIL:] += 40.0
    assert _ends(Motion.from_fps(y, names, fps=FPS)) is None
    # bare rows: no joints to read
    assert find_clip_ends(x, None) is None


def test_step_scores_are_one_on_an_ordinary_step() -> None:
    x, names = _walker()
    s, pose = to_pose_signals(x, names, fps=FPS)
    r = step_scores(s, pose)
    assert r.shape == (x.shape[1] - 1,)
    assert 0.8 < np.median(r) < 1.2 and r.max() < 5


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_open_retime_keeps_the_ends_and_retimes_the_motion_between(factor: float) -> None:
    m = _defective()
    n, stop = m.n_frames, m.n_frames - TAIL
    res = retime(m, factor=factor)
    n_out = round(factor * n)
    assert res.data.shape == (m.n_channels, n_out)           # the requested total length
    assert np.array_equal(res.data[:, 0], m.data[:, 0])      # the bind pose, as it was
    # a held pose, held about s times as long: the motion before it hands over
    # to the input's own last frames within a cycle (60 frames) of that length
    stop_out = res.ends.stop
    tail = n_out - stop_out
    assert abs(tail - factor * TAIL) <= 60
    note = re.search(r"runs to its frame (\d+), .* own frames (\d+)…(\d+), the last", res.report.notes[0])
    j, i = int(note[1]) + 1, int(note[2])
    assert int(note[3]) == stop - 1
    # the input's own frames (the root's placed as the retimed walk faces there)
    root = _root(m)
    moved = list(root.rot.rows) + [root.pos_rows[0], root.pos_rows[2]]
    rest = [k for k in range(m.n_channels) if k not in moved]
    _assert_same_pose(res.data[:, 1 + j : stop_out], m.data[:, i:stop], rest, m)
    inner = retime(m.with_data(m.data[:, 1:stop]), frames=n_out - 1 - tail)
    assert inner.report.factor == pytest.approx(factor, abs=0.1)  # the motion: about the factor asked
    # the held tail, placed where the retimed walk ends: the jump into it is
    # the input's, not one back across the whole path to where the input ended
    _assert_placed(res.data[:, -tail:], m.data[:, stop:], res.data[:, -tail - 1], m.data[:, stop - 1], m)
    assert abs(res.data[2, -1]) > 0.5 * abs(inner.data[2, -1])
    rep = res.report
    assert (rep.n_frames_in, rep.n_frames_out, rep.factor) == (n, n_out, n_out / n)
    assert rep.notes[0].startswith("frame 0 is a bind pose outlier")
    assert f"held for the last {tail} frames" in rep.notes[0]
    assert rep.reason.startswith(f"frames 1…{stop - 1}, the motion between the clip's end segments")
    # the output's jumps are the input's two, and every step between them is ordinary
    s, pose = to_pose_signals(res.data, m.channels, fps=FPS)
    r = step_scores(s, pose)
    assert r[0] > 20 and r[n_out - tail - 1] > 20
    assert r[1 : n_out - tail - 1].max() < 5


def test_a_turning_walkers_tail_turns_with_it() -> None:
    # The walker turns 0.3°/frame: retimed x2 it ends facing ~100° further round
    # than the input did. Its held tail keeps the input's heading step and
    # offset from the motion's last frame, seen from where the output faces.
    x, names = _walker(600)
    yaw = names.index("Hips.Yrotation")
    x[yaw] += 0.3 * np.arange(x.shape[1])
    held = np.repeat(x[:, 200:201], TAIL, axis=1)
    held[3:] += 40.0
    held[0], held[2], held[yaw] = 5.0, -7.0, 10.0
    m = Motion.from_fps(np.concatenate([x, held], axis=1), names, fps=FPS)
    assert _ends(m) is not None
    res = retime(m, factor=2.0)
    stop, tail = 600, 2 * TAIL
    out, inp = res.data, m.data
    assert abs(_yaw(out[:, -tail - 1], _root(m)) - _yaw(inp[:, stop - 1], _root(m))) > 0.5
    _assert_placed(out[:, -tail:], inp[:, stop:], out[:, -tail - 1], inp[:, stop - 1], m)


def test_loop_leaves_the_ends_out_and_says_so() -> None:
    m = _defective()
    res = retime(m, factor=2.0, loop=True)
    assert res.data.shape[1] == 2 * m.n_frames
    assert "left out of the loop" in res.report.notes[0]
    assert res.report.notes[0].endswith(f"the loop is of frames 1…{m.n_frames - TAIL - 1}")
    s, pose = to_pose_signals(res.data, m.channels, fps=FPS)
    circle = np.concatenate([s, s[:, :1]], axis=1)            # played as a circle
    assert step_scores(circle, pose).max() < 5                 # no bind pose, no jump


def test_factor_one_is_the_input_and_a_plan_gives_the_same_answer() -> None:
    m = _defective()
    assert np.array_equal(retime(m, factor=1.0).data, m.data)
    plan = prepare_retime(m)
    assert plan.ends is not None and plan.inner is not None
    for factor, loop in ((2.0, False), (0.5, True)):
        a = retime(m, factor=factor, loop=loop, plan=plan).data
        b = retime(m, factor=factor, loop=loop).data
        assert np.array_equal(a, b)


def test_ends_that_leave_no_retime_fall_back_to_the_whole_clip() -> None:
    # 441 frames; x0.25 → 110, the ends take 1 + 10: 99 for 400 is < 0.25
    m = _defective(400)
    res = retime(m, factor=0.25)
    assert res.data.shape[1] == round(0.25 * m.n_frames)
    note = res.report.notes[0]
    assert note.startswith("frame 0 is a bind pose outlier")
    assert "not kept, 110 output frames would leave 99 for the 400 frames between them" in note
    assert note.endswith("the whole clip is retimed")
    # a loop leaves the ends out: all its frames are the motion's (x8 of 441: 3528 for 400)
    res = retime(m, factor=8.0, loop=True)
    note = res.report.notes[0]
    assert "not left out, 3528 output frames would leave 3528 for the 400 frames" in note
    assert note.endswith("the whole clip is looped")


@pytest.mark.parametrize("name, first, tail", [
    ("cmu_12_01_walk", 1, 0), ("cmu_08_01_walk_cgspeed_dme", 1, 0),
    ("pfnn_LocomotionFlat04_000_jog", 0, 96)])
def test_corpus_defects_are_found_and_kept(name: str, first: int, tail: int) -> None:
    m = read_corpus_motion(name)
    e = _ends(m)
    assert e is not None and (e.first, e.n_frames - e.stop) == (first, tail)
    res = retime(m, factor=2.0)
    n_out = 2 * m.n_frames
    assert res.data.shape[1] == n_out
    assert np.array_equal(res.data[:, :first], m.data[:, :first])
    tail_out = n_out - res.ends.stop
    if tail:  # held about twice as long (within a cycle), placed where the retimed jog ends
        assert abs(tail_out - 2 * tail) <= 0.5 * m.fps
        _assert_placed(res.data[:, n_out - tail_out :], m.data[:, m.n_frames - tail :],
                       res.data[:, n_out - tail_out - 1], m.data[:, m.n_frames - tail - 1], m)
    out = _ends(res.motion)
    assert out is not None and (out.first, out.n_frames - out.stop) == (first, tail_out)


def test_corpus_clips_without_defects_have_no_end_segments(corpus_dir) -> None:
    from tests.conftest import corpus_manifest
    defective = {"cmu_12_01_walk.bvh", "cmu_08_01_walk_cgspeed_dme.bvh", "cmu_01_01_hops.bvh",
                 "pfnn_LocomotionFlat04_000_jog.bvh"}
    found = set()
    for row in corpus_manifest():
        m = read_corpus_motion(row["local_file"])
        if _ends(m) is not None:
            found.add(row["local_file"])
    assert found == defective
