"""A motion operation's answer is JSON or BVH by ``Accept``, so it says ``Vary:
Accept`` (h-user11: a ``POST /v1/retime`` JSON answer said ``Vary:
Accept-Encoding`` only, where ``GET /v1/motions/{id}`` says both)."""

from __future__ import annotations

import pytest

from motioncore import format_bvh, motion_to_json
from tests.service.conftest import walk_motion

WALK = walk_motion(120)


def _vary(response) -> list[str]:
    return [v.strip().lower() for v in response.headers.get("vary", "").split(",") if v.strip()]


@pytest.mark.parametrize("accept", ["application/json", "application/x-bvh"])
@pytest.mark.parametrize("path, body", [("/v1/retime", {"factor": 2.0}), ("/v1/filter", {"filter": "texture_gain",
                                                                                          "gain": 0.5})])
def test_a_motion_answer_varies_on_accept_and_on_accept_encoding(client, accept, path, body):
    r = client.post(path, json={"motion": motion_to_json(WALK), **body},
                    headers={"Accept": accept, "Accept-Encoding": "gzip"})
    assert r.status_code == 200, r.text[:300]
    assert r.headers["content-type"].startswith(accept)
    assert "accept" in _vary(r) and "accept-encoding" in _vary(r), r.headers.get("vary")
    assert len(_vary(r)) == len(set(_vary(r)))  # each once


def test_a_multipart_retime_says_vary_accept_too(client):
    r = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(WALK))}, data={"factor": "2"})
    assert r.status_code == 200 and "accept" in _vary(r)
