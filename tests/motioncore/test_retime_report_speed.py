"""The retime report's cheaper paths give the figures of the plain ones.

The report runs on every retime (every POST /v1/retime), so its pieces were
rewritten for speed: YIN's per-channel search as one vectorised pass, Welch
transforming each distinct segment of a periodic output once, and the maxima
of a periodic output taken over one period. Each is checked here against the
straightforward computation it replaces.
"""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import quality as q
from motioncore.retime import _measure


def _yin_row_by_row(x: np.ndarray, *, min_period: float = 2.0, max_period: float | None = None,
                    threshold: float = 0.15, max_aperiodicity: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """YIN steps 4-5 one channel at a time, as the paper states them (the reference)."""
    xs = q._detrend_linear(np.atleast_2d(np.asarray(x, dtype=np.float64)))
    n_ch, n = xs.shape
    tau_hi = int(np.floor(n / 2 if max_period is None else min(max_period, n - 2)))
    tau_lo = max(1, int(np.floor(min_period)))
    periods, aper = np.full(n_ch, np.nan), np.full(n_ch, np.nan)
    if tau_hi < tau_lo + 2:
        return periods, aper
    # Step 2 by its definition: mean squared difference over the overlapping pairs.
    d = np.array([[np.mean((row[: n - tau] - row[tau:]) ** 2) for tau in range(tau_hi + 2)] for row in xs])
    for c in range(n_ch):
        if np.max(np.abs(xs[c])) <= 1e-9:
            continue
        cum = np.cumsum(d[c, 1:])
        with np.errstate(invalid="ignore", divide="ignore"):
            row = np.concatenate(([1.0], d[c, 1:] * np.arange(1, tau_hi + 2) / cum))
        if not np.isfinite(row).all():
            continue
        t = None
        for tau in range(tau_lo, tau_hi + 1):
            if row[tau] < threshold:
                t = tau
                while t + 1 <= tau_hi and row[t + 1] < row[t]:
                    t += 1
                break
        if t is None:
            dips = [tau for tau in range(tau_lo + 1, tau_hi) if row[tau] <= row[tau - 1] and row[tau] <= row[tau + 1]]
            if not dips:
                continue
            t = min(dips, key=lambda tau: (row[tau], tau))
        aper[c] = row[t]
        if row[t] > max_aperiodicity or t <= tau_lo or t >= tau_hi:
            continue
        a, b, cc = d[c, t - 1], d[c, t], d[c, t + 1]
        denom = a - 2.0 * b + cc
        shift = 0.5 * (a - cc) / denom if denom > 0 else 0.0
        periods[c] = t + float(np.clip(shift, -1.0, 1.0))
    return periods, aper


@pytest.mark.parametrize("seed", range(6))
def test_yin_period_matches_the_row_by_row_search(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(40, 260))
    t = np.arange(n)
    periods_true = rng.uniform(4, n / 2.5, size=5)
    x = np.sin(2 * np.pi * t[None, :] / periods_true[:, None] + rng.uniform(0, 6, (5, 1)))
    x[1] += 0.4 * np.sin(4 * np.pi * t / periods_true[1])  # a strong second harmonic
    x[2] += rng.normal(0, 0.6, n)  # noisy: may have no dip below the threshold
    x[3] = rng.normal(size=n)  # aperiodic
    x = np.vstack([x, np.full(n, 2.5)])  # flat
    for kwargs in ({}, {"threshold": 0.05, "max_aperiodicity": 0.3}, {"min_period": 6.0, "max_period": n / 3}):
        want_p, want_a = _yin_row_by_row(x, **kwargs)
        got = q.yin_period(x, **kwargs)
        # Step 2 by FFT here and by definition in the reference: equal to rounding.
        np.testing.assert_allclose(got.period_frames, want_p, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(got.aperiodicity, want_a, rtol=1e-7, atol=1e-9)
        assert np.array_equal(np.isnan(got.period_frames), np.isnan(want_p))


def test_welch_pair_of_a_periodic_output_counts_each_distinct_segment() -> None:
    rng = np.random.default_rng(3)
    period = 50
    x = rng.normal(size=(4, 90))
    cycle = rng.normal(size=(4, period))
    y = np.tile(cycle, 9)[:, :437]
    plain = q.welch_power_pair(x, y, nperseg=64, max_segments=32)
    periodic = q.welch_power_pair(x, y, nperseg=64, max_segments=32, y_period=period)
    np.testing.assert_array_equal(periodic[0], plain[0])
    np.testing.assert_allclose(periodic[1], plain[1], rtol=1e-12)
    # And both are welch_power's estimate of y.
    np.testing.assert_allclose(plain[1], q.welch_power(y, nperseg=64, max_segments=32), rtol=1e-12)


@pytest.mark.parametrize("n_out", [37, 122, 444])
def test_measure_of_a_cycle_laid_end_to_end_is_the_plain_measure(n_out: int) -> None:
    rng = np.random.default_rng(11)
    t = np.arange(120) / 120.0
    x = np.vstack([a * np.sin(2 * np.pi * t + p) + b * np.sin(6 * np.pi * t)
                   for a, b, p in rng.uniform(0.5, 30.0, size=(12, 3))])
    x[3] = 0.5 * np.sin(2 * np.pi * t) + np.linspace(0.0, 3.0, 120)  # not a loop: a seam step in the tiling
    y = np.tile(x, 4)[:, :n_out]
    plain = _measure(x, y, None, False).to_dict()
    fast = _measure(x, y, None, False, y_period=120).to_dict()
    assert fast.keys() == plain.keys()
    for key, want in plain.items():
        if isinstance(want, dict):
            assert fast[key].keys() == want.keys()
            for k, v in want.items():
                if v is None:
                    assert fast[key][k] is None, (key, k)
                else:
                    assert fast[key][k] == pytest.approx(v, rel=1e-12, abs=1e-15), (key, k)
        elif want is None:
            assert fast[key] is None, key
        else:
            assert fast[key] == pytest.approx(want, rel=1e-12), key
    # The seam step of the tiling shows once the output passes it (the figures
    # compared are not all flat ones).
    assert (plain["jump_ratio"]["max"] > 10.0) == (n_out > 120)


def test_measure_checks_the_period_it_is_told() -> None:
    rng = np.random.default_rng(5)
    x = rng.normal(size=(5, 120)).cumsum(axis=1)
    y = np.tile(x, 3)[:, :300]
    y[2, 250] += 40.0  # one frame off: not periodic, and a jump only the plain measure sees
    plain = _measure(x, y, None, False).to_dict()
    told = _measure(x, y, None, False, y_period=120).to_dict()
    assert told == plain
    assert plain["jump_ratio"]["max"] > 2.0
