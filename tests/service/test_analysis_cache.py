"""The per-motion analysis plan cache (service/analysis_cache.py, issue 14):
bit-identical answers through HTTP with and without it, content keys, the
memory bound and its LRU eviction, ?analyse=true, threads."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pytest

from motioncore import format_bvh, motion_to_json
from motioncore.retime import prepare_retime, retime
from service.analysis_cache import AnalysisCache, analysis_key, plan_nbytes
from tests.conftest import CORPUS
from tests.service.conftest import PERIOD_FRAMES, walk_motion

IDENTITY = {"Accept-Encoding": "identity"}
JSON_OUT = {**IDENTITY, "Accept": "application/json"}
BVH_OUT = {**IDENTITY, "Accept": "application/x-bvh"}
# Lengths a game server might ask for: longer and shorter, open and looping.
REQUESTS = ({"duration_s": 9.3}, {"duration_s": 5.1}, {"factor": 1.37}, {"frames": 211, "loop": True})


@pytest.fixture
def multi_cycle_walk():
    # Eight cycles: the real (overlap-add) path, not the one-cycle tiling shortcut.
    return walk_motion(8 * PERIOD_FRAMES)


def _stats(client):
    return client.app.state.analysis_cache.stats()


def test_answers_are_bit_identical_with_and_without_the_plan_json_and_bvh(make_client, multi_cycle_walk):
    motion_json = motion_to_json(multi_cycle_walk)
    with make_client(analysis_cache_mb=0) as cold, make_client() as warm:
        stored = warm.post("/v1/motions", json=motion_json)
        assert stored.status_code == 201, stored.text[:300]
        motion_id = stored.json()["id"]
        paths = set()
        for length in REQUESTS:
            expected_json = cold.post("/v1/retime", json={"motion": motion_json, **length}, headers=JSON_OUT)
            expected_bvh = cold.post("/v1/retime", json={"motion": motion_json, **length}, headers=BVH_OUT)
            assert expected_json.status_code == 200, expected_json.text[:300]
            paths.add(expected_json.json()["report"]["path"])
            for source in ({"motion": motion_json}, {"motion_id": motion_id}):
                got_json = warm.post("/v1/retime", json={**source, **length}, headers=JSON_OUT)
                got_bvh = warm.post("/v1/retime", json={**source, **length}, headers=BVH_OUT)
                assert got_json.content == expected_json.content, (source.keys(), length)
                assert got_bvh.content == expected_bvh.content, (source.keys(), length)
        assert "tile" not in paths and "overlap-add" in paths, paths
        stats = _stats(warm)
        # One plan for the motion, stored or inline; built once, then reused by every request.
        assert stats.plans == 1 and stats.misses == 1
        assert (stats.motion_misses, stats.motion_hits) == (1, 2 * len(REQUESTS) - 1)
        assert stats.hits == 4 * len(REQUESTS) - 1
        assert _stats(cold).entries == 0


def test_a_changed_motion_never_gets_the_plan_of_the_old_one(make_client, multi_cycle_walk):
    data = multi_cycle_walk.data.copy()
    data[7, 100] += 1e-9  # one value: another content key
    changed = multi_cycle_walk.with_data(data)
    body = {"duration_s": 6.0}
    with make_client(analysis_cache_mb=0) as cold, make_client() as warm:
        warm.post("/v1/retime", json={"motion": motion_to_json(multi_cycle_walk), **body}, headers=JSON_OUT)
        got = warm.post("/v1/retime", json={"motion": motion_to_json(changed), **body}, headers=JSON_OUT)
        expected = cold.post("/v1/retime", json={"motion": motion_to_json(changed), **body}, headers=JSON_OUT)
        assert got.status_code == 200 and got.content == expected.content
        assert _stats(warm).plans == 2 and _stats(warm).hits == 0


def test_analysis_key_covers_what_the_plan_depends_on(multi_cycle_walk):
    m = multi_cycle_walk
    key = analysis_key(m, method="auto", groups=None)
    assert key == analysis_key(m.with_data(m.data.copy()), method="auto", groups=None)
    other_data = m.data.copy()
    other_data[0, 0] = np.nextafter(other_data[0, 0], np.inf)
    legs = {"legs": ["LeftUpLeg", "RightUpLeg"]}
    keys = {
        key,
        analysis_key(m.with_data(other_data), method="auto", groups=None),
        analysis_key(m, method="lct", groups=None),
        analysis_key(m, method="auto", groups=legs),
        analysis_key(m, method="auto", groups={"a": ["LeftUpLeg"], "b": ["RightUpLeg"]}),
        analysis_key(m, method="auto", groups={"b": ["RightUpLeg"], "a": ["LeftUpLeg"]}),  # order is reported
        analysis_key(type(m)(m.data, m.channels, m.frame_time * 2, m.skeleton), method="auto", groups=None),
        analysis_key(m.with_data(m.data[:, :-1]), method="auto", groups=None),
    }
    assert len(keys) == 8


def test_retime_with_groups_and_method_each_get_their_own_plan(make_client, multi_cycle_walk):
    motion_json = motion_to_json(multi_cycle_walk)
    variants = ({"method": "lct"}, {"groups": {"legs": ["LeftUpLeg", "RightUpLeg"]}}, {})
    with make_client(analysis_cache_mb=0) as cold, make_client() as warm:
        for variant in variants:
            body = {"motion": motion_json, "factor": 1.6, **variant}
            expected = cold.post("/v1/retime", json=body, headers=JSON_OUT)
            assert expected.status_code == 200, expected.text[:300]
            assert warm.post("/v1/retime", json=body, headers=JSON_OUT).content == expected.content
        assert _stats(warm).plans == len(variants)


@dataclass
class _FakePlan:
    data: np.ndarray


def test_plan_nbytes_counts_each_buffer_once():
    a = np.zeros((4, 100))
    nested = {"view": a[:2], "again": a, "list": [np.ones(10, dtype=np.int32), (a.T,)]}
    assert plan_nbytes(_FakePlan(a)) == a.nbytes
    assert plan_nbytes(nested) == a.nbytes + 40
    plan = prepare_retime(walk_motion(6 * PERIOD_FRAMES))
    # At least the data it was built from and its continuous signals.
    assert plan_nbytes(plan) >= plan.raw.nbytes + plan.signals.x.nbytes


def test_the_bound_evicts_the_least_recently_used():
    size = np.zeros(1000).nbytes
    cache = AnalysisCache(max_bytes=2 * size + 10)
    for key in "abc":
        assert cache.put(key, _FakePlan(np.zeros(1000)))  # type: ignore[arg-type]
        if key == "b":
            assert cache.get("a") is not None  # a is now the most recent
    assert cache.get("b") is None and cache.get("a") is not None and cache.get("c") is not None
    stats = cache.stats()
    assert (stats.entries, stats.nbytes, stats.evictions) == (2, 2 * size, 1)
    # Larger than the whole bound: used, never kept, nothing evicted for it.
    assert not cache.put("huge", _FakePlan(np.zeros(5000)))  # type: ignore[arg-type]
    assert cache.stats().entries == 2


def test_a_bound_smaller_than_a_plan_still_answers_the_same(make_client, multi_cycle_walk):
    body = {"motion": motion_to_json(multi_cycle_walk), "duration_s": 7.7}
    with make_client(analysis_cache_mb=0) as cold, make_client(analysis_cache_mb=0.01) as tiny:
        expected = cold.post("/v1/retime", json=body, headers=JSON_OUT)
        assert tiny.post("/v1/retime", json=body, headers=JSON_OUT).content == expected.content
        assert _stats(tiny).entries == 0


def test_upload_with_analyse_true_builds_the_plan_the_retimes_use(make_client, multi_cycle_walk):
    bvh = format_bvh(multi_cycle_walk).encode()
    with make_client() as client:
        plain = client.post("/v1/motions", content=bvh, headers={"Content-Type": "application/x-bvh"})
        assert "analysis" not in plain.json() and _stats(client).entries == 0
        r = client.post("/v1/motions?analyse=true", content=bvh, headers={"Content-Type": "application/x-bvh"})
        assert r.status_code == 200, r.text[:300]  # the same motion: already stored
        analysis = r.json()["analysis"]
        assert analysis["kept"] is True and analysis["method"] == "auto" and analysis["reason"] is None
        assert analysis["plan_bytes"] == _stats(client).nbytes > multi_cycle_walk.data.nbytes
        assert _stats(client).plans == 1
        before = _stats(client)
        for seconds in (4.0, 4.5, 11.0):
            out = client.post("/v1/retime", json={"motion_id": r.json()["id"], "duration_s": seconds})
            assert out.status_code == 200
        after = _stats(client)
        # The stored motion, as a retime reads it back, has the upload's key: no new analysis.
        assert (after.misses, after.plans, after.hits - before.hits) == (before.misses, 1, 3)


def test_upload_with_analyse_true_says_when_the_cache_is_off(make_client, walk_json):
    with make_client(analysis_cache_mb=0) as client:
        r = client.post("/v1/motions", params={"analyse": "true"}, json=walk_json)
        assert r.status_code == 201
        analysis = r.json()["analysis"]
        assert analysis["kept"] is False and "CADENCE_ANALYSIS_CACHE_MB" in analysis["reason"]


def test_threads_sharing_one_cache_get_the_uncached_answers():
    motions = [walk_motion(6 * PERIOD_FRAMES, phase=0.3 * k) for k in range(3)]
    lengths = (150, 200, 260)
    expected = {(k, n): retime(m, frames=n).data for k, m in enumerate(motions) for n in lengths}
    one_plan = plan_nbytes(prepare_retime(motions[0]))
    cache = AnalysisCache(max_bytes=2 * one_plan + 1)  # room for two: evictions under contention
    errors: list[BaseException] = []

    def work(offset: int) -> None:
        try:
            for i in range(6):
                k = (i + offset) % 3
                n = lengths[(i * 2 + offset) % 3]
                got = retime(motions[k], frames=n, plan=cache.plan(motions[k]))
                if not np.array_equal(got.data, expected[(k, n)]):
                    raise AssertionError(f"motion {k}, {n} frames differ")
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors, errors
    stats = cache.stats()
    assert stats.entries <= 2 and stats.nbytes <= cache.max_bytes and stats.evictions >= 1
    assert stats.hits + stats.misses == 4 * 6


@pytest.mark.skipif(not (CORPUS / "cmu_12_01_walk.bvh").is_file(), reason="corpus absent")
def test_real_walk_bvh_round_trip_is_bit_identical(make_client):
    bvh = (CORPUS / "cmu_12_01_walk.bvh").read_bytes()
    upload = {"files": {"file": ("walk.bvh", bvh, "application/x-bvh")}}
    with make_client(analysis_cache_mb=0) as cold, make_client() as warm:
        stored = warm.post("/v1/motions?analyse=true", **upload)
        assert stored.json()["analysis"]["kept"] is True
        for seconds in (6.0, 3.3):
            expected = cold.post("/v1/retime", data={"duration_s": str(seconds)}, headers=BVH_OUT, **upload)
            assert expected.status_code == 200, expected.text[:300]
            got = warm.post("/v1/retime", json={"motion_id": stored.json()["id"], "duration_s": seconds},
                            headers=BVH_OUT)
            assert got.content == expected.content
        report = warm.post("/v1/retime", json={"motion_id": stored.json()["id"], "duration_s": 6.0},
                           headers=JSON_OUT).json()["report"]
        assert report["path"] == "overlap-add" and report["cycle"]["cycles_in"] >= 3
        assert _stats(warm).misses == 1


def test_a_stored_motion_is_decoded_once_and_a_deleted_one_is_still_a_404(make_client, multi_cycle_walk):
    with make_client() as client:
        motion_id = client.post("/v1/motions", json=motion_to_json(multi_cycle_walk)).json()["id"]
        for seconds in (5.0, 6.0):
            assert client.post("/v1/retime", json={"motion_id": motion_id, "duration_s": seconds}).status_code == 200
        cache = client.app.state.analysis_cache
        assert cache.get("motion:" + motion_id) is not None
        # Two entries (the decoded motion and its plan); the motion decoded once.
        assert (cache.stats().entries, cache.stats().plans, cache.stats().motion_misses) == (2, 1, 1)
        assert client.delete(f"/v1/motions/{motion_id}").status_code == 204
        gone = client.post("/v1/retime", json={"motion_id": motion_id, "duration_s": 5.0})
        assert gone.status_code == 404 and motion_id in gone.json()["detail"]


def test_a_warm_retime_by_id_hashes_nothing_and_inline_shares_its_plan(make_client, multi_cycle_walk,
                                                                          monkeypatch):
    # The stored motion's content digest is taken once, when it is decoded;
    # an inline copy of it is hashed (its content is all the server knows) and
    # finds the same plan.
    import service.analysis_cache as cache_module

    hashed = []
    real = cache_module.content_digest
    monkeypatch.setattr(cache_module, "content_digest", lambda m: hashed.append(m) or real(m))
    with make_client() as client:
        motion_id = client.post("/v1/motions", json=motion_to_json(multi_cycle_walk)).json()["id"]
        hashed.clear()
        for seconds in (5.0, 6.0, 7.0):
            assert client.post("/v1/retime", json={"motion_id": motion_id, "duration_s": seconds}).status_code == 200
        assert len(hashed) == 1  # on decoding, not per request
        inline = client.post("/v1/retime", json={"motion": motion_to_json(multi_cycle_walk), "duration_s": 6.5})
        assert inline.status_code == 200 and len(hashed) == 2
        assert client.app.state.analysis_cache.stats().plans == 1


def test_outside_a_request_no_cache_is_used_and_a_scope_sets_one(multi_cycle_walk):
    from service.analysis_cache import analysis_cache_scope, plan_for_request

    assert plan_for_request(multi_cycle_walk, method="auto", groups=None) is None  # CLI, job workers
    cache = AnalysisCache(max_bytes=64 * 1024 * 1024)
    with analysis_cache_scope(cache):
        plan = plan_for_request(multi_cycle_walk, method="auto", groups=None)
        assert plan is not None and plan is plan_for_request(multi_cycle_walk, method="auto", groups=None)
    assert plan_for_request(multi_cycle_walk, method="auto", groups=None) is None
    assert cache.stats().hits == 1
