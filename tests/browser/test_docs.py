"""/docs in a real browser: Swagger UI renders the API from local files (no CDN)."""

from __future__ import annotations

import httpx
import pytest

pytestmark = pytest.mark.browser


def test_docs_render_every_endpoint_without_leaving_the_server(page, server, screenshot):
    requested_hosts: set[str] = set()
    page.on("request", lambda r: requested_hosts.add(httpx.URL(r.url).host))
    page.goto("/docs")
    # Swagger UI draws one .opblock per operation once it has read /openapi.json.
    page.wait_for_selector(".opblock", timeout=30_000)
    shown = page.locator(".opblock").count()
    paths = httpx.get(f"{server}/openapi.json").json()["paths"]
    expected = sum(1 for ops in paths.values() for m in ops if m in {"get", "post", "put", "delete", "patch"})
    assert shown == expected
    assert page.locator(".opblock-summary-path", has_text="/v1/retime").count() >= 1
    assert requested_hosts == {"127.0.0.1"}, f"the docs page fetched from {requested_hosts}"
    assert not page.console_errors, page.console_errors
    screenshot(page, "docs")
