"""The operation endpoints over HTTP: three motion inputs, JSON/BVH answers,
problems for bad input, Prefer: respond-async."""

from __future__ import annotations

import numpy as np
import pytest

from motioncore import detect_cycles, format_bvh, lct, motion_from_json, motion_to_json, parse_bvh
from tests.service.conftest import PERIOD_FRAMES, assert_problem, walk_motion


@pytest.fixture
def stored_id(client, walk_json):
    return client.post("/v1/motions", json=walk_json).json()["id"]


def _three_ways(client, path, walk, walk_json, stored_id, **fields):
    """The same request with the motion inline, stored, and as a file upload."""
    inline = client.post(path, json={"motion": walk_json, **fields})
    stored = client.post(path, json={"motion_id": stored_id, **fields})
    form = {k: (str(v).lower() if isinstance(v, bool) else str(v)) for k, v in fields.items()}
    upload = client.post(path, files={"file": ("walk.bvh", format_bvh(walk, precision=None))}, data=form)
    for r in (inline, stored, upload):
        assert r.status_code == 200, r.text[:500]
        assert r.headers["content-type"].startswith("application/json")
    return inline.json(), stored.json(), upload.json()


def test_cycles_three_inputs_agree_and_find_the_period(client, walk, walk_json, stored_id):
    a, b, c = _three_ways(client, "/v1/cycles", walk, walk_json, stored_id, track=True)
    assert a == b == c  # same motion, same answer, whatever way it came
    assert a["period_frames"] == pytest.approx(PERIOD_FRAMES, rel=0.02)
    assert a["period_s"] == pytest.approx(PERIOD_FRAMES / walk.fps, rel=0.02)
    assert 0 <= a["confidence"] <= 1 and a["is_cyclic"]
    assert len(a["per_channel"]) == walk.n_channels
    assert "all" in a["groups"]
    for point in a["track"]:
        assert set(point) >= {"frame", "period_frames", "confidence"}
    # The endpoint only translates: it equals the core's own answer.
    assert a == _json_roundtrip(detect_cycles(walk, track=True).to_dict())


def _json_roundtrip(obj):
    import orjson

    return orjson.loads(orjson.dumps(obj))


def test_cycles_options_and_bad_options(client, walk_json):
    r = client.post("/v1/cycles", json={"motion": walk_json, "track": False, "per_channel": False,
                                        "groups": {"legs": ["LeftUpLeg", "RightUpLeg"]}})
    assert r.status_code == 200
    body = r.json()
    assert body["track"] == [] and body["per_channel"] == [] and "legs" in body["groups"]
    bad = assert_problem(client.post("/v1/cycles", json={"motion": walk_json, "groups": {"x": ["NoSuchJoint"]}}),
                         422)
    assert "NoSuchJoint" in bad["detail"]
    bad = assert_problem(client.post("/v1/cycles", json={"motion": walk_json, "track": "sometimes"}), 422)
    assert bad["errors"][0]["loc"] == ["track"]
    assert_problem(client.post("/v1/cycles", json={"motion": walk_json, "unknown_field": 1}), 422)
    bad = assert_problem(client.post("/v1/cycles", json={"motion": walk_json,
                                                         "min_period_frames": 50, "max_period_frames": 10}), 422)
    assert bad.get("parameter") == "max_period_frames"


def test_motion_source_errors(client, walk_json, walk_bvh, stored_id):
    none = assert_problem(client.post("/v1/cycles", json={}), 422)
    assert "exactly one" in none["detail"]
    both = assert_problem(client.post("/v1/cycles", json={"motion": walk_json, "motion_id": stored_id}), 422)
    assert "exactly one" in both["detail"]
    file_and_id = client.post("/v1/cycles", files={"file": ("w.bvh", walk_bvh)}, data={"motion_id": stored_id})
    assert_problem(file_and_id, 422)
    missing = assert_problem(client.post("/v1/cycles", json={"motion_id": "m" + "0" * 32}), 404)
    assert missing["motion_id"] == "m" + "0" * 32
    bad_motion = assert_problem(client.post("/v1/cycles", json={"motion": {"fps": 30, "channels": ["a"],
                                                                           "data": [[1, "x"]]}}), 422)
    assert bad_motion["field"].startswith("motion")
    parse = assert_problem(client.post("/v1/cycles", files={"file": ("w.bvh", b"HIERARCHY\nROOT Hips\n{\n")}), 422)
    assert parse["line"] >= 3 and "column" in parse
    assert_problem(client.post("/v1/cycles", content=b"x", headers={"content-type": "text/csv"}), 415)
    assert_problem(client.post("/v1/cycles", content=b"[1,2]", headers={"content-type": "application/json"}), 400)


