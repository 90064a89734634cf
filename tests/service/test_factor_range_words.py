"""Every factor outside the server's range gets the range's words (h-user11
defect 1). Before, the params model still capped ``factor`` at 1000: 2000 was
"Input should be less than or equal to 1000" against a contract of 8, 1000 was
a 3 GB memory refusal ("lower factor": the estimate ran before the range), and
NaN or infinity read as "≤ 1000" too. Through HTTP, multipart and JSON."""

from __future__ import annotations

import pytest

from motioncore import format_bvh, motion_to_json
from tests.service.conftest import assert_problem, walk_motion

WALK = walk_motion(120)


def _multipart(client, **fields):
    return client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(WALK))},
                       data={k: str(v) for k, v in fields.items()})


def _json(client, **fields):
    return client.post("/v1/retime", json={"motion": motion_to_json(WALK), **fields})


@pytest.mark.parametrize("send", [_multipart, _json])
@pytest.mark.parametrize("factor", [9, 999, 1000, 2000, 1e308])
def test_a_factor_above_the_range_is_told_the_servers_range(client, send, factor):
    body = assert_problem(send(client, factor=factor), 422)
    assert body.get("limit_name") == "factor_range", body
    assert "outside the factors this server accepts, [0.25, 8]" in body["detail"]
    assert "1000" not in body["detail"].replace(f"{factor:g}", "")


def test_the_range_is_the_configured_one(make_client):
    with make_client(max_factor=4.0, min_factor=0.5) as client:
        body = assert_problem(_multipart(client, factor=2000), 422)
        assert "[0.5, 4]" in body["detail"]


@pytest.mark.parametrize("send", [_multipart, _json])
@pytest.mark.parametrize("field, value", [("factor", "nan"), ("factor", "inf"), ("factor", "-Infinity"),
                                          ("duration_s", "nan"), ("fps", "nan")])
def test_nan_and_infinity_are_not_numbers_of_a_length(client, send, field, value):
    fields = {field: value} if field != "fps" else {"factor": 2, "fps": value}
    body = assert_problem(send(client, **fields), 422)
    text = str(body)
    assert field in text and "finite" in text, body
    assert "less than or equal" not in text
