"""Every corpus file reads, matches MANIFEST.tsv, and round-trips (skipped without the corpus)."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from motioncore import BVHWarning, format_bvh, motion_from_json, motion_to_json, parse_bvh, read_bvh
from tests.conftest import corpus_manifest

ROWS = corpus_manifest()
pytestmark = pytest.mark.corpus


def _id(row):
    return row["local_file"]


def test_the_corpus_has_28_files(corpus_dir):
    assert len(ROWS) == 28


@pytest.mark.parametrize("row", ROWS, ids=_id)
def test_corpus_file_reads_as_the_manifest_says(corpus_dir, row):
    with warnings.catch_warnings():
        warnings.simplefilter("error", BVHWarning)  # every corpus file's Frames: is right
        m = read_bvh(corpus_dir / row["local_file"])
    assert m.n_frames == int(row["frames"])
    assert m.frame_time == float(row["frame_time"])  # exactly as written
    assert m.skeleton.n_joints == int(row["joints"])
    assert m.skeleton.n_end_sites == int(row["end_sites"])
    assert m.n_channels == int(row["channels"])
    # "PZYXx1;ZYXx30": the rotation orders (P = with positions) and their counts
    seen: dict[str, int] = {}
    for j in m.skeleton.joints:
        if j.channels:
            key = ("P" if j.position_channels else "") + j.rotation_order
            seen[key] = seen.get(key, 0) + 1
    expected = {k: int(n) for k, n in (part.split("x") for part in row["channel_orders(P=has position; count)"].split(";"))}
    assert seen == expected


def _close(a: np.ndarray, b: np.ndarray, decimals: int) -> None:
    # 1e-6 relative to each value, with half a unit of the written decimal as
    # the floor (a value written as 0.000000 cannot keep 1e-14 relative).
    np.testing.assert_allclose(a, b, rtol=1e-6, atol=0.5 * 10.0**-decimals + 1e-12)


@pytest.mark.parametrize("row", ROWS, ids=_id)
def test_corpus_file_round_trips(corpus_dir, row):
    m = read_bvh(corpus_dir / row["local_file"])
    back = parse_bvh(format_bvh(m))
    assert back.skeleton == m.skeleton and back.channels == m.channels and back.frame_time == m.frame_time
    _close(back.data, m.data, 6)
    exact = parse_bvh(format_bvh(m, precision=None))
    np.testing.assert_array_equal(exact.data, m.data)
    if m.source_precision is not None:  # the source's own decimals lose nothing
        np.testing.assert_array_equal(parse_bvh(format_bvh(m, precision="source")).data, m.data)
    via_json = motion_from_json(json.loads(json.dumps(motion_to_json(m))))
    np.testing.assert_array_equal(via_json.data, m.data)
    assert via_json.skeleton == m.skeleton and via_json.frame_time == m.frame_time
