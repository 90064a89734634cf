"""A loop keeps its travel through the feet stage (issue 12: "Loop mode keeps the
root's per-cycle travel"; README: "a loop keeps the input's per-cycle travel").

The feet stage corrects the root where a foot is planted and gives what it took
back where nothing is planted. Given back in world axes, the corrections of a
loop that turns cancel in the sum: PFNN NewCaptures10 looped to 5.78 s turns
357° a pass, and its feet stage took 12% of its speed (yardstick speed 0.86).
Given back in the root's heading frame, the loop's travel per pass in that frame
is the uncorrected loop's."""

from __future__ import annotations

import importlib
import re

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d

from motioncore import retime
from motioncore.pose_quality import pose_clip, pose_figures
from motioncore.pose_signals import _yaw_quat, quat_from_euler
from tests.conftest import read_corpus_motion

fc = importlib.import_module("motioncore.foot_contact")
rt = importlib.import_module("motioncore.retime")  # the module, not the function


def _circle_steps(n: int, turns: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """World steps (x, z) [shape=(n, 2)] of a root walking forward at ``speed``
    per frame while it turns ``turns`` full circles over the n circular steps, and
    its rotation, quaternions (x, y, z, w) [shape=(4, n)]."""
    h = 2 * np.pi * turns * np.arange(n) / n
    mid = h + np.pi * turns / n
    steps = speed * np.stack([np.sin(mid), np.cos(mid)], axis=1)  # forward is (sin h, cos h)
    return steps, _yaw_quat(h)


@pytest.mark.parametrize("turns", [0.0, 0.3, 1.0])
def test_a_slow_down_along_the_heading_is_all_given_back(turns: float) -> None:
    """Every planted step asks the root 10% slower along its heading, and some
    steps are free: on a straight loop, a part-circle and a full circle alike,
    what the planted steps took is given back on the free ones, so the loop's
    forward travel per pass, in its heading frame, is the uncorrected loop's."""
    n = 240
    steps, rotation = _circle_steps(n, turns, 1.5)
    free = (np.arange(n) % 40) >= 30  # a quarter of the steps: nothing planted
    total = np.where(free, 0.0, 2.0)
    delta = np.where(free[:, None], 0.0, -0.1 * steps)
    whole = fc._loop_correction(delta, total, rotation, 60.0)
    assert whole.shape == (n + 1, 2) and np.all(whole[0] == 0.0)
    c = whole[:n]  # the file's frames; the last row is the next pass's first frame's
    corrected = steps[:-1] + np.diff(c, axis=0)  # the n − 1 steps in the file
    h = 2 * np.pi * turns * (np.arange(n - 1) + 0.5) / n
    forward = (np.sin(h) * corrected[:, 0] + np.cos(h) * corrected[:, 1]).sum()
    sideways = (np.cos(h) * corrected[:, 0] - np.sin(h) * corrected[:, 1]).sum()
    # the uncorrected loop's 1.5 a step (the seam's step, a free one, carries 0.45 more)
    assert forward == pytest.approx(1.5 * (n - 1), rel=2e-3)
    assert abs(sideways) <= 2e-3 * 1.5 * n
    # free steps take it back: 0.1 · 1.5 · 3 planted per free step, along the heading
    step_len = np.hypot(*corrected.T)
    assert step_len[free[:-1]].mean() == pytest.approx(1.5 * (1 + 0.1 * 3), rel=1e-2)
    assert step_len[~free[:-1]].mean() == pytest.approx(1.5 * 0.9, rel=1e-2)


def _heading_frame_travel(motion, data: np.ndarray, smooth_s: float) -> np.ndarray:
    """The root's travel over the loop's n − 1 steps in the file [shape=(2,)]
    (sideways, forward), in its heading (the ROOT's twist about +Y, as
    motioncore.pose_signals reads it), smoothed over ``smooth_s`` on the circle
    (0: as it is)."""
    root = motion.skeleton.joints[motion.skeleton.roots[0]]
    rows = [motion.channel_index(f"{root.name}.{c}") for c in root.channels if c.endswith("rotation")]
    order = "".join(c[0] for c in root.channels if c.endswith("rotation"))
    q = quat_from_euler(order, data[rows])
    h = np.unwrap(2 * np.arctan2(q[1], q[3]))
    n = h.size
    mid = np.concatenate([0.5 * (h[:-1] + h[1:]), h[-1:] + 0.5 * (h[-1:] - h[-2:-1])])
    if smooth_s > 0:
        ramp = (mid[-1] - mid[0] + (mid[-1] - mid[-2])) * np.arange(n) / n
        mid = uniform_filter1d(mid - ramp, int(round(smooth_s * motion.fps)), mode="wrap") + ramp
    mid = mid[:-1]
    dx = np.diff(data[motion.channel_index(f"{root.name}.Xposition")])
    dz = np.diff(data[motion.channel_index(f"{root.name}.Zposition")])
    return np.array([(np.cos(mid) * dx - np.sin(mid) * dz).sum(),
                     (np.sin(mid) * dx + np.cos(mid) * dz).sum()])


def test_the_newcaptures10_loop_keeps_its_travel_through_the_feet_stage(
        corpus_dir, monkeypatch) -> None:
    """NC10 looped to 5.78 s. At 954b9da it was 6 cycles of source cycles 10–12,
    turning 357° a pass, and the feet stage (world give-back) took −12.08% of its
    speed and 12% of its heading-frame travel (yardstick speed 0.860). Since
    h-loop10 it is 4 cycles of source cycles 2–5 (5 whole loop cycles), and the
    world give-back leaves its travel 8 units sideways of the uncorrected loop's
    (13% of it, in the root's own heading)."""
    motion = read_corpus_motion("pfnn_NewCaptures10_000_walk")
    seen = {}
    plant = rt.plant_feet

    def spy(m, data, **kw):
        seen["before"] = np.array(data, copy=True)
        return plant(m, data, **kw)

    monkeypatch.setattr(rt, "plant_feet", spy)
    result = retime(motion, duration_s=5.78, loop=True)
    before, after = seen["before"], result.data
    note = next(n for n in result.report.notes if n.startswith("feet planted"))
    assert "given back where nothing is planted, in the root's heading frame" in note
    change = float(re.search(r"root speed changed by ([-+0-9.]+)%", note).group(1))
    # +3.70 (the path is a little longer: what the planted steps took sideways comes
    # back sideways on the free steps); 954b9da's world give-back: −12.08
    assert abs(change) <= 5.0, note
    # per pass, in the heading frame smoothed over 1 s (the yardstick's turning
    # window): the uncorrected loop's travel (to 1e-4)
    want, got = (_heading_frame_travel(motion, d, 1.0) for d in (before, after))
    assert np.hypot(*(got - want)) <= 0.01 * np.hypot(*want)
    # ... and in the root's own swaying heading (root_motion.per_cycle's), within 3%
    # (0.3%; the world give-back: 13%, and 20% at 954b9da)
    want, got = (_heading_frame_travel(motion, d, 0.0) for d in (before, after))
    assert np.hypot(*(got - want)) <= 0.03 * np.hypot(*want)
    # the yardstick's speed through the feet stage, and the feet still planted
    x = pose_clip(motion)
    factor = after.shape[1] / motion.n_frames
    fig_before = pose_figures(x, pose_clip(motion, before), factor, loop=True)
    fig = pose_figures(x, pose_clip(motion, after), factor, loop=True)
    assert abs(fig["root_speed_ratio"] / fig_before["root_speed_ratio"] - 1.0) <= 0.05
    assert fig["foot_slide_ratio"] <= 1.0  # 0.891
    assert fig["seam_ratio"] <= 1.1


@pytest.mark.parametrize("clip, duration_s", [("pfnn_NewCaptures10_000_walk", 2.82),
                                              ("pfnn_LocomotionFlat04_000_jog", 5.0)])
def test_a_turning_loops_reported_velocity_is_its_output_pass(corpus_dir, clip: str,
                                                               duration_s: float) -> None:
    """Given back in the heading frame, a turning loop's pass moves by a few units
    in world axes (Flat04 5 s: 9.8 of 91): ``root_velocity_per_s`` says where the
    output's next pass starts, not where the uncorrected loop's would (before, the
    report read the loop before the feet stage: Flat04 X −1.85 per pass where its
    frames go +3.2)."""
    motion = read_corpus_motion(clip)
    result = retime(motion, duration_s=duration_s, loop=True)
    names = list(motion.channels)
    n = result.data.shape[1]
    for channel, velocity in result.report.root_velocity_per_s.items():
        row = result.data[names.index(channel)]
        per_pass = velocity * n / motion.fps
        # the frames' own travel, first to last, over n − 1 of the pass's n steps
        frames = (row[-1] - row[0]) * n / (n - 1)
        assert per_pass == pytest.approx(frames, abs=0.03 * 30.0), channel
