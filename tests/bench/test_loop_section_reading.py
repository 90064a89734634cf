"""bench/retime_quality_pose.py's third loop reading: the MANIFEST's gait section
labels (``name(start)->name(start)…``) and the rule that picks the section(s) a
loop cell is read against from the frames it played."""

from __future__ import annotations

import numpy as np
import pytest

from tests.bench.bench_module import load_bench
from tests.bench.test_pose_ptrack_reference import _walker

FLAT09 = "stand->jog(178)->run(673)->stand(1005)->walk(1173)"
FLAT04 = "jog (gait file: stand@1, jog@86..1712, walk@1842); curving path"


def _load():
    # its own module name: the ptrack test drops "retime_quality_pose" after loading its neighbour
    return load_bench("retime_quality_pose", "retime_quality_pose_section")


def _spans(sections) -> list[tuple[str, int, int]]:
    return [(s.name, s.first, s.last) for s in sections]


def test_a_clip_without_labels_is_one_section_the_whole_clip() -> None:
    bench = _load()
    for text in ("walk (straight, ~3.4 strides)", "run, one loopable cycle (frame 23 pose == frame 0)", ""):
        assert _spans(bench.labelled_sections(text, 524)) == [("whole clip", 0, 523)]
    whole = bench.labelled_sections("walk (straight)", 524)
    assert _spans(bench.section_reference(whole, (100, 300))) == [("whole clip", 0, 523)]


def test_one_label_splits_the_clip_where_it_starts_and_trailing_words_are_not_read() -> None:
    bench = _load()
    nc10 = bench.labelled_sections("stand->walk(92), turning path", 2409)
    assert _spans(nc10) == [("stand", 0, 91), ("walk", 92, 2408)]
    # a dropped leading frame shifts the file's labels; a clip cut short clips its last section
    assert _spans(bench.labelled_sections("stand->walk(92)", 2000, offset=1)) == [("stand", 0, 90), ("walk", 91, 1999)]
    # the first section starts at 0 whatever it says
    assert _spans(bench.labelled_sections("stand(5)->walk(92)", 200)) == [("stand", 0, 91), ("walk", 92, 199)]


def test_every_labelled_section_ends_where_the_next_starts() -> None:
    bench = _load()
    flat09 = bench.labelled_sections(FLAT09, 1850)
    assert _spans(flat09) == [("stand", 0, 177), ("jog", 178, 672), ("run", 673, 1004), ("stand", 1005, 1172),
                              ("walk", 1173, 1849)]
    # a section wholly past the clip's end is dropped
    assert _spans(bench.labelled_sections(FLAT09, 1000))[-1] == ("run", 673, 999)
    for bad in ("stand->jog(178)->run(100)", "stand->jog(0)"):
        with pytest.raises(ValueError, match="section labels"):
            bench.labelled_sections(bad, 1850)


def test_a_span_straddling_a_boundary_is_read_against_every_section_holding_a_quarter() -> None:
    bench = _load()
    flat09 = bench.labelled_sections(FLAT09, 1850)
    # auto's jog loop: 21 of its 185 frames stand, 164 jog
    assert _spans(bench.section_reference(flat09, (157, 341))) == [("jog", 178, 672)]
    # harmonic's ×2 loop, 122…1213 (1092 frames): jog 495 and run 332 hold a quarter (273), the stands
    # (56, 168) and the walk (41) do not
    assert _spans(bench.section_reference(flat09, (122, 1213))) == [("jog", 178, 672), ("run", 673, 1004)]
    # half in each: both
    assert _spans(bench.section_reference(flat09, (578, 767))) == [("jog", 178, 672), ("run", 673, 1004)]
    # the sections between two that hold a quarter are part of the reference
    # (a 80 of 200 frames, b 10, c 90, d 20: b is under a quarter but lies between a and c)
    short = bench.labelled_sections("a->b(100)->c(110)->d(200)", 300)
    assert [s.name for s in bench.section_reference(short, (20, 219))] == ["a", "b", "c"]


def test_a_span_under_a_quarter_in_a_section_leaves_it_out_at_exactly_a_quarter_keeps_it() -> None:
    bench = _load()
    flat09 = bench.labelled_sections(FLAT09, 1850)
    # 400 frames, 99 in the run (under a quarter, 100): the jog only; 100 of 400: both; 100 of 401: the jog
    assert _spans(bench.section_reference(flat09, (372, 771))) == [("jog", 178, 672)]
    assert _spans(bench.section_reference(flat09, (373, 772))) == [("jog", 178, 672), ("run", 673, 1004)]
    assert _spans(bench.section_reference(flat09, (372, 772))) == [("jog", 178, 672)]
    # no section holds a quarter: every section the span touches
    short = bench.labelled_sections("a->b(10)->c(20)->d(30)->e(40)->f(50)", 60)
    assert [s.name for s in bench.section_reference(short, (5, 54))] == ["a", "b", "c", "d", "e", "f"]
    for bad in ((10, 5), (70, 80)):
        with pytest.raises(ValueError, match="span"):
            bench.section_reference(short, bad)


def test_the_labels_follow_a_dropped_leading_frame() -> None:
    bench = _load()
    walk = _walker(np.full(300, 50.0))
    tpose = walk.with_data(np.concatenate([np.full((walk.n_channels, 1), 90.0), walk.data], axis=1))
    assert bench.leading_frames_dropped(tpose, walk) == 1
    assert bench.leading_frames_dropped(walk, walk) == 0
    assert bench.leading_frames_dropped(walk, walk.with_data(walk.data[:, :200])) == 0  # a tail cut


def test_flat04s_at_labels_start_where_written_and_end_at_a_written_end() -> None:
    bench = _load()
    # stand to the frame before the jog; the jog to its written end, inclusive; the walk to the clip's end
    assert _spans(bench.labelled_sections(FLAT04, 2428)) == [("stand", 1, 85), ("jog", 86, 1712),
                                                             ("walk", 1842, 2427)]
    # a dropped leading frame shifts them; a frozen tail cut clips the walk
    assert _spans(bench.labelled_sections(FLAT04, 2324, offset=1)) == [("stand", 0, 84), ("jog", 85, 1711),
                                                                       ("walk", 1841, 2323)]
    for bad in ("a@5..3", "a@5, b@5", "a@1..10, b@10", "a@10, b@3"):
        with pytest.raises(ValueError, match="section labels"):
            bench.labelled_sections(bad, 100)


def test_frames_in_no_section_count_in_the_span_but_in_no_section() -> None:
    bench = _load()
    flat04 = bench.labelled_sections(FLAT04, 2428)
    # 1650…1849 (200 frames): the jog holds 63 (a quarter is 50), the gap 129, the walk 8: the jog only
    assert _spans(bench.section_reference(flat04, (1650, 1849))) == [("jog", 86, 1712)]
    # 1700…1859: jog 13, walk 18 of 160 (a quarter, 40): none holds one, so every section touched
    assert _spans(bench.section_reference(flat04, (1700, 1859))) == [("jog", 86, 1712), ("walk", 1842, 2427)]
    # wholly in the gap, or before the stand's written start: no section
    for gap in ((1713, 1841), (0, 0)):
        with pytest.raises(ValueError, match="lies in no section"):
            bench.section_reference(flat04, gap)
