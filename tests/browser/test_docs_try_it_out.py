"""Swagger UI's "Try it out" on the multipart retime succeeds as prefilled (issue 14).

The form used to come prefilled with factor, frames and duration_s together
and a ``groups`` of ``additionalProp1``, so every default try was a 422. Here a
browser opens /docs, chooses the multipart body, picks a BVH file and presses
Execute without touching any other field: the answer must be a 200.
"""

from __future__ import annotations

import pytest

from motioncore import format_bvh
from tests.service.conftest import walk_motion

pytestmark = pytest.mark.browser


def test_default_try_of_the_multipart_retime_succeeds(page, server, tmp_path):
    # Small on purpose: Swagger UI highlights the whole JSON answer, and a
    # corpus clip's answer (800 KB) takes it a minute on a loaded machine.
    walk_bvh = tmp_path / "walk.bvh"
    walk_bvh.write_text(format_bvh(walk_motion(60)))
    page.goto("/docs")
    op = page.locator("#operations-operations-retime")
    op.wait_for(timeout=30_000)
    op.locator(".opblock-summary").click()
    op.get_by_role("button", name="Try it out").click()
    op.locator(".body-param-content-type select, select[aria-label='Request content type']").first.select_option(
        "multipart/form-data")
    op.locator("input[type=file]").set_input_files(str(walk_bvh))
    with page.expect_response(lambda r: r.url.endswith("/v1/retime") and r.request.method == "POST") as answer:
        op.get_by_role("button", name="Execute").click()
    response = answer.value
    sent = response.request.post_data or ""
    assert response.status == 200, f"{response.status}: {response.text()[:300]}\nsent fields: " + \
        ", ".join(sorted({line.split('name="')[1].split('"')[0] for line in sent.splitlines() if 'name="' in line}))
    body = response.json()
    assert body["motion"]["fps"] > 0 and body["report"]

