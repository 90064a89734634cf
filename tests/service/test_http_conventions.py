"""HTTP conventions through the app (TestClient, lifespan on): 405 + Allow, CORS,
gzip with ETag/304/HEAD/BVH, API keys, Prefer: wait, the exposure warning."""

from __future__ import annotations

import gzip
import logging
import time
from typing import Any

import orjson
import pytest

from motioncore import motion_to_json, parse_bvh
from service.http_conventions import ExposureWarningMiddleware, network_exposure_warning
from service.settings import Settings
from tests.service.conftest import assert_problem, walk_motion

JSON = {"Content-Type": "application/json"}


def _upload(client: Any, n_frames: int = 600, headers: dict[str, str] | None = None) -> str:
    r = client.post("/v1/motions", content=orjson.dumps(motion_to_json(walk_motion(n_frames))),
                    headers={**JSON, **(headers or {})})
    assert r.status_code in (200, 201), r.text
    return r.json()["id"]


# -- 405 ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("method", "path", "allow"), [
    ("GET", "/v1/retime", "POST"),
    ("PUT", "/v1/motions", "GET, HEAD, POST"),
    ("PATCH", "/v1/motions/abc", "GET, HEAD, DELETE"),
    ("DELETE", "/v1/jobs", "GET, HEAD, POST"),
    ("POST", "/v1/jobs/abc/result", "GET, HEAD"),
    ("POST", "/healthz", "GET, HEAD"),
    ("POST", "/index.html", "GET, HEAD"),  # a file of the page
])
def test_a_wrong_method_is_405_with_the_paths_allow(client: Any, method: str, path: str, allow: str) -> None:
    r = client.request(method, path)
    problem = assert_problem(r, 405)
    assert r.headers["allow"] == allow
    assert problem["title"] == "Method Not Allowed"


def test_an_unknown_path_is_404_whatever_the_method(client: Any) -> None:
    for method in ("GET", "POST", "DELETE"):
        assert_problem(client.request(method, "/v1/no-such-thing"), 404)
    assert client.get("/").status_code == 200  # the page is still served


def test_head_of_a_route_is_still_its_get(client: Any) -> None:
    r = client.head("/healthz")
    assert r.status_code == 200 and r.content == b""


# -- CORS ----------------------------------------------------------------------------------


def test_a_wildcard_origin_does_not_open_a_private_server(make_client: Any) -> None:
    with make_client(cors_origins=["*"]) as client:
        pre = client.options("/v1/retime", headers={
            "Origin": "https://any.example", "Access-Control-Request-Method": "POST",
            "Access-Control-Request-Private-Network": "true"})
        assert pre.status_code == 400 and "access-control-allow-private-network" not in pre.headers
        assert pre.headers["content-type"].startswith("application/problem+json")


def test_cors_preflight_and_answers_for_a_configured_origin(make_client: Any) -> None:
    origin = "https://tools.example"
    with make_client(cors_origins=[origin]) as client:
        pre = client.options("/v1/retime", headers={
            "Origin": origin, "Access-Control-Request-Method": "POST",
            "Access-Control-Request-Headers": "authorization, content-type, prefer"})
        assert pre.status_code == 200
        assert pre.headers["access-control-allow-origin"] == origin
        assert "POST" in pre.headers["access-control-allow-methods"]
        allowed = pre.headers["access-control-allow-headers"].lower()
        assert {"authorization", "content-type", "prefer"} <= {h.strip() for h in allowed.split(",")}

        r = client.post("/v1/jobs", json={"operation": "cycles", "params": {"motion_id": _upload(client)}},
                        headers={"Origin": origin})
        assert r.status_code == 202
        assert r.headers["access-control-allow-origin"] == origin
        assert "location" in r.headers["access-control-expose-headers"].lower()

        private = client.options("/v1/retime", headers={
            "Origin": origin, "Access-Control-Request-Method": "POST",
            "Access-Control-Request-Private-Network": "true"})
        assert private.status_code == 200, private.text  # was 400 "Disallowed CORS private-network"
        assert private.headers["access-control-allow-private-network"] == "true"

        other = client.options("/v1/retime", headers={"Origin": "https://elsewhere.example",
                                                      "Access-Control-Request-Method": "POST"})
        assert "access-control-allow-origin" not in other.headers
        assert "access-control-allow-origin" not in client.get("/healthz", headers={"Origin": "https://x.example"}).headers


