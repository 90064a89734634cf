"""The fallback to the whole clip (end segments that would leave the motion a
factor outside FACTOR_RANGE) keeps its plan in the motion's plan: made on the
first such retime, reused by the next, and the same answer as without a plan."""

from __future__ import annotations

import numpy as np

from motioncore import prepare_retime, retime
from tests.motioncore.test_clip_ends import _defective


def test_the_whole_clips_plan_is_made_once_and_gives_the_answer_without_a_plan() -> None:
    m = _defective(400)  # 441 frames: x0.25 leaves 99 for the 400 between the ends
    plan = prepare_retime(m)
    assert plan.ends is not None and plan.full and plan.whole == {}
    first = retime(m, factor=0.25, plan=plan)
    whole = plan.whole["plan"]
    assert whole.ends is None and whole.full and whole.raw is plan.raw
    for factor, loop in ((0.25, False), (8.0, True)):
        with_plan = retime(m, factor=factor, loop=loop, plan=plan)
        without = retime(m, factor=factor, loop=loop)
        assert np.array_equal(with_plan.data, without.data)
        assert with_plan.report.to_dict() == without.report.to_dict()
        assert plan.whole["plan"] is whole
    assert np.array_equal(first.data, retime(m, factor=0.25).data)
    # A factor the ends leave in range never makes it.
    other = prepare_retime(m)
    retime(m, factor=2.0, plan=other)
    assert other.whole == {}
