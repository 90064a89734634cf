"""Issue 14's HTTP corners, through the app: a true Allow where a literal path
shares its parent with a parameter route, CORS refusals as problem+json, the
parser's warnings on a BVH answer, one download name, a long upload name."""

from __future__ import annotations

import json
from typing import Any

from motioncore import format_bvh
from tests.service.conftest import assert_problem, walk_motion


def test_allow_on_a_literal_path_is_what_it_answers(client: Any) -> None:
    allow = assert_problem(client.post("/v1/jobs/operations"), 405)
    r = client.post("/v1/jobs/operations")
    assert r.headers["Allow"] == "GET, HEAD"
    for method in ("DELETE", "PUT", "PATCH"):
        r = client.request(method, "/v1/jobs/operations")
        assert_problem(r, 405)
        assert r.headers["Allow"] == "GET, HEAD", method
    assert client.get("/v1/jobs/operations").status_code == 200
    assert allow["status"] == 405
    # a job id is still its own resource: DELETE there is the cancel (404 for none)
    assert assert_problem(client.delete("/v1/jobs/nope"), 404)["detail"] == "no job with id 'nope'"
    r = client.post("/v1/jobs/nope")
    assert_problem(r, 405)
    assert r.headers["Allow"] == "GET, HEAD, DELETE"


def test_a_refused_cors_preflight_is_problem_json_naming_what(make_client: Any) -> None:
    origin = "https://tools.example"
    with make_client(cors_origins=[origin]) as client:
        r = client.options("/v1/retime", headers={"Origin": "https://elsewhere.example",
                                                  "Access-Control-Request-Method": "POST"})
        detail = assert_problem(r, 400)["detail"]
        assert "origin 'https://elsewhere.example'" in detail and "CADENCE_CORS_ORIGINS" in detail
        r = client.options("/v1/retime", headers={"Origin": origin, "Access-Control-Request-Method": "PUT"})
        detail = assert_problem(r, 400)["detail"]
        assert "method PUT" in detail and "origin" not in detail.split(":", 1)[1]
        assert r.headers["access-control-allow-origin"] == origin  # the browser can read the refusal
        r = client.options("/v1/retime", headers={"Origin": origin, "Access-Control-Request-Method": "POST",
                                                  "Access-Control-Request-Headers": "x-secret"})
        assert "x-secret" in assert_problem(r, 400)["detail"]
        ok = client.options("/v1/retime", headers={"Origin": origin, "Access-Control-Request-Method": "POST"})
        assert ok.status_code == 200


def test_a_bvh_answer_carries_the_parsers_warnings_in_a_header(client: Any) -> None:
    text = format_bvh(walk_motion(60)).replace("Frames: 60", "Frames: 70")
    as_json = client.post("/v1/retime", files={"file": ("walk.bvh", text)}, data={"factor": "1.5"})
    assert as_json.status_code == 200 and as_json.json()["warnings"], as_json.text[:300]
    r = client.post("/v1/retime", files={"file": ("walk.bvh", text)}, data={"factor": "1.5"},
                    headers={"Accept": "application/x-bvh"})
    assert r.status_code == 200 and r.text.startswith("HIERARCHY")
    assert json.loads(r.headers["Cadence-Warnings"]) == as_json.json()["warnings"]
    clean = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(walk_motion(60)))},
                        data={"factor": "1.5"}, headers={"Accept": "application/x-bvh"})
    assert "cadence-warnings" not in clean.headers


def test_the_download_is_named_as_the_page_and_the_batch_name_it(client: Any) -> None:
    r = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(walk_motion(60)))},
                    data={"factor": "1.5"}, headers={"Accept": "application/x-bvh"})
    assert r.headers["content-disposition"] == 'attachment; filename="walk_retimed.bvh"'
    r = client.post("/v1/filter", files={"file": ("walk.bvh", format_bvh(walk_motion(60)))},
                    data={"filter": "texture_gain", "gain": "0.5"}, headers={"Accept": "application/x-bvh"})
    assert r.status_code == 200, r.text[:300]
    assert r.headers["content-disposition"] == 'attachment; filename="walk_filtered.bvh"'


def test_a_file_name_too_long_for_the_multipart_parser_is_named_as_the_cause(client: Any) -> None:
    r = client.post("/v1/retime", files={"file": ("x" * 5000 + ".bvh", format_bvh(walk_motion(60)))},
                    data={"factor": "1.5"})
    problem = assert_problem(r, 400)
    assert "header size" in problem["detail"] and "file name" in problem["detail"], problem
    assert problem["field"] == "file"


def test_a_multipart_body_cut_short_is_a_400_naming_its_missing_close(client: Any) -> None:
    """python-multipart reads a body without its close delimiter as a form
    without its last part; that was a 422 "send a motion" though a file part
    was sent."""
    whole = (b'--XX\r\nContent-Disposition: form-data; name="factor"\r\n\r\n1.5\r\n'
             b'--XX\r\nContent-Disposition: form-data; name="file"; filename="walk.bvh"\r\n\r\n'
             + format_bvh(walk_motion(60)).encode() + b"\r\n--XX--\r\n")
    headers = {"content-type": "multipart/form-data; boundary=XX"}
    assert client.post("/v1/retime", content=whole, headers=headers).status_code == 200
    assert client.post("/v1/retime", content=whole + b"an epilogue after the close", headers=headers
                       ).status_code == 200
    for cut in (whole[:-10], whole[: whole.index(b"MOTION")], b'--XX\r\nContent-Disposition: form-data; '
                b'name="file"; filename="a.bvh"\r\n\r\nHIERARCHY', b"--XX\r\nContent-Disp", b""):
        for path in ("/v1/retime", "/v1/motions"):
            problem = assert_problem(client.post(path, content=cut, headers=headers), 400)
            assert problem["type"].endswith("invalid-multipart"), problem
            assert "ends before its closing boundary ('--XX--')" in problem["detail"], problem
    assert client.get("/v1/motions").json()["total"] == 0
    # A closed body without a file is still "send a motion".
    problem = assert_problem(client.post("/v1/motions", content=b"--XX--\r\n", headers=headers), 422)
    assert "send a motion" in problem["detail"]
