"""Bad input is named where it is, in the house's words (issue 14, user walkthrough 10):
a JSON body that is not UTF-8 names the byte's line and column (1-based, as a BVH
parse error does) and its byte offset, on every route that reads JSON; a BVH or
JSON motion's frames are counted from 0 in every message, which says so."""

from __future__ import annotations

import re
from typing import Any

import pytest

from tests.service.conftest import assert_problem

# A JSON body whose 30th character on line 2 is the Latin-1 byte 0xE9 (an "é" not sent as UTF-8).
NOT_UTF8 = b'{"operation": "retime",\n "params": {"motion_id": "caf\xe9", "factor": 2}}'
BAD_AT = NOT_UTF8.index(b"\xe9")


@pytest.mark.parametrize("path", ["/v1/retime", "/v1/motions", "/v1/jobs"])
def test_a_json_body_that_is_not_utf8_names_the_bytes_place(client: Any, path: str) -> None:
    problem = assert_problem(client.post(path, content=NOT_UTF8, headers={"Content-Type": "application/json"}),
                             400)
    assert problem["type"] == "urn:cadence:problem:malformed-json"
    assert (problem["line"], problem["column"], problem["byte_offset"]) == (2, 30, BAD_AT)
    assert "line 2, column 30: byte 0xE9 (byte offset 53) is not UTF-8" in problem["detail"]
    assert "char 0" not in problem["detail"] and "surrogates" not in problem["detail"]


def test_an_uploaded_json_file_that_is_not_utf8_names_the_file_and_the_place(client: Any) -> None:
    raw = b'{\n  "channels": ["H\xc3\xa9ps_\xffX"]}'  # a good "é", then a byte that is no UTF-8 at all
    problem = assert_problem(client.post("/v1/retime", files={"file": ("m.json", raw, "application/json")},
                                         data={"factor": "2"}), 400)
    assert (problem["line"], problem["column"]) == (2, 22)  # characters, not bytes: "é" is one
    assert problem["detail"].startswith("the file m.json is not valid JSON: line 2, column 22: byte 0xFF")


@pytest.mark.parametrize("path", ["/v1/retime", "/v1/motions", "/v1/jobs"])
def test_a_json_syntax_error_says_its_line_and_column_the_same_way(client: Any, path: str) -> None:
    """On every route (POST /v1/jobs answered 422 "35: JSON decode error", FastAPI's words)."""
    problem = assert_problem(client.post(path, content=b'{"factor": 2,\n "loop": tru}',
                                         headers={"Content-Type": "application/json"}), 400)
    assert problem["type"] == "urn:cadence:problem:malformed-json"
    assert (problem["line"], problem["column"]) == (2, 10)
    assert re.match(r"the request body is not valid JSON: line 2, column 10: ", problem["detail"])


def _walk_rows(walk_bvh: bytes) -> tuple[list[str], int]:
    lines = walk_bvh.decode().split("\n")
    return lines, next(k for k, line in enumerate(lines) if line.startswith("Frame Time")) + 1


@pytest.mark.parametrize("defect", ["a value too many", "nan"])
def test_a_bvh_rows_defect_names_its_frame_from_0_and_its_line(client: Any, walk_bvh: bytes, defect: str) -> None:
    """Frame 10 is the 11th row: a row of the wrong length and a NaN in it say the same frame."""
    lines, first = _walk_rows(walk_bvh)
    values = lines[first + 10].split()
    if defect == "nan":
        values[3] = "nan"
    else:
        values.append("1.0")
    lines[first + 10] = " ".join(values)
    problem = assert_problem(client.post("/v1/retime", files={"file": ("walk.bvh", "\n".join(lines).encode(),
                                                                       "application/x-bvh")},
                                         data={"factor": "2"}), 422)
    assert problem["line"] == first + 11  # the file's own line number, 1-based, is kept
    assert "frame 10 (0-based" in problem["detail"], problem["detail"]
    assert "row 11" not in problem["detail"]


def test_a_json_motions_bad_value_names_its_frame_from_0(client: Any, walk_json: dict[str, Any]) -> None:
    data = [list(row) for row in walk_json["data"]]
    data[2][10] = "1.5"
    problem = assert_problem(client.post("/v1/retime", json={"motion": {**walk_json, "data": data}, "factor": 2}),
                             422)
    assert "data[2][10] (channel 2, frame 10, 0-based) must be a number" in problem["detail"]