def test_non_motion_result_refuses_bvh(client, walk_json):
    body = assert_problem(client.post("/v1/cycles", json={"motion": walk_json},
                                      headers={"accept": "application/x-bvh"}), 406)
    assert "not a motion" in body["detail"]


def test_lct_default_block_is_the_cycle_and_inverse_round_trips(client, walk, walk_json):
    r = client.post("/v1/lct", json={"motion": walk_json})
    assert r.status_code == 200, r.text
    image = r.json()
    assert image["block_length"] == PERIOD_FRAMES and image["block_length_source"] == "cycles"
    coefficients = np.array(image["coefficients"])
    assert coefficients.shape == (walk.n_channels, image["n_blocks"], PERIOD_FRAMES)
    assert len(image["block_times_s"]) == image["n_blocks"]
    assert len(image["frequencies_hz"]) == PERIOD_FRAMES
    np.testing.assert_allclose(coefficients, lct(walk, block_length=PERIOD_FRAMES).coefficients, atol=1e-12)
    inverse = client.post("/v1/lct/inverse", json={k: image[k] for k in
                                                   ("coefficients", "block_length", "fps", "n_frames", "channels")})
    assert inverse.status_code == 200, inverse.text
    motion = inverse.json()["motion"]
    assert motion["channels"] == list(walk.channels)
    np.testing.assert_allclose(np.array(motion["data"]), walk.data, atol=1e-9)  # perfect reconstruction
    as_bvh = client.post("/v1/lct/inverse", json={k: image[k] for k in
                                                  ("coefficients", "block_length", "fps", "n_frames", "channels")},
                         headers={"accept": "application/x-bvh"})
    assert as_bvh.headers["content-type"].startswith("application/x-bvh")
    np.testing.assert_allclose(parse_bvh(as_bvh.text).data, walk.data, atol=1e-5)


def test_lct_errors(client, walk_json):
    assert_problem(client.post("/v1/lct", json={"motion": walk_json, "block_length": 1}), 422)
    too_long = assert_problem(client.post("/v1/lct", json={"motion": walk_json, "block_length": 10_000}), 422)
    assert "longer than the motion" in too_long["detail"]
    assert_problem(client.post("/v1/lct", json={"motion": walk_json, "window": "hamming"}), 422)
    flat = {"fps": 30, "channels": ["a"], "data": [[0.0] * 40]}
    no_cycle = client.post("/v1/lct", json={"motion": flat})
    assert no_cycle.status_code in (200, 422)  # a constant has no cycle: then block_length is asked for
    if no_cycle.status_code == 422:
        assert no_cycle.json()["parameter"] == "block_length"
    ragged = {"coefficients": [[[1.0, 2.0], [1.0]]], "block_length": 2, "fps": 30}
    assert assert_problem(client.post("/v1/lct/inverse", json=ragged), 422)["parameter"] == "coefficients"
    over = {"coefficients": [[[1.0, 2.0]]], "block_length": 2, "fps": 30, "n_frames": 5}
    assert assert_problem(client.post("/v1/lct/inverse", json=over), 422)["parameter"] == "n_frames"
    assert_problem(client.post("/v1/lct/inverse", json={"motion": walk_json, **over, "n_frames": 2}), 422)


