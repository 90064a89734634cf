"""The Lapped Cosine Transform: perfect reconstruction, Princen–Bradley, compaction, errors."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import LappedCosineTransform, LCTImage, ilct, lct
from motioncore.errors import MotionValidationError, ParameterError

BLOCK_LENGTHS = [2, 3, 4, 7, 97, 128]


@pytest.mark.parametrize("window", ["sine", "kbd"])
@pytest.mark.parametrize("block_length", BLOCK_LENGTHS)
@pytest.mark.parametrize("n_frames", [1, 2, 5, 131, 512])
def test_perfect_reconstruction_batched(block_length: int, window: str, n_frames: int) -> None:
    rng = np.random.default_rng(block_length * 1000 + n_frames)
    x = rng.standard_normal((2, 3, n_frames)) * 10.0 + 3.0
    plan = LappedCosineTransform(block_length, window=window)
    coefficients = plan.forward(x)
    assert coefficients.shape == (2, 3, plan.n_blocks(n_frames), block_length)
    y = plan.inverse(coefficients, n_frames=n_frames)
    assert y.shape == x.shape
    # relative to the signal's scale, first and last frames included
    error = np.abs(y - x).max(axis=-1) / np.abs(x).max(axis=-1)
    assert error.max() < 1e-10
    assert np.abs(y[..., 0] - x[..., 0]).max() < 1e-10 * np.abs(x).max()
    assert np.abs(y[..., -1] - x[..., -1]).max() < 1e-10 * np.abs(x).max()
