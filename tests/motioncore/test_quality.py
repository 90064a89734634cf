"""The retiming quality figures against analytic signals whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import ParameterError
from motioncore import quality as q


def _sine(n: int, period: float, phase: float = 0.0) -> np.ndarray:
    return np.sin(2 * np.pi * np.arange(n) / period + phase)


@pytest.mark.parametrize("period", [23.7, 37.3, 97.3])
def test_yin_finds_non_integer_periods(period: float) -> None:
    t = np.arange(700)
    x = np.sin(2 * np.pi * t / period) + 0.4 * np.sin(4 * np.pi * t / period + 1.0)
    est = q.yin_period(x).period_frames[0]
    assert abs(est / period - 1) < 0.003


def test_yin_ignores_a_linear_trend_and_rejects_noise() -> None:
    x = _sine(600, 41.5) + 0.05 * np.arange(600)
    assert abs(q.yin_period(x).period_frames[0] / 41.5 - 1) < 0.003
    noise = np.random.default_rng(1).standard_normal(500)
    assert np.isnan(q.yin_period(noise).period_frames[0])
    assert np.isnan(q.yin_period(np.full(100, 3.0)).period_frames[0])


def test_period_error_sees_resampling_and_not_a_longer_clip() -> None:
    x = _sine(500, 37.3)
    same_period = _sine(1000, 37.3)
    resampled = _sine(1000, 2 * 37.3)
    assert abs(q.period_error(x, same_period)[0]) < 0.002
    assert abs(q.period_error(x, resampled)[0] - 1.0) < 0.01


def test_local_period_error_follows_a_changing_pace() -> None:
    # Period from 30 to 60 frames over 2400 frames (a walk speeding down):
    # phase φ(t) = 2π ∫ dt / P(t). A retime that keeps the local period at
    # the stretched time has φ_y(i) = s·φ(i/s); resampling has φ(i/s).
    n, s = 2400, 2.0
    def phase(t):
        # P(t) = 30 + 30 t/n → ∫ dt/P = (n/30) ln(1 + t/n)
        return 2 * np.pi * (n / 30.0) * np.log1p(t / n)
    t = np.arange(n, dtype=np.float64)
    i = np.arange(int(s * n), dtype=np.float64)
    x = np.sin(phase(t))[None]
    kept = np.sin(s * phase(i / s))[None]
    resampled = np.sin(phase(i / s))[None]
    good = q.local_period_error(x, kept, window_frames=400)
    bad = q.local_period_error(x, resampled, window_frames=400)
    assert good[0] < 0.01, good
    assert abs(bad[0] - (s - 1.0)) < 0.05, bad
    # A clip shorter than the window: the whole of x against the whole of y.
    short = q.local_period_error(x[:, :300], kept[:, :600], window_frames=400)
    whole = np.abs(q.period_error(x[:, :300], kept[:, :600]))
    np.testing.assert_allclose(short, whole)


def test_jump_and_acceleration_ratios() -> None:
    x = _sine(400, 40.0)
    y = _sine(800, 40.0)
    assert q.jump_ratio(x, y)[0] == pytest.approx(1.0, abs=1e-3)
    assert q.acceleration_ratio(x, y)[0] == pytest.approx(1.0, abs=1e-2)
    tiled = np.concatenate([x[:390], x[:390]])  # 390 is not a whole number of cycles
    max_step = np.abs(np.diff(x)).max()
    jump = abs(x[0] - x[389])
    assert q.jump_ratio(x, tiled)[0] == pytest.approx(max(jump, max_step) / max_step)
    assert q.jump_ratio(x, tiled)[0] > 1.5
    assert q.acceleration_ratio(x, tiled)[0] > 2
    # restricted to the seam, only the seam step counts
    assert q.jump_ratio(x, tiled, at=[389])[0] == pytest.approx(jump / max_step)
    assert np.isnan(q.jump_ratio(np.ones(10), np.ones(20))[0])


def test_overshoot_is_relative_to_the_range() -> None:
    x = np.array([[0.0, 1.0, 2.0, 1.0]])
    assert q.overshoot(x, np.array([[0.0, 2.5, 1.0]]))[0] == pytest.approx(0.25)
    assert q.overshoot(x, np.array([[-1.0, 1.0]]))[0] == pytest.approx(0.5)
    assert q.overshoot(x, np.array([[0.5, 1.5]]))[0] == 0.0


def test_spectral_distance_and_npss_separate_same_from_shifted_spectra() -> None:
    x = _sine(600, 30.0) + 0.5 * _sine(600, 10.0)
    y_same = _sine(1200, 30.0) + 0.5 * _sine(1200, 10.0)
    y_octave = _sine(1200, 60.0) + 0.5 * _sine(1200, 20.0)
    assert q.spectral_distance(x, y_same)[0] < 1e-3
    assert q.spectral_distance(x, y_octave)[0] > 0.3
    assert q.npss(x, y_same) < 0.02
    assert q.npss(x, y_octave) > 10 * q.npss(x, y_same)


@pytest.mark.parametrize("trend", ["mean", "quadratic"])
def test_envelope_error_sees_a_decay_that_is_lost(trend: str) -> None:
    n, period = 800, 40.0
    t = np.arange(n)
    x = np.exp(-t / 300) * np.sin(2 * np.pi * t / period)
    t2 = np.arange(2 * n)
    stretched = np.exp(-t2 / 600) * np.sin(2 * np.pi * t2 / period)  # decays half as fast
    tiled = np.concatenate([x, x])  # decays, then starts over
    assert q.envelope_error(x, stretched, window_frames=period, trend=trend)[0] < 0.05
    assert q.envelope_error(x, tiled, window_frames=period, trend=trend)[0] > 0.3


def test_envelope_error_about_a_quadratic_trend_ignores_a_slow_curve() -> None:
    """A cycle riding on a slow bend: four windows of local quadratic take the
    bend out, so a retime that keeps the cycle and stretches the bend scores
    about 0, and one that halves the cycle's amplitude scores about 0.5."""
    n, period = 900, 30.0
    t, t2 = np.arange(n), np.arange(2 * n)
    x = np.sin(2 * np.pi * t / period) + 8.0 * (t / n) ** 2
    y = np.sin(2 * np.pi * t2 / period) + 8.0 * (t2 / (2 * n)) ** 2
    assert q.envelope_error(x, y, window_frames=period, trend="quadratic")[0] < 0.02
    quieter = 0.5 * np.sin(2 * np.pi * t2 / period) + 8.0 * (t2 / (2 * n)) ** 2
    assert q.envelope_error(x, quieter, window_frames=period, trend="quadratic")[0] == pytest.approx(0.5, abs=0.03)
    with pytest.raises(ParameterError, match="trend"):
        q.envelope_error(x, y, trend="linear")


