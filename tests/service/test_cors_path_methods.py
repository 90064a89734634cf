"""A CORS preflight allows the methods of the path it asks about (issue 14
leftover): ``Access-Control-Allow-Methods`` is the set a 405's ``Allow`` gives
at that path, not every method of the app, and a method the path does not
take is refused, by name, as a problem."""

from __future__ import annotations

from typing import Any

import pytest

from tests.service.conftest import assert_problem

ORIGIN = "https://tools.example"


def _methods(value: str) -> list[str]:
    return [m.strip() for m in value.split(",")]


@pytest.fixture
def cors_client(make_client: Any) -> Any:
    with make_client(cors_origins=[ORIGIN]) as c:
        yield c


def _preflight(client: Any, path: str, method: str) -> Any:
    return client.options(path, headers={"Origin": ORIGIN, "Access-Control-Request-Method": method})


# (path, a method it takes, a method it does not take)
PATHS = [
    ("/v1/retime", "POST", "GET"),
    ("/v1/jobs/abc", "DELETE", "POST"),
    ("/v1/jobs/operations", "GET", "DELETE"),
    ("/v1/motions", "POST", "DELETE"),
    ("/v1/motions/abc", "GET", "POST"),
    ("/v1/motions/abc/release", "POST", "GET"),
    ("/healthz", "GET", "POST"),
]


@pytest.mark.parametrize("path, takes, refuses", PATHS)
def test_a_preflight_allows_what_the_paths_405_allows(cors_client, path, takes, refuses):
    allow = _methods(cors_client.request(refuses, path).headers["allow"])  # the 405's Allow
    assert takes in allow and refuses not in allow
    pre = _preflight(cors_client, path, takes)
    assert pre.status_code == 200, pre.text
    assert pre.headers["access-control-allow-origin"] == ORIGIN
    assert _methods(pre.headers["access-control-allow-methods"]) == allow


@pytest.mark.parametrize("path, takes, refuses", PATHS)
def test_a_preflight_for_a_method_the_path_does_not_take_is_refused_by_name(cors_client, path, takes, refuses):
    pre = _preflight(cors_client, path, refuses)
    body = assert_problem(pre, 400)
    assert f"method {refuses} is not one {path} allows" in body["detail"]
    assert takes in body["detail"]
    assert refuses not in _methods(pre.headers["access-control-allow-methods"])


def test_the_page_and_an_unknown_path_allow_get_and_head(cors_client):
    for path in ("/", "/no/such/page"):
        pre = _preflight(cors_client, path, "GET")
        assert pre.status_code == 200, pre.text
        assert _methods(pre.headers["access-control-allow-methods"]) == ["GET", "HEAD"]


def test_a_refused_origin_still_names_the_origin_and_the_paths_methods(cors_client):
    pre = cors_client.options("/v1/jobs/abc", headers={"Origin": "https://elsewhere.example",
                                                       "Access-Control-Request-Method": "DELETE"})
    body = assert_problem(pre, 400)
    assert "'https://elsewhere.example' is not one of CADENCE_CORS_ORIGINS" in body["detail"]
    assert "method" not in body["detail"]
    assert "access-control-allow-origin" not in pre.headers