def test_no_cors_headers_by_default(client: Any) -> None:
    r = client.get("/healthz", headers={"Origin": "https://tools.example"})
    assert "access-control-allow-origin" not in r.headers
    assert_problem(client.options("/v1/retime", headers={"Origin": "https://tools.example",
                                                         "Access-Control-Request-Method": "POST"}), 405)


def test_cors_origins_read_a_comma_separated_environment_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CADENCE_CORS_ORIGINS", "https://a.example, https://b.example")
    monkeypatch.setenv("CADENCE_API_KEYS", "k1,k2")
    settings = Settings()
    assert settings.cors_origins == ["https://a.example", "https://b.example"]
    assert settings.api_keys == ["k1", "k2"]
    assert "k1" not in repr(settings)  # keys never reach a log line


# -- compression ----------------------------------------------------------------------------


def test_large_json_is_gzipped_and_its_etag_weakened_and_304_still_works(client: Any) -> None:
    motion_id = _upload(client)
    plain = client.get(f"/v1/motions/{motion_id}", headers={"Accept-Encoding": "identity"})
    assert "content-encoding" not in plain.headers and len(plain.content) > 100_000
    strong = plain.headers["etag"]
    assert not strong.startswith("W/")

    raw = client.get(f"/v1/motions/{motion_id}", headers={"Accept-Encoding": "gzip"}, extensions={})
    assert raw.headers["content-encoding"] == "gzip"
    assert "accept-encoding" in raw.headers["vary"].lower() and "accept" in raw.headers["vary"].lower()
    assert raw.json() == plain.json()  # httpx decoded it; the bytes on the wire were smaller:
    assert int(raw.headers["content-length"]) < len(plain.content) / 2
    weak = raw.headers["etag"]
    assert weak == f"W/{strong}"

    # A cache that kept the compressed answer revalidates with the weak tag: 304.
    again = client.get(f"/v1/motions/{motion_id}", headers={"Accept-Encoding": "gzip", "If-None-Match": weak})
    assert again.status_code == 304 and again.content == b""
    assert client.get(f"/v1/motions/{motion_id}", headers={"If-None-Match": strong}).status_code == 304

    head = client.head(f"/v1/motions/{motion_id}", headers={"Accept-Encoding": "gzip"})
    assert head.status_code == 200 and head.content == b""
    assert head.headers["content-encoding"] == "gzip"
    assert head.headers["content-length"] == raw.headers["content-length"]


def test_small_answers_and_clients_without_gzip_are_left_alone(client: Any) -> None:
    r = client.get("/healthz", headers={"Accept-Encoding": "gzip"})
    assert "content-encoding" not in r.headers
    motion_id = _upload(client)
    r = client.get(f"/v1/motions/{motion_id}", headers={"Accept-Encoding": "br"})
    assert "content-encoding" not in r.headers
    # q=0 means "not acceptable" (RFC 9110 §12.5.3), though the word gzip is there (h-user11)
    for refused in ("gzip;q=0", "br, gzip; q=0.0", "gzip;q=0, identity"):
        r = client.get(f"/v1/motions/{motion_id}", headers={"Accept-Encoding": refused})
        assert "content-encoding" not in r.headers, refused
        assert r.status_code == 200 and r.json()["channels"]
    r = client.get(f"/v1/motions/{motion_id}", headers={"Accept-Encoding": "br;q=1, gzip;q=0.5"})
    assert r.headers["content-encoding"] == "gzip"


def test_accepts_gzip_reads_q_values() -> None:
    from service.http_conventions import accepts_gzip

    assert accepts_gzip("gzip") and accepts_gzip("deflate, gzip;q=0.1") and accepts_gzip("X-GZIP")
    assert not accepts_gzip("gzip;q=0") and not accepts_gzip("gzip;q=0.000") and not accepts_gzip("gzip;q=abc")
    assert not accepts_gzip("") and not accepts_gzip("*") and not accepts_gzip("identity, br")


