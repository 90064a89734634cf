"""Property tests of retime's invariants, for every method, open and loop (issue 13).

A small walker (ROOT with six channels and a heading that crosses ±180°, a
leg, a non-root joint with position channels) of random period, amplitude and
noise; each example checks what must hold whatever the method does:

- the output has exactly ``round(factor · n_frames)`` frames;
- the input motion's data is left untouched;
- factor 1 gives the input back (open; a loop of a clip whose ends differ has
  to close that seam, issue 12, so it is not the identity);
- non-root position channels stay within the input's range: 2% of it for
  an open retime (overlap-add, tile, splice, PCHIP, linear mix input frames,
  and the pace warp's cubic interpolation was found 1.1% out; harmonic plays
  its texture by whole cycles and was found 0.3% out), 6% for loops (the
  coefficient LCT and harmonic close their envelopes over the last cycles:
  two 60-example hypothesis searches per case and 80 random walkers at noise
  0.1 on a 0.5 swing found lct loops 3.9% out and harmonic loops 4.5%; the
  harmonic loop's texture was a random-phase resynthesis, 9.6% out, before
  it too played whole cycles). Which cases hypothesis draws here depends on
  the tests that ran before, even derandomized, so the bounds come from that
  wider search;
- the first frame is kept (open), rotations compared as angles mod 360°.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motioncore import Joint, Motion, Skeleton, retime

METHODS = ("auto", "lct", "harmonic", "reparam", "resample")

SKELETON = Skeleton(
    joints=(
        Joint("Hips", None, (0.0, 0.0, 0.0),
              ("Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation", "Zrotation")),
        Joint("LeftUpLeg", 0, (10.0, 0.0, 0.0), ("Zrotation", "Xrotation", "Yrotation"),
              end_site=(0.0, -40.0, 0.0)),
        Joint("Prop", 0, (0.0, 20.0, 0.0), ("Xposition", "Yposition", "Zposition"),
              end_site=(0.0, 5.0, 0.0)),
    )
)
POSITION_ROWS_NON_ROOT = [9, 10, 11]


def _walker(n: int, period: float, amplitude: float, noise: float, seed: int) -> Motion:
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    ph = 2 * np.pi * t / period
    speed = 1.2  # cm per frame, forward along x
    rows = [
        speed * t + 0.5 * np.sin(ph),
        90.0 + 1.5 * np.sin(2 * ph),
        0.8 * np.sin(ph + 1.0),
        (178.0 + 6.0 * np.sin(ph) + 180.0) % 360.0 - 180.0,  # heading crossing ±180°
        4.0 * np.sin(ph + 0.5),
        2.0 * np.sin(ph + 1.3),
        amplitude * np.sin(ph + 2.0),
        0.4 * amplitude * np.sin(2 * ph),
        5.0 * np.sin(ph + 0.2),
        3.0 * np.sin(ph),
        1.0 + 2.0 * np.cos(ph),
        -4.0 + 0.5 * np.sin(2 * ph + 0.3),
    ]
    data = np.stack(rows)
    data[6:] += noise * rng.standard_normal((data.shape[0] - 6, n))
    return Motion(data=data, channels=SKELETON.channel_names(), frame_time=1.0 / 60.0,
                  skeleton=SKELETON)


walkers = st.builds(
    _walker,
    n=st.integers(200, 420),
    period=st.floats(28.0, 60.0),
    amplitude=st.floats(10.0, 40.0),
    noise=st.sampled_from([0.0, 0.02, 0.1]),
    seed=st.integers(0, 2**16),
)

SETTINGS = settings(max_examples=6, deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _angle_gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.abs((a - b + 180.0) % 360.0 - 180.0)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("loop", [False, True])
@SETTINGS
@given(motion=walkers, factor=st.floats(0.5, 3.0))
def test_length_input_untouched_and_range(method: str, loop: bool, motion: Motion,
                                          factor: float) -> None:
    before = motion.data.copy()
    result = retime(motion, factor=factor, method=method, loop=loop, measure=False)
    y = result.data
    assert y.shape == (motion.n_channels, round(factor * motion.n_frames))
    assert np.array_equal(motion.data, before)
    assert np.all(np.isfinite(y))
    x = motion.data[POSITION_ROWS_NON_ROOT]
    lo, hi = x.min(axis=1), x.max(axis=1)
    slack = (0.06 if loop else 0.02) * (hi - lo)
    out = y[POSITION_ROWS_NON_ROOT]
    assert np.all(out.min(axis=1) >= lo - slack), (out.min(axis=1), lo)
    assert np.all(out.max(axis=1) <= hi + slack), (out.max(axis=1), hi)
    if not loop:
        first = y[:, 0]
        rot = [i for i, c in enumerate(motion.channels) if c.endswith("rotation")]
        pos = [i for i, c in enumerate(motion.channels) if c.endswith("position")]
        assert np.all(_angle_gap(first[rot], before[rot, 0]) < 1e-6)
        np.testing.assert_allclose(first[pos], before[pos, 0], atol=1e-6)


@pytest.mark.parametrize("method", METHODS)
@SETTINGS
@given(motion=walkers)
def test_factor_one_is_the_identity(method: str, motion: Motion) -> None:
    y = retime(motion, factor=1.0, method=method, measure=False).data
    scale = np.maximum(np.abs(motion.data).max(axis=1, keepdims=True), 1.0)
    assert np.max(np.abs(y - motion.data) / scale) <= 1e-9
