"""A paced loop moves as the clip's gait does (issue 12). PFNN Flat09 (stand →
jog → run → stand → walk) looped ×2 plays frames 157–341, the jog's first two
strides: its root at 0.70 of the mean speed over the blocks the gait rule keeps
(:func:`_gait_blocks`, the frames a loop may play), 0.64 of the labelled jog's.

Its stretch is not chosen by the rate error: the stretches' pace is read
against the whole clip's median frame step and cadence, stands and walk
included, and only this, the slowest jog stretch, is nearest it. Reading the
pace and the rates against the gait (h-loop15) played 265–567 at 0.92 of the
gait's speed, but its loop pace read against the whole clip went 1.22 → 1.45
(bar 0.8–1.25) and was not kept: this test marks the gap."""
from __future__ import annotations

import importlib

import numpy as np
import pytest

from motioncore import prepare_retime, retime
from tests.conftest import read_corpus_motion

rt = importlib.import_module("motioncore.retime")  # the module, not the function
FLAT09 = "pfnn_LocomotionFlat09_000_jog_run_walk"


def _gait_speed(plan, n_out: int) -> float:
    """The root's mean speed (the plan's root rates) over the frames of the
    blocks the gait rule keeps, for the paced loop of ``n_out`` frames."""
    an = plan.analysis
    d = rt._decide(an, method="auto", loop=True, n_out=n_out)
    assert d.plan is not None and d.plan.positions.size >= 2, d.path  # a paced loop of blocks
    rows = rt._rotation_rows(an.sig)
    step = np.sqrt(np.square(np.diff(an.sig.x[rows], axis=1)).sum(axis=0))
    first = max(1, -(-(d.plan.offset + d.plan.block_length // 2) // d.plan.block_length))
    gait = rt._gait_blocks(d.plan, an, step, first)
    n = an.sig.x.shape[1]
    starts = np.round(rt._block_times(d.plan, n, np.arange(gait.size + 1, dtype=np.float64)))
    kept = np.zeros(n, dtype=bool)
    for b in np.flatnonzero(gait):
        kept[int(starts[b]):int(starts[b + 1]) + 1] = True
    assert not gait[1] and kept.sum() < n  # the stand is left out: the reference is the gait's
    return float(an.compression().rates[0][kept].mean())


@pytest.mark.xfail(strict=True, reason="h-loop15: the loop plays the jog's slowest strides, "
                                       "0.70 of its gait's speed (the fix measured was not kept)")
def test_the_flat09_loop_moves_at_its_gaits_speed(corpus_dir) -> None:
    motion = read_corpus_motion(FLAT09)
    plan = prepare_retime(motion)
    result = retime(motion, loop=True, factor=2.0, plan=plan)
    a, b = result.report.loop_source_frames
    played = float(plan.analysis.compression().rates[0][a:b + 1].mean())
    ratio = played / _gait_speed(plan, result.data.shape[1])
    assert 0.8 <= ratio <= 1.2, (a, b, ratio)
