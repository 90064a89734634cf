"""What a harmonic retime played, and the report that says it (issue 12).

The harmonic loop picks its own span of whole cycles and its own cycle count;
the report's loop cycles, the root's per-cycle travel and the heading the
output starts from must be that loop's, not a count made from the detector's
period."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motioncore import retime, retime_harmonic
from tests.motioncore.test_retime_properties import _walker

HEADING = 3  # the walker's Hips.Yrotation row (a heading crossing ±180°)


def _unwrapped(row: np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.radians(row)))


@pytest.fixture(scope="module")
def walker():
    return _walker(244, 46.0, 20.0, 0.0, 7)


def _played(notes) -> tuple[int, int, int, int]:
    """(first frame, span cycles, loop cycles, span length) from the harmonic note."""
    note = next(n for n in notes if n.startswith("harmonic: input frames"))
    span = note.split("input frames ")[1].split(" ")[0]
    a, last = (int(v) for v in span.split("…"))
    cycles = int(note.split("(")[1].split(" ")[0])
    into = int(note.split("into ")[1].split(" ")[0])
    return a, cycles, into, last + 1 - a


def _path_per_cycle(result) -> float:
    """The output's world root path per reported cycle (the root's X/Z rows)."""
    rep = result.report
    chans = result.motion.channels
    x, z = (result.data[chans.index(f"{rep.root_motion['joint']}.{a}position")] for a in "XZ")
    return float(np.hypot(np.diff(x), np.diff(z)).sum() / (x.size - 1) * rep.loop_period_frames)


@pytest.mark.parametrize("factor", [0.5, 2.0, 3.3])
def test_the_report_counts_the_cycles_the_harmonic_loop_played(walker, factor):
    result = retime(walker, factor=factor, method="harmonic", loop=True, measure=False)
    rep = result.report
    a, span_cycles, loop_cycles, span = _played(rep.notes)
    assert rep.loop_cycles == loop_cycles
    assert rep.loop_cycles * rep.loop_period_frames == pytest.approx(rep.n_frames_out)
    assert span / span_cycles == pytest.approx(46.0, rel=0.05)


def test_the_report_counts_a_corpus_loop_the_harmonic_way(request):
    # The CMU 08_01 walk (2.2 cycles of about 121 frames) x2: its loop plays
    # a 119-frame cycle 5 times in 536 frames; a count by the detector's
    # period said 4, and the per-cycle travel a quarter too long.
    from tests.conftest import read_corpus_motion

    motion = read_corpus_motion("cmu_08_01_walk_daz_zxy")
    result = retime(motion, factor=2.0, method="harmonic", loop=True, measure=False)
    rep = result.report
    a, span_cycles, loop_cycles, span = _played(rep.notes)
    assert rep.loop_cycles == loop_cycles
    # the input's own root path per cycle over the span the loop plays
    chans = motion.channels
    x, z = (motion.data[chans.index(f"{rep.root_motion['joint']}.{c}position"), a : a + span + 1] for c in "XZ")
    per_cycle_in = float(np.hypot(np.diff(x), np.diff(z)).sum()) / span_cycles
    assert _path_per_cycle(result) == pytest.approx(per_cycle_in, rel=0.05)
    per_cycle = rep.root_motion["per_cycle"]
    assert math.hypot(per_cycle["forward"], per_cycle["sideways"]) == pytest.approx(per_cycle_in, rel=0.05)


@pytest.mark.parametrize("factor", [0.5, 2.0, 3.3])
def test_a_harmonic_loop_keeps_the_travel_per_cycle(walker, factor):
    # The walker steps 1.2 cm a frame forward, 46 frames a cycle: 55.2 cm a
    # cycle, whatever the loop's cycle length in frames.
    result = retime(walker, factor=factor, method="harmonic", loop=True, measure=False)
    rep = result.report
    per_cycle = rep.root_motion["per_cycle"]
    travel = math.hypot(per_cycle["forward"], per_cycle["sideways"])
    assert travel == pytest.approx(1.2 * 46.0, rel=0.03)
    # and the output's world path does travel that far per cycle (the last step included)
    d = result.data
    steps = np.hypot(np.diff(d[0]), np.diff(d[2]))
    assert steps.sum() / (d.shape[1] - 1) * rep.loop_period_frames == pytest.approx(travel, rel=0.05)


@pytest.mark.parametrize("factor", [0.5, 2.0, 3.3])
def test_a_harmonic_loop_starts_on_its_first_frames_heading(walker, factor):
    # The loop starts on input frame a: its heading is integrated from a's
    # heading, not frame 0's (the walker's heading sways ±6°: integrated from
    # frame 0 it left the input's range by half that range).
    x = walker.data
    result = retime(walker, factor=factor, method="harmonic", loop=True, measure=False)
    first = next(int(n.split("from frame ")[1].split(",")[0]) for n in result.report.notes
                 if n.startswith("harmonic: input frames"))
    h_in, h_out = _unwrapped(x[HEADING]), _unwrapped(result.data[HEADING])
    gap = (h_out[0] - h_in[first] + 180.0) % 360.0 - 180.0
    assert abs(gap) < 0.05 * np.ptp(h_in)
    # the heading stays within the input's sway (the same branch)
    h_out += 360.0 * np.round((h_in.mean() - h_out.mean()) / 360.0)
    over = max(h_out.max() - h_in.max(), h_in.min() - h_out.min(), 0.0) / np.ptp(h_in)
    assert over <= 0.05


def test_an_open_harmonic_retime_plays_from_frame_zero(walker):
    n_out = 2 * walker.data.shape[1]
    y, layout = retime_harmonic(walker.data, fps=walker.fps, n_frames_out=n_out, return_layout=True)
    assert layout.first == 0 and layout.span is None and layout.pace(n_out) == 1.0
    assert y.shape == (walker.data.shape[0], n_out)
    # the default return is the array alone
    assert isinstance(retime_harmonic(walker.data, fps=walker.fps, n_frames_out=n_out), np.ndarray)
