"""What a loop reads, made cheap or made by prepare_retime (issue 14): the seam
costs summed from each frame pair once, the closure test's legs, and the
stride marks of a walker built with the plan."""

from __future__ import annotations

import importlib
from types import SimpleNamespace
from unittest import mock

import numpy as np
import pytest

import motioncore as mc
from motioncore.pace import _window_sums, seam_costs, seam_features

from tests.conftest import read_corpus_motion

rt = importlib.import_module("motioncore.retime")


def _seam_costs_apart(f: np.ndarray, starts: np.ndarray, lag: int, w: int) -> np.ndarray:
    """The definition: each window's differences formed on their own."""
    out = np.full(starts.shape, np.nan)
    for i, a in enumerate(starts):
        if a - w >= 0 and a + lag + w < f.shape[1]:
            d = f[:, a + lag - w : a + lag + w + 1] - f[:, a - w : a + w + 1]
            out[i] = float((d * d).sum()) / (f.shape[0] * (2 * w + 1))
    return out


@pytest.mark.parametrize("fps", [30.0, 120.0, 960.0])
def test_seam_costs_are_the_mean_squared_window_distances(fps: float) -> None:
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=(7, 400)), axis=1)
    f = seam_features(x)
    w = max(2, int(round(0.1 * fps)))
    starts = np.array([0, w - 1, w, 40, 41, 97, 250, 399 - 33 - w, 399 - 33 - w + 1, 380])
    got = seam_costs(x, starts, 33, fps, features=f)
    want = _seam_costs_apart(f, starts, 33, w)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.isnan(got[0]) and not np.isnan(got[2])  # a window that does not fit is NaN
    np.testing.assert_allclose(got[~np.isnan(got)], want[~np.isnan(want)], rtol=1e-12)


def test_a_start_costs_the_same_whatever_starts_come_with_it() -> None:
    x = np.cumsum(np.random.default_rng(4).normal(size=(5, 300)), axis=1)
    alone = seam_costs(x, np.array([120]), 40, 60.0)
    among = seam_costs(x, np.arange(10, 250), 40, 60.0)
    assert alone[0] == among[110]  # bit for bit: each window is summed by the same tree


def test_equal_windows_give_equal_sums() -> None:
    v = np.tile(np.random.default_rng(5).random(17), 6)
    sums = _window_sums(v, 13)
    assert np.array_equal(sums[:-17], sums[17:])
    np.testing.assert_allclose(sums, [v[i : i + 13].sum() for i in range(v.size - 12)], rtol=1e-14)


def test_the_closure_test_reads_the_thighs_not_the_pelvis() -> None:
    joints = ("Hips", "LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightHip", "Spine",
              "LeftArm", "LeftHand")
    channels = tuple(f"{j}.Zrotation" for j in joints)
    legs = rt._leg_joints(SimpleNamespace(channels=channels, root=SimpleNamespace(joint="Hips")))
    assert legs == {"LeftUpLeg", "LeftLeg", "LeftFoot"}  # LHipJoint, RightHip: hip bones above UpLeg
    # A pelvis under a static root (Bandai's joint_Root > Hips) is no thigh either.
    under = ("joint_Root",) + joints
    legs = rt._leg_joints(SimpleNamespace(channels=tuple(f"{j}.Zrotation" for j in under),
                                          root=SimpleNamespace(joint="joint_Root")))
    assert "Hips" not in legs and "LeftUpLeg" in legs
    # Where no joint is named a thigh, *Hip is the thigh (LeftHip > LeftKnee > LeftAnkle).
    plain = ("Hips", "LeftHip", "LeftKnee", "LeftAnkle", "RightHip", "Chest")
    legs = rt._leg_joints(SimpleNamespace(channels=tuple(f"{j}.Zrotation" for j in plain),
                                          root=SimpleNamespace(joint="Hips")))
    assert legs == {"LeftHip", "LeftKnee", "LeftAnkle", "RightHip"}


def _count_marks(monkeypatch: pytest.MonkeyPatch) -> mock.Mock:
    """``retime._detect_marks`` counted (its calls: ``.call_count``)."""
    spy = mock.Mock(wraps=rt._detect_marks)
    monkeypatch.setattr(rt, "_detect_marks", spy)
    return spy


def test_prepare_retime_makes_a_walkers_stride_marks(monkeypatch: pytest.MonkeyPatch) -> None:
    motion = read_corpus_motion("pfnn_NewCaptures10_000_walk")
    calls = _count_marks(monkeypatch)
    plan = mc.prepare_retime(motion)
    assert calls.call_count == 1
    looped = mc.retime(motion, duration_s=1.0, loop=True, plan=plan, measure=False)
    mc.retime(motion, duration_s=3.7, loop=True, plan=plan, measure=False)
    assert calls.call_count == 1  # the requests read the plan's
    cold = mc.retime(motion, duration_s=1.0, loop=True, measure=False)
    assert np.array_equal(looped.data, cold.data) and looped.report == cold.report


def test_a_cyclic_clips_plan_and_a_cold_retime_make_no_marks(monkeypatch: pytest.MonkeyPatch) -> None:
    motion = read_corpus_motion("cmu_12_01_walk")
    calls = _count_marks(monkeypatch)
    mc.prepare_retime(motion)
    mc.retime(read_corpus_motion("xia_angry_13_000_run"), factor=2.0, measure=False)
    assert calls.call_count == 0