def test_bvh_download_gzipped_is_the_same_bvh(client: Any) -> None:
    motion_id = _upload(client)
    plain = client.get(f"/v1/motions/{motion_id}", headers={"Accept": "application/x-bvh",
                                                             "Accept-Encoding": "identity"})
    zipped = client.get(f"/v1/motions/{motion_id}", headers={"Accept": "application/x-bvh",
                                                              "Accept-Encoding": "gzip"})
    assert zipped.headers["content-encoding"] == "gzip"
    assert zipped.headers["content-type"].startswith("application/x-bvh")
    assert zipped.headers["content-disposition"] == plain.headers["content-disposition"]
    assert zipped.text == plain.text and parse_bvh(zipped.text).n_frames == 600


def test_gzip_level_zero_turns_compression_off(make_client: Any) -> None:
    with make_client(gzip_level=0) as client:
        r = client.get(f"/v1/motions/{_upload(client)}", headers={"Accept-Encoding": "gzip"})
        assert "content-encoding" not in r.headers


def test_the_wire_bytes_are_gzip(client: Any) -> None:
    motion_id = _upload(client)
    with client.stream("GET", f"/v1/motions/{motion_id}", headers={"Accept-Encoding": "gzip"}) as r:
        wire = b"".join(r.iter_raw())
    assert orjson.loads(gzip.decompress(wire))["channels"]


# -- API keys -----------------------------------------------------------------------------------


def test_api_keys_guard_v1_and_leave_health_page_and_docs_open(make_client: Any) -> None:
    with make_client(api_keys=["alpha-key", "beta-key"]) as client:
        missing = client.get("/v1/motions")
        problem = assert_problem(missing, 401)
        assert "Authorization: Bearer" in problem["detail"] and "CADENCE_API_KEYS" in problem["detail"]
        assert missing.headers["www-authenticate"] == 'Bearer realm="cadence"'

        wrong = client.get("/v1/motions", headers={"Authorization": "Bearer gamma-key"})
        assert_problem(wrong, 401)
        assert 'error="invalid_token"' in wrong.headers["www-authenticate"]
        assert_problem(client.get("/v1/motions", headers={"Authorization": "Basic alpha-key"}), 401)
        assert_problem(client.post("/v1/retime", json={}), 401)  # before the body is read

        for key in ("alpha-key", "beta-key"):
            assert client.get("/v1/motions", headers={"Authorization": f"Bearer {key}"}).status_code == 200
        for path in ("/healthz", "/readyz", "/", "/docs", "/openapi.json"):
            assert client.get(path).status_code == 200, path


def test_without_keys_the_api_is_open(client: Any) -> None:
    assert client.get("/v1/motions").status_code == 200


def test_a_401_carries_cors_headers_so_the_page_can_read_it(make_client: Any) -> None:
    origin = "https://tools.example"
    with make_client(api_keys=["k"], cors_origins=[origin]) as client:
        pre = client.options("/v1/motions", headers={"Origin": origin, "Access-Control-Request-Method": "GET",
                                                     "Access-Control-Request-Headers": "authorization"})
        assert pre.status_code == 200  # preflights carry no key
        r = client.get("/v1/motions", headers={"Origin": origin})
        assert r.status_code == 401 and r.headers["access-control-allow-origin"] == origin


@pytest.mark.parametrize(("host", "warns"), [
    ("127.0.0.1", False), ("localhost", False), ("::1", False), ("[::1]", False),
    ("0.0.0.0", True), ("::", True), ("192.168.1.20", True), ("cadence.internal", True),
])
def test_exposure_warning_names_non_loopback_hosts_without_keys(host: str, warns: bool, tmp_path: Any) -> None:
    warning = network_exposure_warning(host, Settings(data_dir=tmp_path))
    assert (warning is not None) == warns
    if warns:
        assert host in warning and "CADENCE_API_KEYS" in warning
    assert network_exposure_warning(host, Settings(data_dir=tmp_path, api_keys=["k"])) is None


def test_the_app_warns_at_startup_when_its_host_is_exposed(make_client: Any,
                                                          caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="cadence.api"):
        with make_client(host="0.0.0.0"):
            pass
    assert any("0.0.0.0 without API keys" in r.getMessage() for r in caplog.records)


