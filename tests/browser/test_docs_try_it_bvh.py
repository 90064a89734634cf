"""Swagger UI's "Try it out" on the multipart retime with a real-sized clip
(h-user11 defect 10: the README's walk x2 answered 1.6 MB of JSON, which
Swagger UI took ~80 s to draw, the page frozen). The operation's description
says to set the response media type to application/x-bvh; done so, the
answer is a BVH download link, drawn at once, whatever the clip's size."""

from __future__ import annotations

import time

import pytest

from motioncore import format_bvh
from tests.service.conftest import walk_motion

pytestmark = pytest.mark.browser


def test_the_retime_says_how_to_try_a_real_clip_and_the_bvh_answer_is_a_download(page, server, tmp_path):
    walk_bvh = tmp_path / "walk.bvh"
    walk_bvh.write_text(format_bvh(walk_motion(2400)))  # x2: 4800 frames, about 1 MB as JSON
    page.goto("/docs")
    op = page.locator("#operations-operations-retime")
    op.wait_for(timeout=30_000)
    op.locator(".opblock-summary").click()
    assert "application/x-bvh" in op.locator(".opblock-description-wrapper").first.inner_text()
    op.get_by_role("button", name="Try it out").click()
    op.locator(".body-param-content-type select, select[aria-label='Request content type']").first.select_option(
        "multipart/form-data")
    op.locator("input[type=file]").set_input_files(str(walk_bvh))
    op.locator(".responses-wrapper select, select[aria-label='Media Type']").first.select_option("application/x-bvh")
    with page.expect_response(lambda r: r.url.endswith("/v1/retime") and r.request.method == "POST") as answer:
        op.get_by_role("button", name="Execute").click()
    response = answer.value
    assert response.status == 200 and response.headers["content-type"].startswith("application/x-bvh")
    assert response.request.headers.get("accept") == "application/x-bvh"
    started = time.monotonic()
    link = op.get_by_role("link", name="Download file")
    link.wait_for(timeout=20_000)
    assert time.monotonic() - started < 20 and link.get_attribute("download") == "walk_retimed.bvh"
