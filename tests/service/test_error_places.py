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


def test_a_json_syntax_error_says_its_line_and_column_the_same_way(client: Any) -> None:
    problem = assert_problem(client.post("/v1/retime", content=b'{"factor": 2,\n "loop": tru}',
                                         headers={"Content-Type": "application/json"}), 400)
    assert (problem["line"], problem["column"]) == (2, 10)
    assert re.match(r"the request body is not valid JSON: line 2, column 10: ", problem["detail"])
