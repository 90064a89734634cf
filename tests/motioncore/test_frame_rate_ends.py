"""A frame-rate change keeps a clip's end segments apart, as the retime does
(motioncore.frame_rate with motioncore.clip_ends): a bind pose frame 0 stays
its one frame, a pose held after a jump is held by nearest frame for its share
of the output, and the motion between is resampled on its own, so no output
frame stands between the motion and a segment. A clip without end segments is
resampled exactly as before."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import Motion, prepare_retime, retime
from motioncore.clip_ends import ClipEnds
from motioncore.errors import ParameterError
from motioncore.frame_rate import apply_frame_rate, plan_frame_rate, resample_frame_rate
from tests.conftest import read_corpus_motion
from tests.motioncore.test_clip_ends import FPS, TAIL, _defective, _walker


def _columns_of(out: np.ndarray, source: np.ndarray) -> np.ndarray:
    """For each column of ``out``, whether it is bit for bit a column of ``source``."""
    return np.array([any(np.array_equal(col, s) for s in source.T) for col in out.T])


def _nearest(frame: np.ndarray, source: np.ndarray) -> float:
    """The rotation rows' distance (degrees, RMS) from ``frame`` to the nearest column of ``source``."""
    d = source[3:] - frame[3:, None]
    return float(np.sqrt((d * d).mean(axis=0)).min())


@pytest.mark.parametrize("fps", [50.0, 70.0, 24.0])
def test_a_held_tail_is_held_and_a_bind_pose_stays_one_frame(fps: float) -> None:
    m = _defective()  # frame 0 a bind pose, frames 1..600 the walk, then TAIL held frames
    plan = plan_frame_rate(m, fps=fps)
    assert plan.ends is not None and (plan.ends.first, plan.ends.stop) == (1, m.n_frames - TAIL)
    out = apply_frame_rate(m, plan).data
    assert out.shape[1] == plan.n_frames_out == round(m.n_frames * fps / FPS)
    head, inner, tail = plan.end_lengths()
    assert (head, tail) == (1, round(plan.n_frames_out / m.n_frames * TAIL))
    motion, held = m.data[:, 1 : m.n_frames - TAIL], m.data[:, m.n_frames - TAIL :]
    # The bind pose is output frame 0 and only it; the held tail is the input's own frames.
    assert np.array_equal(out[:, 0], m.data[:, 0])
    assert not _columns_of(out[:, 1:], m.data[:, :1]).any()
    assert _columns_of(out[:, -tail:], held).all()
    # No in-between pose: every frame of the motion's part is near a pose of the motion
    # (within a step of the walk, ~6 degrees here), none near halfway to a segment.
    step = float(np.sqrt((np.diff(motion[3:], axis=1) ** 2).mean(axis=0)).max())
    assert max(_nearest(out[:, k], motion) for k in range(1, 1 + inner)) <= step


@pytest.mark.parametrize("fps", [70.0, 75.0])
def test_resampled_whole_an_output_instant_inside_a_jump_is_a_pose_the_input_never_had(fps: float) -> None:
    # 60 -> 70 or 75 fps: output instants at 0.86 / 0.8 and 600.86 / 600.8 input frames,
    # inside both jumps. Apart, no output frame is more than a step of the walk from an input pose.
    m = _defective()
    step = float(np.sqrt((np.diff(m.data[3:, 1:-TAIL], axis=1) ** 2).mean(axis=0)).max())
    for ends, worst in (("find", lambda d: d <= step), (None, lambda d: d > 3 * step)):
        out = resample_frame_rate(m, fps=fps, ends=ends).data
        assert worst(max(_nearest(out[:, k], m.data) for k in range(out.shape[1]))), ends


def test_raising_the_rate_keeps_the_outlier_one_frame_and_the_motion_from_its_first_frame() -> None:
    m = _defective()
    out = resample_frame_rate(m, fps=4 * FPS).data
    assert np.array_equal(out[:, 0], m.data[:, 0])
    assert np.array_equal(out[:, 1], m.data[:, 1])  # the motion starts at its own first frame
    assert np.array_equal(out[:, 5], m.data[:, 2])  # ... and is sampled at its own instants
    assert not _columns_of(out[:, 1:], m.data[:, :1]).any()
    # Whole, the bind pose takes 4 frames' time: 3 output frames blend it into the walk.
    whole = resample_frame_rate(m, fps=4 * FPS, ends=None).data
    assert np.array_equal(whole[:, 0], m.data[:, 0]) and not np.array_equal(whole[:, 1], m.data[:, 1])


