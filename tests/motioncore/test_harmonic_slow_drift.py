"""The fundamental ridge under a slow drift (issue 12, PFNN captures): rows
whose posture or turning wanders over many cycles must not pull the ridge
to the band's long-period edge when their slow part is removed first."""

from __future__ import annotations

import numpy as np

from motioncore import decompose_harmonics, synthesize

FPS = 60.0
PERIOD = 60.0


def _drifting_rows(n: int = 1800) -> np.ndarray:
    """Eight rows: a weak oscillation of PERIOD frames (and its second
    harmonic) under a random walk ten times its size, smoothed over 2 s."""
    rng = np.random.default_rng(0)
    t = np.arange(n)
    rows = []
    for i in range(8):
        slow = np.convolve(np.cumsum(rng.standard_normal(n)), np.ones(120) / 120, "same")
        rows.append(0.3 * np.cos(i) * np.sin(2 * np.pi * t / PERIOD) + 3 * slow / slow.std()
                    + 0.2 * np.sin(4 * np.pi * t / PERIOD + i))
    return np.array(rows)


def test_the_ridge_follows_the_cycle_under_a_slow_drift():
    x = _drifting_rows()
    errors = {}
    for slow_removed in (False, True):
        d = decompose_harmonics(x, fps=FPS, groups="all", fundamental_hz=FPS / PERIOD, unwrap=False,
                                slow_removed=slow_removed)
        errors[slow_removed] = np.percentile(np.abs(FPS / d.fundamental_hz[0] / PERIOD - 1), 90)
    assert errors[True] < 0.03
    assert errors[True] < 0.5 * errors[False]


def test_slow_removed_leaves_a_clean_cycle_alone():
    t = np.arange(900)
    x = np.stack([np.sin(2 * np.pi * t / PERIOD), 0.5 * np.cos(2 * np.pi * t / PERIOD + 0.3)])
    plain = decompose_harmonics(x, fps=FPS, groups="all", unwrap=False)
    removed = decompose_harmonics(x, fps=FPS, groups="all", unwrap=False, slow_removed=True)
    assert np.abs(removed.fundamental_hz[0] / plain.fundamental_hz[0] - 1).max() < 0.005
    # synthesis stays exact either way (the residual is defined by it)
    assert np.abs(synthesize(removed) - x).max() < 1e-9
