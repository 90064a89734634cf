"""``-F file=walk.bvh`` (curl without ``@``) sends the name as a text field:
the answer names the field and says it must be a file upload, where it said
"Extra inputs are not permitted" (issue 14 leftover)."""

from __future__ import annotations

import pytest

from tests.service.conftest import assert_problem

BOUNDARY = "cadenceboundary"


def _curl_form(**fields: str) -> tuple[bytes, dict[str, str]]:
    """A multipart body as ``curl -F name=value`` sends it: text parts, no filename."""
    parts = [f'--{BOUNDARY}\r\nContent-Disposition: form-data; name="{k}"\r\n\r\n{v}\r\n' for k, v in fields.items()]
    body = ("".join(parts) + f"--{BOUNDARY}--\r\n").encode()
    return body, {"Content-Type": f"multipart/form-data; boundary={BOUNDARY}"}


@pytest.mark.parametrize("path", ["/v1/retime", "/v1/cycles", "/v1/filter", "/v1/harmonics", "/v1/motions"])
def test_a_text_file_field_is_named_and_said_to_need_an_upload(client, path):
    body, headers = _curl_form(file="walk.bvh", factor="2")
    problem = assert_problem(client.post(path, content=body, headers=headers), 422)
    assert problem["field"] == "file"
    assert "'file' must be a file upload, not a text field" in problem["detail"]
    assert "'walk.bvh'" in problem["detail"] and "-F file=@walk.bvh" in problem["detail"]
    assert "Extra inputs" not in problem["detail"]


def test_an_urlencoded_file_field_says_the_same(client):
    r = client.post("/v1/retime", data={"file": "abc", "factor": "2"})  # curl -d file=abc
    assert r.request.headers["content-type"] == "application/x-www-form-urlencoded"
    problem = assert_problem(r, 422)
    assert problem["field"] == "file" and "must be a file upload" in problem["detail"]


def test_a_long_text_is_shown_cut(client):
    body, headers = _curl_form(file="x" * 5000)
    detail = assert_problem(client.post("/v1/retime", content=body, headers=headers), 422)["detail"]
    assert "'" + "x" * 40 + "'..." in detail and len(detail) < 300


def test_the_same_form_with_the_file_uploaded_still_retimes(client, walk_bvh):
    r = client.post("/v1/retime", files={"file": ("walk.bvh", walk_bvh, "application/x-bvh")}, data={"factor": "2"})
    assert r.status_code == 200, r.text[:300]
    assert r.json()["report"]["n_frames_out"] == 2 * r.json()["report"]["n_frames_in"]