def test_a_clip_without_end_segments_is_resampled_as_before() -> None:
    x, names = _walker()
    m = Motion.from_fps(x, names, fps=FPS)
    for fps in (24.0, 50.0, 90.0):
        plan = plan_frame_rate(m, fps=fps)
        assert plan.ends is None and plan.end_lengths() is None
        assert np.array_equal(resample_frame_rate(m, fps=fps).data,
                              resample_frame_rate(m, fps=fps, ends=None).data)
        assert "end segments" not in plan.to_dict()["method"]


def test_the_report_names_the_segments_and_their_output_frames() -> None:
    words = plan_frame_rate(_defective(), fps=50.0).to_dict()["method"]
    assert words.startswith("rotations: cubic Hermite on the rotation group per joint")
    assert "over the motion between its end segments (frames 1…600: " in words
    assert "frame 0 is a bind pose outlier" in words and "kept as the first frame" in words
    assert "frames 601…640 are a held pose after a jump" in words
    assert "held for the last 33 frames (nearest input frame)" in words


def test_a_retimes_kept_ends_are_where_it_put_them_and_stay_apart() -> None:
    m = _defective()
    res = retime(m, factor=2.0)
    ends = res.ends
    assert isinstance(ends, ClipEnds)
    n_out = res.data.shape[1]
    # held about twice as long: the motion hands over to the input's last frames within a cycle
    kept_tail = n_out - ends.stop
    assert (ends.n_frames, ends.first) == (n_out, 1) and abs(kept_tail - 2 * TAIL) <= 60
    assert (ends.head, ends.tail) == ("outlier", "held")
    plan = plan_frame_rate(res.motion, fps=50.0, ends=ends)
    head, inner, tail = plan.end_lengths()
    out = apply_frame_rate(res.motion, plan).data
    assert head == 1 and np.array_equal(out[:, 0], res.data[:, 0])
    assert tail == round(out.shape[1] / n_out * kept_tail)
    assert _columns_of(out[:, -tail:], res.data[:, ends.stop:]).all()
    # A loop leaves the ends out (none in its output); factor 1 did not look, unless a plan did.
    assert retime(m, factor=2.0, loop=True).ends is None
    assert retime(m, factor=1.0).ends == "find"
    assert retime(m, factor=1.0, plan=prepare_retime(m)).ends == prepare_retime(m).ends
    x, names = _walker()
    assert retime(Motion.from_fps(x, names, fps=FPS), factor=2.0).ends is None


def test_ends_or_a_plan_of_another_motion_are_refused_naming_them() -> None:
    m = _defective()
    with pytest.raises(ParameterError) as err:
        apply_frame_rate(m.with_data(m.data[:, 1:]), plan_frame_rate(m, fps=50.0))
    assert err.value.parameter == "plan"
    other = ClipEnds(n_frames=m.n_frames + 1, first=1, stop=m.n_frames, head="outlier")
    for bad in (other, "everywhere", 3):
        with pytest.raises(ParameterError) as err:
            plan_frame_rate(m, fps=50.0, ends=bad)
        assert err.value.parameter == "ends"


@pytest.mark.parametrize("name, fps", [("pfnn_LocomotionFlat04_000_jog", 50.0),
                                       ("cmu_08_01_walk_cgspeed_dme", 50.0)])
def test_corpus_jumps_stay_one_jump(name: str, fps: float) -> None:
    m = read_corpus_motion(name)
    plan = plan_frame_rate(m, fps=fps)
    assert plan.ends is not None
    out = apply_frame_rate(m, plan).data
    head, inner, tail = plan.end_lengths()
    # Every frame of a segment's part is one of its input frames, bit for bit.
    assert _columns_of(out[:, :head], m.data[:, : plan.ends.first]).all()
    assert _columns_of(out[:, head + inner :], m.data[:, plan.ends.stop :]).all()
    # The motion's last (first) output frame is within a step of its own last (first) frame.
    motion = m.data[:, plan.ends.first : plan.ends.stop]
    step = float(np.sqrt((np.diff(motion[3:], axis=1) ** 2).mean(axis=0)).max())
    assert _nearest(out[:, head + inner - 1], motion[:, -3:]) <= step
    assert _nearest(out[:, head], motion[:, :3]) <= step
