"""Skeleton offsets are bounded as samples are, and no report says nan or inf.

An OFFSET of 1e300 used to be stored and retimed; forward kinematics then
overflowed and ``report.notes`` read "they move at nan of their fast speed".
Now the BVH parser refuses it naming the line, the JSON form naming the field,
and offsets at the bound (±VALUE_LIMIT) give finite words and numbers in every
operation's answer.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any, Iterator

import numpy as np
import pytest

from motioncore import Motion, Skeleton, format_bvh, motion_to_json
from motioncore.motion import VALUE_LIMIT
from service.operations import NO_FIGURE
from tests.service.conftest import assert_problem, walk_motion

NON_FINITE_WORD = re.compile(r"\b(?:nan|inf|infinity)\b", re.IGNORECASE)


def _scaled(motion: Motion, scale: float) -> Motion:
    """``motion`` with every offset (and End Site) times ``scale``."""
    def times(v: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        return None if v is None else (v[0] * scale, v[1] * scale, v[2] * scale)

    joints = tuple(dataclasses.replace(j, offset=times(j.offset), end_site=times(j.end_site))
                   for j in motion.skeleton.joints)
    return Motion(motion.data, motion.channels, motion.frame_time, Skeleton(joints))


def _leaves(value: Any, where: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, f"{where}[{i}]")
    else:
        yield where, value


def test_a_bvh_offset_of_1e300_is_refused_naming_its_line(client):
    text = format_bvh(walk_motion(120))
    lines = text.splitlines()
    row = next(i for i, line in enumerate(lines) if "OFFSET" in line and i > 3)  # the first joint under the root
    lines[row] = lines[row].split("OFFSET")[0] + "OFFSET 1e300 1e300 1e300"
    bad = ("\n".join(lines) + "\n").encode()
    for path, data in (("/v1/motions", {}), ("/v1/retime", {"factor": "2"})):
        body = assert_problem(client.post(path, files={"file": ("walk.bvh", bad)}, data=data), 422)
        assert body["line"] == row + 1, body
        assert "OFFSET" in body["detail"] and "1e300" in body["detail"] and f"{VALUE_LIMIT:g}" in body["detail"]
    assert client.get("/v1/motions").json()["total"] == 0


def test_a_json_offset_of_1e300_is_refused_naming_its_field(client):
    motion = motion_to_json(walk_motion(120))
    motion["skeleton"]["joints"][2]["end_site"] = [0.0, -1e300, 0.0]
    body = assert_problem(client.post("/v1/retime", json={"motion": motion, "factor": 2}), 422)
    assert body["field"] == "motion.skeleton.joints[2].end_site", body
    body = assert_problem(client.post("/v1/motions", json=motion), 422)
    assert body["field"].endswith("skeleton.joints[2].end_site"), body
    body = assert_problem(client.post("/v1/jobs", json={"operation": "retime",
                                                        "params": {"motion": motion, "factor": 2}}), 422)
    assert "skeleton.joints[2].end_site" in body["detail"] + str(body.get("field")), body


@pytest.mark.parametrize("method", ["auto", "harmonic", "resample", "reparam"])
def test_offsets_at_the_bound_give_finite_reports(client, method):
    walk = walk_motion(240)
    largest = max(abs(v) for j in walk.skeleton.joints for v in (*j.offset, *(j.end_site or ())))
    at_bound = _scaled(walk, VALUE_LIMIT / largest * (1 - 1e-12))  # (inside it after rounding)
    reports = {}
    for scale, motion in (("normal", walk), ("at the bound", at_bound)):
        r = client.post("/v1/retime", json={"motion": motion_to_json(motion), "factor": 2, "method": method})
        assert r.status_code == 200, (scale, r.text[:300])
        reports[scale] = dict(_leaves(r.json()["report"], "report"))
    normal, report = reports["normal"], reports["at the bound"]
    assert any(where.startswith("report.notes") for where in report), "the feet stage says what it did"
    for where, value in report.items():
        if isinstance(value, str):
            # A figure that was not finite reads NO_FIGURE (finite_words); none may be left.
            assert NO_FIGURE not in value and not NON_FINITE_WORD.search(value), (where, value)
        elif isinstance(value, float):
            assert math.isfinite(value), (where, value)
    # orjson writes a NaN as null: every number the clip at normal scale reports is a number here too.
    numbers = [where for where, value in normal.items()
               if isinstance(value, (int, float)) and not isinstance(value, bool)]
    assert numbers
    for where in numbers:
        assert where in report and report[where] is not None, (where, normal[where], report.get(where, "absent"))


def test_a_still_clip_reports_words_not_inf(client):
    """A clip whose feet never come near the ground for long (a held pose): the
    feet stage's planted share is undefined there (the core printed "inf");
    the answer says so in words: the core's own, what it found."""
    walk = walk_motion(240)
    still = walk.with_data(np.ones_like(walk.data) * 5.0)
    r = client.post("/v1/retime", json={"motion": motion_to_json(still), "factor": 2, "method": "resample"})
    assert r.status_code == 200, r.text[:300]
    notes = r.json()["report"]["notes"]
    assert any("no foot stays near the ground for 6 frames" in note for note in notes), notes
    for where, value in _leaves(r.json()["report"], "report"):
        assert not (isinstance(value, str) and NON_FINITE_WORD.search(value)), (where, value)


def test_finite_words_keeps_words_that_start_like_a_figure():
    from service.operations import finite_words

    said = finite_words({"notes": ["moves at inf of", "nan", "-inf x", "info: inflection, nano 1e-5, NaN."],
                         "n": float("nan")})
    assert said["notes"] == [f"moves at {NO_FIGURE} of", NO_FIGURE, f"{NO_FIGURE} x",
                             f"info: inflection, nano 1e-5, {NO_FIGURE}."]
    assert math.isnan(said["n"])  # numbers are left to the JSON encoder (null)
