"""Harmonic loops play whole input cycles (h-harm7): a loop of more cycles
than its span holds repeats span cycles whole, each at its own cadence, in
place of mixing two tracks at every frame."""

from __future__ import annotations

import math

import numpy as np

from motioncore.harmonic_retime import HarmonicClock, _whole_cycle_circle, retime_on_clock


def _alternating(n: int = 250, period: int = 100) -> tuple[np.ndarray, HarmonicClock]:
    """A sine of ``n`` frames whose cycles alternate amplitude 1 and 2 (a left
    and a right stride that differ), with its exact clock."""
    t = np.arange(n, dtype=np.float64)
    phase = 2 * math.pi * t / period
    amp = np.where((t // period) % 2 == 0, 1.0, 2.0)
    x = (amp * np.sin(phase))[None, :]
    return x, HarmonicClock(phase=phase, velocity=None, repeat_frames=None)


def test_loop_cycles_are_whole_input_cycles_not_mixes():
    x, clock = _alternating()
    y, layout = retime_on_clock(x, clock, 300, loop=True)
    cycles = layout.loop_cycles
    assert layout.span_cycles == 2 and cycles == 3, layout  # one left-right pair, into 3 cycles
    # each half cycle's peak (between zero crossings, the loop read as a circle)
    # is one input cycle's, 1 or 2, not a mix of the two (about 1.5)
    z = np.flatnonzero(np.sign(y[0]) != np.sign(np.roll(y[0], 1)))
    peaks = [float(np.abs(np.roll(y[0], -z[0])[a - z[0] : b - z[0]]).max()) for a, b in zip(z, np.r_[z[1:], z[0] + y.shape[1]])]
    assert len(peaks) == 6, peaks
    pure = [p for p in peaks if min(abs(p - 1.0), abs(p - 2.0)) < 0.1]
    assert len(pure) >= 5, peaks


def test_whole_cycle_circle_shows_cycles_in_turn_at_their_own_cadence():
    unit = 2 * math.pi
    lengths = np.array([90.0, 110.0, 100.0, 100.0, 100.0])  # frames of the span's 5 cycles
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    circle = np.interp(np.arange(int(starts[-1]) + 1), starts, unit * np.arange(6))
    u, psi = _whole_cycle_circle(circle, unit, 5, 8, 800)
    # output cycle i shows span cycle floor(i*5/8): 0 0 1 1 2 3 3 4
    lag = (psi - np.interp(u, np.arange(circle.size), circle)) / unit
    assert np.allclose(lag, np.rint(lag))
    shown = np.searchsorted(starts, u, side="right") - 1
    cycle_of_output = np.rint(lag).astype(int) + shown
    assert list(np.unique(shown[np.r_[True, np.diff(cycle_of_output) != 0]])) == [0, 1, 2, 3, 4]
    firsts = [shown[np.flatnonzero(cycle_of_output == i)[0]] for i in range(8)]
    assert firsts == [0, 0, 1, 1, 2, 3, 3, 4]
    # within a cycle the span is read at one rate (its own cadence, scaled to the loop)
    du = np.diff(u)[np.diff(cycle_of_output) == 0]
    assert np.ptp(du) < 1e-9