# -- Prefer: wait ---------------------------------------------------------------------------------


def test_prefer_wait_holds_until_the_job_ends(make_client: Any) -> None:
    with make_client(workers=1) as client:
        motion_id = _upload(client, 120)
        job = client.post("/v1/jobs", json={"operation": "cycles", "params": {"motion_id": motion_id}}).json()
        r = client.get(f"/v1/jobs/{job['id']}", headers={"Prefer": "wait=30"})
        assert r.status_code == 200
        assert r.json()["status"] == "succeeded"  # one request, no polling loop
        assert r.headers["preference-applied"] == "wait=30"
        assert "preference-applied" not in client.get(f"/v1/jobs/{job['id']}").headers


@pytest.mark.embedded_only  # workers=0 stops the in-process queue's workers; Celery's run elsewhere
def test_prefer_wait_gives_up_after_n_seconds_and_is_bounded(make_client: Any) -> None:
    # No workers: the job stays queued, so the hold runs to its end.
    with make_client(workers=0, max_wait_s=0.5) as client:
        job = client.post("/v1/jobs", json={"operation": "cycles",
                                            "params": {"motion_id": _upload(client, 120)}}).json()
        start = time.monotonic()
        r = client.get(f"/v1/jobs/{job['id']}", headers={"Prefer": "wait=0.2"})
        held = time.monotonic() - start
        assert r.json()["status"] == "queued" and r.headers["preference-applied"] == "wait=0.2"
        assert 0.2 <= held < 5

        start = time.monotonic()
        r = client.get(f"/v1/jobs/{job['id']}", headers={"Prefer": "respond-async, wait=3600"})
        held = time.monotonic() - start
        assert r.headers["preference-applied"] == "wait=0.5"  # CADENCE_MAX_WAIT_S
        assert 0.5 <= held < 5
        assert_problem(client.get("/v1/jobs/nope", headers={"Prefer": "wait=5"}), 404)


def test_the_first_request_through_a_non_loopback_address_warns_once(caplog: pytest.LogCaptureFixture) -> None:
    import asyncio

    calls: list[str] = []

    async def app(scope: Any, receive: Any, send: Any) -> None:
        calls.append(scope["path"])

    middleware = ExposureWarningMiddleware(app)

    async def request(server: str) -> None:
        await middleware({"type": "http", "path": "/v1/motions", "server": (server, 8000),
                          "client": ("203.0.113.9", 5000)}, None, None)

    with caplog.at_level(logging.WARNING, logger="cadence.api"):
        for server in ("127.0.0.1", "::1", "testserver"):
            asyncio.run(request(server))
        assert not caplog.records
        asyncio.run(request("192.168.1.20"))
        asyncio.run(request("192.168.1.20"))
    warnings = [r.getMessage() for r in caplog.records]
    assert len(warnings) == 1 and "203.0.113.9" in warnings[0] and "CADENCE_API_KEYS" in warnings[0]
    assert len(calls) == 5  # every request still went through


def test_allow_counts_a_prefix_given_at_include_router() -> None:
    """A router included with ``prefix=`` (FastAPI includes it lazily: its
    routes' own paths lack the prefix) still gives the path's true ``Allow``."""
    from fastapi import APIRouter, FastAPI

    from service.http_conventions import allowed_methods

    things = APIRouter()
    things.add_api_route("/things/{thing_id}", lambda thing_id: {}, methods=["GET"])
    things.add_api_route("/things/{thing_id}", lambda thing_id: None, methods=["DELETE"])
    nested = APIRouter(prefix="/v2")
    nested.add_api_route("/jobs", lambda: None, methods=["POST"])
    things.include_router(nested, prefix="/nested")
    app = FastAPI()
    app.include_router(things, prefix="/api")

    def allow(path: str) -> list[str]:
        scope = {"type": "http", "path": path, "method": "PUT", "root_path": "", "query_string": b"", "headers": []}
        return sorted(allowed_methods(app.router, scope))

    assert allow("/api/things/1") == ["DELETE", "GET", "HEAD"]
    assert allow("/api/nested/v2/jobs") == ["POST"]
    assert allow("/things/1") == [] and allow("/nested/v2/jobs") == []
