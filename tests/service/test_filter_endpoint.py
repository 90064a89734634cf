"""POST /v1/filter over HTTP: the three filters, identity, BVH out, problems."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motioncore import format_bvh, parse_bvh
from tests.service.conftest import FPS, assert_problem


ALL_PASS = [{"lo_hz": 0.0, "hi_hz": 1000.0, "gain": 1.0}]


@pytest.mark.parametrize("body", [
    {"filter": "equalize", "bands": ALL_PASS},
    {"filter": "equalize", "bands": ALL_PASS, "domain": "dct"},
    {"filter": "edit_harmonics", "gains": {"1": 1.0}},
    {"filter": "texture_gain", "gain": 1.0},
])
def test_unit_gain_is_the_identity(client, walk, walk_json, body):
    r = client.post("/v1/filter", json={"motion": walk_json, **body})
    assert r.status_code == 200, r.text[:500]
    out = r.json()
    assert out["report"]["filter"] == body["filter"]
    assert out["motion"]["channels"] == list(walk.channels)
    np.testing.assert_allclose(np.array(out["motion"]["data"]), walk.data, atol=1e-6)


def test_zero_gain_on_a_band_equals_the_core_and_changes_the_motion(client, walk, walk_json):
    from motioncore.filters import equalize

    # Above the 1 Hz fundamental: removes the harmonics (the 2 Hz bob, ...).
    band = {"lo_hz": 1.5, "hi_hz": FPS / 2, "gain": 0.0}
    r = client.post("/v1/filter", json={"motion": walk_json, "filter": "equalize", "bands": [band]})
    assert r.status_code == 200
    data = np.array(r.json()["motion"]["data"])
    expected = equalize(walk, bands=[(band["lo_hz"], band["hi_hz"], 0.0)], domain="lct")
    np.testing.assert_allclose(data, expected, atol=1e-9)
    assert np.abs(data - walk.data).max() > 0.1


def test_filter_form_fields_and_bvh_out(client, walk):
    r = client.post("/v1/filter", files={"file": ("walk.bvh", format_bvh(walk, precision=None))},
                    data={"filter": "texture_gain", "gain": "0.0"}, headers={"accept": "application/x-bvh"})
    assert r.status_code == 200, r.text[:500]
    assert r.headers["content-type"].startswith("application/x-bvh")
    out = parse_bvh(r.text)
    assert out.channels == walk.channels and out.n_frames == walk.n_frames
    # JSON-valued form fields (a list of bands) are read as JSON.
    eq = client.post("/v1/filter", files={"file": ("walk.bvh", format_bvh(walk))},
                     data={"filter": "equalize", "bands": json.dumps(ALL_PASS)})
    assert eq.status_code == 200, eq.text[:500]


def test_filter_problems(client, walk_json):
    body = assert_problem(client.post("/v1/filter", json={"motion": walk_json, "filter": "equalize"}), 422)
    assert "needs bands" in body["detail"]
    body = assert_problem(client.post("/v1/filter", json={"motion": walk_json, "filter": "texture_gain",
                                                          "gain": 1, "bands": ALL_PASS}), 422)
    assert "bands" in body["detail"]
    assert_problem(client.post("/v1/filter", json={"motion": walk_json, "filter": "blur"}), 422)
    bad_band = {"lo_hz": 5.0, "hi_hz": 1.0, "gain": 0.0}
    body = assert_problem(client.post("/v1/filter", json={"motion": walk_json, "filter": "equalize",
                                                          "bands": [bad_band]}), 422)
    assert body.get("parameter") == "bands"
    body = assert_problem(client.post("/v1/filter", json={"motion": walk_json, "filter": "edit_harmonics",
                                                          "gains": {"99": 0}}), 422)
    assert body.get("parameter") == "gains"
    assert_problem(client.post("/v1/filter", json={"motion": walk_json, "filter": "texture_gain", "gain": 1,
                                                   "channels": ["NoSuch.Xrotation"]}), 422)
