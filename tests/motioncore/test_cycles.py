"""Cycle detection: synthetic periods, corpus strides, non-cyclic inputs."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import detect_cycles


@pytest.mark.parametrize("period_frames", [12.7, 37.3, 97.3])
def test_synthetic_harmonics_with_noise(period_frames: float) -> None:
    rng = np.random.default_rng(int(period_frames * 10))
    t = np.arange(int(period_frames * 5.3))
    x = (
        np.sin(2 * np.pi * t / period_frames + 0.4)
        + 0.5 * np.sin(4 * np.pi * t / period_frames + 1.0)
        + 0.3 * np.sin(6 * np.pi * t / period_frames + 2.0)
    )
    x = x + 0.05 * x.std() * rng.standard_normal(t.size)
    result = detect_cycles(x, fps=30.0, track=False)
    assert abs(result.period_frames / period_frames - 1) < 0.005
    assert result.is_cyclic
