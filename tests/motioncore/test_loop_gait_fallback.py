"""A paced loop too short for two blocks repeats a cycle that comes back to its start.

``retime._gait_cycle`` cuts that cycle from the loop's stretch of the gait,
of the lengths whose end comes back to their start (``_unclosed_cycle``).
Where none does, its fallback (the stretch's first frame, its mean cycle)
went unchecked: the loop repeated frames whose end is 3.6 times as far
(squared) from their start as two of its poses are apart, and the note said
they were the lengths' best-meeting ones. Now the fallback is the
best-meeting cycle, said as one that does not come back, and the short
clip's closure test (``_short_closure``, the one every cycle cut from a short
clip passes) judges it: here it finds the clip's cycle that does come back,
and the loop length check names it.

Synthetic, no corpus: a walker whose stride shortens from 160 to 50 frames
(a paced loop: whole-clip confidence 0.26) with a slow random wander of the
thighs' twist and pitch (40°), so no cycle of the gait's lengths closes.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from motioncore import Motion, prepare_retime
from motioncore.errors import ParameterError
from motioncore.retime import check_loop_length
from tests.motioncore.synthetic import walker

rt = importlib.import_module("motioncore.retime")  # the module, not the function
N = 1400
N_OUT = 72  # 0.6 s: one block


def wandering_walker() -> Motion:
    base = walker(N, 100.0, seed=0)
    phase = 2 * np.pi * np.cumsum(1.0 / np.linspace(160.0, 50.0, N))
    swing = 30 * np.sin(phase) + 6 * np.sin(2 * phase + 0.7) + 2 * np.sin(3 * phase + 1.9)
    d = np.array(base.data, copy=True)
    d[1] = 45 + 1.5 * np.cos(2 * phase)
    d[3], d[4], d[5] = 3 * np.sin(phase + 0.3), 2 * np.sin(2 * phase + 0.4), 5 * np.sin(phase)
    d[6], d[9] = 4 * np.sin(2 * phase), -4 * np.sin(2 * phase)
    d[7], d[10] = swing, -swing
    d[8], d[11] = 3 * np.sin(phase + 1.1), -3 * np.sin(phase + 1.1)
    wander = gaussian_filter1d(np.random.default_rng(3).standard_normal((4, N)), 40.0, axis=1)
    d[[6, 8, 9, 11]] += 40.0 * wander / wander.std(axis=1, keepdims=True)
    return Motion(d, base.channels, base.frame_time, skeleton=base.skeleton)


@pytest.fixture(scope="module")
def wanderer():
    motion = wandering_walker()
    return motion, prepare_retime(motion)


def test_the_fallback_goes_through_the_closure_test(wanderer, monkeypatch) -> None:
    motion, plan = wanderer
    seen = []
    gait_cycle = rt._gait_cycle
    monkeypatch.setattr(rt, "_gait_cycle", lambda *a: seen.append(gait_cycle(*a)) or seen[-1])
    d = rt._decide(plan.analysis, method="auto", loop=True, n_out=N_OUT)
    assert len(seen) == 1 and seen[0][0] is None  # the fallback: no cycle of the gait's lengths closed
    start, length = seen[0][1]
    assert rt._unclosed_cycle(plan.analysis, start, length, window=True) is not None
    assert "none comes back to its start" in d.notes[0]
    # What the loop repeats comes back to its start (before: frames 409…490, closure 3.62).
    assert d.path == "tile" and (d.loop_start, d.seam_period) != (start, length)
    w = max(2, int(round(rt._CLOSURE_WINDOW_S * motion.fps)))
    assert rt.cycle_closure(plan.analysis.closure_features, d.loop_start, d.seam_period,
                            window=w) <= rt.CYCLE_CLOSURE
    assert f"the {length}-frame cycle whose end meets its start best does not come back to it" in d.notes[1]
    # That cycle is far longer than the loop: the length check refuses it, naming it.
    with pytest.raises(ParameterError) as err:
        check_loop_length(motion, n_out=N_OUT, plan=plan)
    assert f"its cycle is {d.seam_period:.1f} frames" in str(err.value)