def test_spectral_distance_on_a_zero_padded_grid_is_scipys() -> None:
    import scipy.signal

    rng = np.random.default_rng(5)
    x = rng.standard_normal((2, 300)).cumsum(axis=1)
    y = rng.standard_normal((2, 500)).cumsum(axis=1)
    for nfft in (None, 1024):
        _, px = scipy.signal.welch(x, nperseg=256, nfft=nfft, axis=-1)
        _, py = scipy.signal.welch(y, nperseg=256, nfft=nfft, axis=-1)
        ax, ay = np.sqrt(px), np.sqrt(py)
        ref = 1 - (ax * ay).sum(-1) / (np.linalg.norm(ax, axis=-1) * np.linalg.norm(ay, axis=-1))
        np.testing.assert_allclose(q.spectral_distance(x, y, nfft=nfft), ref, rtol=1e-9, atol=1e-12)
    assert not np.allclose(q.spectral_distance(x, y), q.spectral_distance(x, y, nfft=1024))


def test_phase_lag_and_coupling_change() -> None:
    period = 37.3
    a, b = _sine(500, period), _sine(500, period, -0.5 * np.pi)  # b lags a by a quarter
    assert q.phase_lag_cycles(a, b, period_frames=period) == pytest.approx(0.25, abs=0.01)
    ya, yb = _sine(900, period), _sine(900, period, -0.5 * np.pi)
    yb_shifted = _sine(900, period, -np.pi)
    assert abs(q.phase_coupling_change(a, b, ya, yb, period_frames_x=period)) < 0.01
    assert q.phase_coupling_change(a, b, ya, yb_shifted, period_frames_x=period) == pytest.approx(
        0.25, abs=0.01
    )


