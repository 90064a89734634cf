"""method="harmonic" in the warm plan (issue 14): its harmonic analysis is
made once per plan and reused, and the answer is bit for bit the one made
without a plan."""

from __future__ import annotations

import numpy as np
import pytest

import motioncore.harmonics as harmonics
from motioncore import prepare_retime, retime, retime_harmonic
from motioncore.harmonic_retime import retime_on_clock
from tests.motioncore.test_retime_properties import _walker


@pytest.fixture(scope="module")
def walker():
    return _walker(244, 46.0, 20.0, 0.0, 7)


def _counted(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    calls: list[int] = []
    real = harmonics.decompose_harmonics

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(harmonics, "decompose_harmonics", counting)
    return calls


@pytest.mark.parametrize("factor, loop", [(2.0, False), (0.6, False), (1.7, True), (3.3, True)])
def test_a_harmonic_retime_with_the_plan_is_the_one_without_it(walker, factor: float, loop: bool) -> None:
    plan = prepare_retime(walker, method="harmonic")
    retime(walker, factor=1.3, method="harmonic", plan=plan)  # the plan now holds the analysis
    warm = retime(walker, factor=factor, method="harmonic", loop=loop, plan=plan)
    cold = retime(walker, factor=factor, method="harmonic", loop=loop)
    assert np.array_equal(warm.data, cold.data)
    assert warm.report.notes == cold.report.notes
    assert warm.report.to_dict() == cold.report.to_dict()


def test_the_plan_decomposes_the_clip_once_for_every_length(walker, monkeypatch) -> None:
    calls = _counted(monkeypatch)
    plan = prepare_retime(walker, method="harmonic")
    for factor, loop in ((2.0, False), (0.5, False), (1.5, True), (3.0, True)):
        retime(walker, factor=factor, method="harmonic", loop=loop, plan=plan)
    assert len(calls) == 1
    retime(walker, factor=2.0, method="harmonic")  # no plan: analysed again
    assert len(calls) == 2


def test_the_kept_analysis_is_counted_in_the_plans_arrays(walker) -> None:
    from service.analysis_cache import plan_nbytes

    plan = prepare_retime(walker, method="harmonic")
    before = plan_nbytes(plan)
    retime(walker, factor=2.0, method="harmonic", plan=plan)
    # the phase (one float64 per frame) at least
    assert plan_nbytes(plan) >= before + 8 * walker.n_frames


def test_retime_harmonic_is_its_clock_then_the_synthesis() -> None:
    t = np.arange(300, dtype=np.float64)
    x = np.stack([np.sin(2 * np.pi * t / 37.0) + 0.01 * t, 0.5 * np.cos(2 * np.pi * t / 37.0 + 0.3)])
    clock = harmonics.harmonic_clock(x, fps=30.0, period_frames=37.0)
    for n_out, loop in ((610, False), (140, False), (450, True)):
        direct = retime_harmonic(x, fps=30.0, n_frames_out=n_out, period_frames=37.0, loop=loop)
        assert np.array_equal(retime_on_clock(x, clock, n_out, loop=loop)[0], direct)
