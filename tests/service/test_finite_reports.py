"""Skeleton offsets are bounded as samples are, and no report says nan or inf.

An OFFSET of 1e300 used to be stored and retimed; forward kinematics then
overflowed and ``report.notes`` read "they move at nan of their fast speed".
Now the BVH parser refuses it naming the line, the JSON form naming the field,
and offsets at the bound (±VALUE_LIMIT) give finite words and numbers in every
operation's answer.

The words are the core's own: a figure that is undefined on a degenerate clip
is said where it is formatted (a still clip's planted share: "no foot stays
near the ground"). The service's regex guard over every report string
(``finite_words``, "[no finite figure]") is gone: with it replaced by a
recorder, nothing reached it (this file's tests, 143 requests on degenerate
clips, 137 corpus retimes), and the degenerate clips below check the core's
words directly.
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
from service.operations import OPERATIONS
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
            assert not NON_FINITE_WORD.search(value), (where, value)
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


def _degenerate(name: str) -> Motion:
    walk = walk_motion(240)
    d = np.array(walk.data, copy=True)
    if name == "zeros":
        d[:] = 0.0
    elif name == "root still":
        d[:3] = d[:3, :1]
    elif name == "noise":
        d = np.random.default_rng(1).normal(0.0, 50.0, d.shape)
    elif name == "two frames":
        d = d[:, :2]
    elif name == "one frame":
        d = d[:, :1]
    return Motion(d, walk.channels, walk.frame_time, walk.skeleton)


@pytest.mark.parametrize("name", ["zeros", "root still", "noise", "two frames", "one frame"])
def test_degenerate_clips_report_words_not_nan(name):
    """Each figure the core words is finite or said in words, on clips where a
    speed, a spread or a cycle is 0 or absent (no guard rewrites them)."""
    motion = _degenerate(name)
    for params in ({"factor": 2.0}, {"factor": 2.0, "loop": True, "fps": 24}, {"factor": 3.0, "method": "reparam"},
                   {"factor": 1.5, "method": "resample"}):
        report = OPERATIONS["retime"].execute(dict(params), store=None, progress=lambda p: None,
                                              motion=motion).fields["report"]
        for where, value in _leaves(report, "report"):
            assert not (isinstance(value, str) and NON_FINITE_WORD.search(value)), (name, params, where, value)