def test_loop_seam() -> None:
    whole = _sine(373, 37.3)  # exactly 10 cycles: the wrap is an ordinary step
    broken = _sine(380, 37.3)
    good, bad = q.loop_seam(whole), q.loop_seam(broken)
    assert good.step_ratio[0] <= 1.0 + 1e-6 and good.velocity_change_ratio[0] <= 1.0 + 1e-6
    assert bad.step_ratio[0] > 3 and bad.velocity_change_ratio[0] > 3


def test_summarize_and_bad_shapes() -> None:
    s = q.summarize([1.0, 2.0, np.nan, 3.0])
    assert s["median"] == 2.0 and s["n"] == 3 and s["max"] == 3.0
    assert q.summarize([np.nan])["n"] == 0
    with pytest.raises(ParameterError):
        q.jump_ratio(np.zeros((2, 10)), np.zeros((3, 10)))
    with pytest.raises(ParameterError):
        q.loop_seam(np.zeros(2))
    assert q.exact_length(97, 194, factor=2.0)
    assert not q.exact_length(97, 193, factor=2.0)


def test_welch_power_matches_scipy() -> None:
    import scipy.signal

    x = np.random.default_rng(3).standard_normal((3, 700)).cumsum(axis=1)
    for seg in (64, 101):
        _, ref = scipy.signal.welch(x, nperseg=seg, axis=-1)
        np.testing.assert_allclose(q.welch_power(x, nperseg=seg), ref, rtol=1e-10, atol=1e-12)
    dist, score = q.spectral_figures(x, x[:, ::-1])
    np.testing.assert_allclose(dist, q.spectral_distance(x, x[:, ::-1]))
    assert score == pytest.approx(q.npss(x, x[:, ::-1]))


def test_welch_power_is_the_same_in_any_channel_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    import scipy.signal

    rng = np.random.default_rng(4)
    y = rng.standard_normal((5, 451)).cumsum(axis=1)
    for seg, cap in ((120, 32), (101, None), (64, 3)):
        whole = q.welch_power(y, nperseg=seg, max_segments=cap)
        # A batch smaller than the channels: one row per chunk.
        monkeypatch.setattr(q, "_WELCH_BATCH", 2000)
        np.testing.assert_allclose(q.welch_power(y, nperseg=seg, max_segments=cap), whole, rtol=1e-12)
        monkeypatch.undo()
        _, ref = scipy.signal.welch(y, nperseg=seg, axis=-1)
        if cap == 3:  # 3 of 13 segments, evenly spread: not scipy's estimate over all of them
            assert not np.allclose(whole, ref, rtol=1e-6)
        else:  # cap None, or above the 6 segments there are
            np.testing.assert_allclose(whole, ref, rtol=1e-10, atol=1e-12)


def test_period_error_of_equal_lengths_is_the_ratio_of_the_two_yin_periods() -> None:
    # Equal shapes go through one batched YIN pass: the same values as two.
    t = np.arange(300)
    x = np.stack([np.sin(2 * np.pi * t / p) for p in (20.0, 31.5, 47.0)])
    y = np.stack([np.sin(2 * np.pi * t / p) for p in (22.0, 31.5, 40.0)])
    expected = q.yin_period(y).period_frames / q.yin_period(x).period_frames - 1.0
    np.testing.assert_array_equal(q.period_error(x, y, max_period=150.0), expected)
    assert q.period_error(x, y)[0] == pytest.approx(0.1, abs=2e-3)


def test_envelope_error_of_a_one_cycle_clip_compares_its_amplitude() -> None:
    # The window (one cycle) is the whole clip: one envelope value, the RMS.
    period = 30
    t = np.arange(period)
    x = np.sin(2 * np.pi * t / period)[None, :]
    same = np.sin(2 * np.pi * np.arange(2 * period) / period)[None, :]  # two cycles, same amplitude
    quieter = 0.7 * same
    assert q.envelope_error(x, same, window_frames=period)[0] < 1e-9
    assert abs(q.envelope_error(x, quieter, window_frames=period)[0] - 0.3) < 1e-9