def test_harmonics(client, walk, walk_json):
    r = client.post("/v1/harmonics", json={"motion": walk_json, "n_partials": 3, "max_frames": 40})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["n_partials"] == 3
    # every row in its channel's place, named for what it holds (the pose signals)
    assert len(body["channels"]) == walk.n_channels
    assert body["channels"][walk.channels.index("LeftUpLeg.Xrotation")] == "LeftUpLeg.logmap_x"
    assert body["channels"][walk.channels.index("Hips.Zposition")] == "Hips.forward_velocity"
    assert len(body["explained_variance"]) == walk.n_channels
    assert len(body["times_s"]) <= 40
    # The endpoint only translates: the core's own answer (the pose signals'
    # decomposition, issue 12), through JSON, and what each row holds.
    from motioncore.filters import decompose_pose_signals

    decomposition, units = decompose_pose_signals(walk, n_partials=3)
    expected = {**decomposition.to_dict(max_frames=40), "signals": "pose", "signal_units": list(units)}
    assert body == _json_roundtrip(expected)
    summary = client.post("/v1/harmonics", json={"motion": walk_json, "include_series": False}).json()
    assert "amplitudes" not in summary
    assert_problem(client.post("/v1/harmonics", json={"motion": walk_json, "n_partials": 0}), 422)
    short = {"fps": 30, "channels": ["a"], "data": [[0.0, 1.0, 0.0, 1.0]]}
    assert_problem(client.post("/v1/harmonics", json={"motion": short}), 422)


def test_operation_limits(make_client, walk_json):
    with make_client(max_frames=100) as c:
        body = assert_problem(c.post("/v1/cycles", json={"motion": walk_json}), 422)
        assert body["limit_name"] == "max_frames"
    with make_client(max_upload_bytes=2000) as c:
        assert_problem(c.post("/v1/cycles", json={"motion": walk_json}), 413)


def test_streamed_body_over_the_limit_is_413(make_client, walk_json):
    import orjson

    payload = orjson.dumps({"motion": walk_json})

    def chunks():
        for i in range(0, len(payload), 1000):
            yield payload[i:i + 1000]

    with make_client(max_upload_bytes=5000) as c:
        # A generator body is sent chunked, without Content-Length.
        r = c.post("/v1/cycles", content=chunks(), headers={"content-type": "application/json"})
        assert_problem(r, 413)


@pytest.mark.embedded_only
def test_prefer_respond_async_gives_202_and_a_job(client, walk_json):
    r = client.post("/v1/cycles", json={"motion": walk_json}, headers={"prefer": "respond-async, wait=5"})
    assert r.status_code == 202, r.text
    assert r.headers["preference-applied"] == "respond-async"
    job_id = r.json()["id"]
    assert r.headers["location"] == f"/v1/jobs/{job_id}"
    job = client.get(r.headers["location"]).json()
    assert job["status"] == "queued" and job["operation"] == "cycles"  # workers=0: it waits
    # Bad params are refused at once, not queued as a job that fails later.
    assert_problem(client.post("/v1/cycles", json={"motion": walk_json, "track": "x"},
                               headers={"prefer": "respond-async"}), 422)
    assert_problem(client.post("/v1/cycles", json={"motion_id": "nope"}, headers={"prefer": "respond-async"}), 404)


@pytest.mark.embedded_only
def test_prefer_async_429_when_the_queue_is_full(make_client, walk_json):
    with make_client(max_queued_jobs=1) as c:
        first = c.post("/v1/cycles", json={"motion": walk_json}, headers={"prefer": "respond-async"})
        assert first.status_code == 202
        full = c.post("/v1/cycles", json={"motion": walk_json}, headers={"prefer": "respond-async"})
        assert_problem(full, 429)
        assert int(full.headers["retry-after"]) >= 1


@pytest.mark.slow
def test_async_result_equals_sync_result(make_client, walk_json):
    import time

    with make_client(workers=1) as c:
        sync = c.post("/v1/cycles", json={"motion": walk_json, "track": False})
        job = c.post("/v1/cycles", json={"motion": walk_json, "track": False}, headers={"prefer": "respond-async"})
        location = job.headers["location"]
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            status = c.get(location).json()["status"]
            if status not in ("queued", "running"):
                break
            time.sleep(0.1)
        assert status == "succeeded"
        assert c.get(f"{location}/result").json() == sync.json()


def test_fast_motion_json_encodes_to_the_same_bytes(walk):
    import orjson

    from service.operations import motion_json

    options = orjson.OPT_SERIALIZE_NUMPY
    for motion in (walk, walk.with_data(walk.data[:, ::2]), walk_motion(n_frames=7)):
        assert orjson.dumps(motion_json(motion, numpy=True), option=options) == \
            orjson.dumps(motion_to_json(motion), option=options)
    bare = motion_from_json({"fps": 24, "channels": ["a"], "data": [[0.1, 2.5, -3.0]]})
    assert orjson.dumps(motion_json(bare, numpy=True), option=options) == orjson.dumps(motion_to_json(bare))
