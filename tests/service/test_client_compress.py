"""``CadenceClient(..., compress=False)`` asks a real server for uncompressed
answers (``Accept-Encoding: identity``); the default keeps httpx's gzip."""

from __future__ import annotations

import asyncio
from pathlib import Path

import httpx
import pytest

from service.client import AsyncCadenceClient, CadenceClient
from tests.service.test_client import server_url, walk_file  # noqa: F401  (the live-server fixtures)


def _encodings(server: str) -> tuple[httpx.Client, list[str]]:
    seen: list[str] = []
    http = httpx.Client(base_url=server, timeout=60,
                        event_hooks={"response": [lambda r: seen.append(r.headers.get("content-encoding", "identity"))]})
    return http, seen


@pytest.mark.parametrize(("compress", "expected"), [(True, "gzip"), (False, "identity")])
def test_compress_sets_what_the_server_sends(server_url: str, walk_file: Path,  # noqa: F811
                                             compress: bool, expected: str) -> None:
    http, seen = _encodings(server_url)
    with http, CadenceClient(http_client=http, compress=compress) as cadence:
        answer = cadence.retime(bvh=walk_file.read_bytes(), factor=2)  # about 0.2 MB of JSON: past gzip_min_bytes
        assert len(answer["motion"]["data"][0]) == 240
    assert seen == [expected]


def test_compress_false_on_a_client_it_makes_and_the_async_one(server_url: str) -> None:  # noqa: F811
    with CadenceClient(server_url, compress=False) as cadence:
        assert cadence._http.headers["Accept-Encoding"] == "identity"
    with CadenceClient(server_url) as cadence:
        assert "gzip" in cadence._http.headers["Accept-Encoding"]
    async_client = AsyncCadenceClient(server_url, compress=False)
    assert async_client._http.headers["Accept-Encoding"] == "identity"
    asyncio.run(async_client._http.aclose())
