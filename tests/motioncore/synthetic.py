"""Synthetic signals shared by the tests and the benches (bench/ imports them)."""

from __future__ import annotations

import numpy as np


def skeleton_like(n_channels: int, n_frames: int, period_frames: float, *, seed: int = 0,
                  noise: float = 0.05, offset: float = 0.0) -> np.ndarray:
    """Mocap-like rows (n_channels, n_frames): three harmonics of one shared
    cycle of ``period_frames`` (relative sizes 1, 0.4, 0.15, each row's
    amplitudes drawn from 1–30, random phases), plus ``noise`` × each row's
    standard deviation of white noise, plus a constant drawn from
    ±``offset`` per row (none at 0)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames)
    x = np.zeros((n_channels, n_frames))
    for k, rel in enumerate((1.0, 0.4, 0.15), start=1):
        amp = rel * rng.uniform(1.0, 30.0, (n_channels, 1))
        x += amp * np.sin(2 * np.pi * k * t / period_frames + rng.uniform(0, 2 * np.pi, (n_channels, 1)))
    x += noise * x.std(axis=1, keepdims=True) * rng.standard_normal(x.shape)
    if offset:
        x += rng.uniform(-offset, offset, (n_channels, 1))
    return x
