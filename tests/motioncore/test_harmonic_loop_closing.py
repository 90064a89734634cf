"""A harmonic loop's circle closes in value and in velocity (issue 12).

A short clip's best span of whole cycles need not end moving as it starts
(a run of 1.3 strides whose swing grows): a fade of the value alone left a
step of the velocity at the seam, an acceleration several times the input's
(Xia angry run, loop ×2 / ×3.3: acceleration p90 2.6 / 3.8)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import retime_harmonic
from motioncore.harmonic_retime import _closing

PERIOD = 108.0


def _growing_run() -> np.ndarray:
    t = np.arange(140, dtype=np.float64)
    ph = 2 * math.pi * t / PERIOD
    return np.stack([np.sin(ph) + 0.4 * np.sin(2 * ph + 0.7),
                     0.8 * np.cos(ph + 0.3) + 0.3 * np.sin(3 * ph),
                     20 * np.sin(ph + 1.0) * (1 + 0.003 * t)])  # its swing grows: ends move apart


@pytest.mark.parametrize("n_out", [280, 462, 600])
def test_the_loops_seam_is_no_sharper_than_the_input(n_out: int) -> None:
    x = _growing_run()
    y = retime_harmonic(x, fps=120.0, n_frames_out=n_out, period_frames=PERIOD, loop=True)
    circle = np.concatenate([y[:, -1:], y, y[:, :1]], axis=1)
    accel = np.abs(np.diff(circle, 2, axis=1)).max(axis=1) / np.abs(np.diff(x, 2, axis=1)).max(axis=1)
    pace = 108.0 * round(n_out / PERIOD) / n_out
    # the third row's ends part: a value-only fade gave 3.9 / 3.2 / 3.7 here (now 1.9 / 1.2 / 1.6)
    assert np.all(accel <= 1.6 * max(1.0, pace) ** 2), accel


def test_the_closing_meets_the_first_frame_in_value_and_step() -> None:
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.standard_normal((4, 90)), axis=1)
    a, b, closing = 10, 70, 20
    c = _closing(x, a, b, closing)
    assert np.all(c[:, : b - a - closing + 1] == 0.0)  # only the last `closing` frames move
    bent = x[:, a:b] + c
    # continued one frame past its end, the bent span lands on x(a) with the step x takes out of a
    after = bent[:, -1] + (bent[:, -1] - bent[:, -2])
    assert np.allclose(after, x[:, a] - (x[:, b + 1] - 2 * x[:, b] + x[:, b - 1]), atol=0.35 * np.ptp(x))


def test_a_span_of_the_whole_clip_keeps_its_own_velocity() -> None:
    x = np.stack([np.sin(2 * math.pi * np.arange(24) / 23.0)])
    c = _closing(x, 0, 23, 6)
    assert np.allclose(c, 0.0, atol=1e-12)  # its last frame is its first: nothing to close
