"""A stored motion picked on the page downloads its retime under its stored
name (h-user11 defect 5): picked from "Stored motions", or opened by
``?motion=<id>``, the BVH was ``<id>_retimed.bvh`` where the README promises
``<input name>_retimed.bvh``."""

from __future__ import annotations

import httpx
import pytest


def _retime_and_download(page) -> str:
    page.wait_for_selector("body[data-state='ready']")
    page.check("#by-factor")
    page.fill("#retime-value", "2")
    page.select_option("#retime-method", "resample")
    page.click("#retime-button")
    page.wait_for_selector("#retime-result[data-state='done']", timeout=120_000)
    with page.expect_download() as download:
        page.click("#download-bvh")
    return download.value.suggested_filename


@pytest.mark.parametrize("how", ["picked", "by-url"])
def test_a_stored_motions_download_is_named_by_its_stored_name(page, server, walk_bvh, how):
    answer = httpx.post(f"{server}/v1/motions", params={"name": "left walk.bvh"},
                        files={"file": walk_bvh.open("rb")}).json()
    # The session's server may hold this walk already: its first upload's name is kept.
    stored, name = answer["id"], answer["name"]
    expected = name.removesuffix(".bvh").replace(" ", "_") + "_retimed.bvh"
    assert not expected.startswith(stored)
    if how == "picked":
        page.click("#refresh-button")
        page.wait_for_function(
            "id => [...document.querySelectorAll('#stored-select option')].some(o => o.value === id)", arg=stored)
        page.select_option("#stored-select", stored)
        page.click("#load-button")
    else:
        page.goto(f"/?motion={stored}")
        page.wait_for_function(
            "id => [...document.querySelectorAll('#stored-select option')].some(o => o.value === id)", arg=stored)
    assert _retime_and_download(page) == expected
