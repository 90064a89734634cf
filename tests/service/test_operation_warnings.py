"""BVH parser warnings reach the client of an operation endpoint (multipart
``file``), as they reach the client of POST /v1/motions: in the JSON answer
as ``warnings``, and only when the parser warned."""

from __future__ import annotations

import re

import numpy as np
import pytest


def _lying_frames_count(walk_bvh: bytes) -> tuple[bytes, int]:
    """The walk's BVH with a ``Frames:`` line that overstates the rows by 7 (the rows win)."""
    n_rows = int(re.search(rb"Frames:\s*(\d+)", walk_bvh).group(1))
    return re.sub(rb"Frames:\s*\d+", b"Frames: %d" % (n_rows + 7), walk_bvh), n_rows


def test_retime_of_an_uploaded_file_answers_its_parser_warnings(client, walk_bvh):
    lying, n_rows = _lying_frames_count(walk_bvh)
    form = {"factor": "1.5"}
    r = client.post("/v1/retime", files={"file": ("walk.bvh", lying, "application/x-bvh")}, data=form)
    assert r.status_code == 200, r.text[:300]
    body = r.json()
    assert len(body["warnings"]) == 1
    assert f"Frames: {n_rows + 7}" in body["warnings"][0]
    # The rows won: the result is the clean file's, warnings aside.
    clean = client.post("/v1/retime", files={"file": ("walk.bvh", walk_bvh, "application/x-bvh")}, data=form)
    assert clean.status_code == 200 and "warnings" not in clean.json()
    assert body["report"]["n_frames_in"] == n_rows
    assert {k: v for k, v in body.items() if k != "warnings"} == clean.json()


def test_a_non_motion_result_carries_the_warnings_too(client, walk_bvh):
    lying, n_rows = _lying_frames_count(walk_bvh)
    r = client.post("/v1/cycles", files={"file": ("walk.bvh", lying, "application/x-bvh")},
                    data={"track": "false", "per_channel": "false"})
    assert r.status_code == 200, r.text[:300]
    body = r.json()
    assert body["n_frames"] == n_rows and np.isfinite(body["period_frames"])
    assert len(body["warnings"]) == 1 and f"Frames: {n_rows + 7}" in body["warnings"][0]


@pytest.mark.parametrize("how", ["inline", "stored"])
def test_no_warnings_key_without_an_uploaded_file(client, walk_json, walk_bvh, how):
    lying, _ = _lying_frames_count(walk_bvh)
    if how == "inline":
        source = {"motion": walk_json}
    else:  # stored from the lying file: the warning belonged to that upload only
        stored = client.post("/v1/motions", files={"file": ("walk.bvh", lying, "application/x-bvh")})
        assert stored.status_code == 201 and stored.json()["warnings"]
        source = {"motion_id": stored.json()["id"]}
    r = client.post("/v1/retime", json={**source, "factor": 2.0})
    assert r.status_code == 200, r.text[:300]
    assert "warnings" not in r.json()


def test_bvh_answer_of_a_warned_upload_is_still_the_motion(client, walk_bvh):
    lying, n_rows = _lying_frames_count(walk_bvh)
    r = client.post("/v1/retime", files={"file": ("walk.bvh", lying, "application/x-bvh")},
                    data={"factor": "2"}, headers={"Accept": "application/x-bvh"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/x-bvh")
    assert f"Frames: {2 * n_rows}" in r.text


def test_an_async_retime_of_a_warned_upload_says_so_in_its_202(client, walk_bvh):
    lying, n_rows = _lying_frames_count(walk_bvh)
    r = client.post("/v1/retime", files={"file": ("walk.bvh", lying, "application/x-bvh")},
                    data={"factor": "2"}, headers={"Prefer": "respond-async"})
    assert r.status_code == 202, r.text[:300]
    assert len(r.json()["warnings"]) == 1 and f"Frames: {n_rows + 7}" in r.json()["warnings"][0]
    clean = client.post("/v1/retime", files={"file": ("walk.bvh", walk_bvh, "application/x-bvh")},
                        data={"factor": "2"}, headers={"Prefer": "respond-async"})
    assert clean.status_code == 202 and "warnings" not in clean.json()
