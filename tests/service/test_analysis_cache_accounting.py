"""The analysis cache's accounting is true after a plan grows, and its other
ways of going wrong (service/analysis_cache.py, issue 14):

- a kept plan grows after insertion (a clip with end segments keeps the whole
  clip's plan on its first fallback retime): it is measured again when the
  request ends, and the bound holds by eviction, answers bit-identical;
- two threads missing on one key build its plan once;
- a build that raises keeps nothing and leaves no one waiting;
- the same data on another skeleton gets a plan of its own (the plan depends
  on the skeleton: a pace clip's compression poses it).
"""

from __future__ import annotations

import dataclasses
import importlib
import threading
import time

import numpy as np
import pytest

import service.analysis_cache as analysis_cache
from motioncore import ParameterError, Skeleton, motion_to_json, read_bvh
from motioncore.retime import prepare_retime, retime
from service.analysis_cache import AnalysisCache, analysis_cache_scope, plan_nbytes
from tests.conftest import CORPUS
from tests.motioncore.test_clip_ends import _defective
from tests.service.conftest import PERIOD_FRAMES, walk_motion

JSON_OUT = {"Accept-Encoding": "identity", "Accept": "application/json"}
# 441 frames, a bind-pose frame 0 and a held tail: x0.25 leaves the 400 frames
# between the ends 99, a factor under 0.25, so the whole clip is retimed.
ENDS_FRAMES = 400
FALLBACK = {"factor": 0.25}
BETWEEN = {"factor": 1.5}


def _true_nbytes(cache: AnalysisCache) -> int:
    # What the kept entries hold now, measured afresh.
    with cache._lock:
        entries = [entry for entry, _ in cache._plans.values()]
    return sum(plan_nbytes(entry) for entry in entries)


def _sizes() -> tuple[int, int, int]:
    """(ends clip's plan as kept, the same after a fallback retime, the other clip's plan)."""
    ends = _defective(ENDS_FRAMES)
    plan = prepare_retime(ends)
    before = plan_nbytes(plan)
    retime(ends, **FALLBACK, plan=plan)
    return before, plan_nbytes(plan), plan_nbytes(prepare_retime(walk_motion(6 * PERIOD_FRAMES)))


def test_a_plan_grown_by_a_fallback_retime_is_counted_and_the_bound_holds(make_client):
    before, grown, other = _sizes()
    assert grown > before + 50_000  # the whole clip's plan, kept inside the motion's
    # Both plans fit as kept; the grown one and the other do not.
    bound = grown + other - 1_000
    assert before + other <= bound < grown + other
    ends_json = motion_to_json(_defective(ENDS_FRAMES))
    other_json = motion_to_json(walk_motion(6 * PERIOD_FRAMES))
    with make_client(analysis_cache_mb=0) as cold, make_client(analysis_cache_mb=bound / 2**20) as warm:
        cache = warm.app.state.analysis_cache
        answers = []
        for body in ({"motion": other_json, **BETWEEN}, {"motion": ends_json, **BETWEEN},
                     {"motion": ends_json, **FALLBACK}, {"motion": ends_json, **FALLBACK}):
            expected = cold.post("/v1/retime", json=body, headers=JSON_OUT)
            got = warm.post("/v1/retime", json=body, headers=JSON_OUT)
            assert expected.status_code == 200, expected.text[:300]
            assert got.content == expected.content
            answers.append(got.json())
            stats = cache.stats()
            assert stats.nbytes == _true_nbytes(cache) <= stats.max_bytes, (body.keys(), stats)
        assert "the whole clip is retimed" in answers[2]["report"]["notes"][0]
        stats = cache.stats()
        # The grown plan pushed the other clip's out, and was reused as it is.
        assert (stats.plans, stats.evictions, stats.regrown) == (1, 1, 1)
        assert (stats.misses, stats.hits) == (2, 2)
        assert stats.nbytes == grown


def test_a_plan_that_grows_past_the_whole_bound_is_dropped_and_still_answers(make_client):
    before, grown, _ = _sizes()
    bound = (before + grown) // 2
    ends_json = motion_to_json(_defective(ENDS_FRAMES))
    with make_client(analysis_cache_mb=0) as cold, make_client(analysis_cache_mb=bound / 2**20) as warm:
        cache = warm.app.state.analysis_cache
        for body, plans in (({"motion": ends_json, **BETWEEN}, 1), ({"motion": ends_json, **FALLBACK}, 0),
                            ({"motion": ends_json, **FALLBACK}, 0)):
            expected = cold.post("/v1/retime", json=body, headers=JSON_OUT)
            assert warm.post("/v1/retime", json=body, headers=JSON_OUT).content == expected.content
            assert (cache.stats().plans, cache.stats().nbytes) == (plans, _true_nbytes(cache))


def test_a_plan_is_measured_again_only_when_its_request_ends():
    m = _defective(ENDS_FRAMES)
    cache = AnalysisCache(max_bytes=10 * 2**20)
    with analysis_cache_scope(cache):
        plan = cache.plan(m)
        assert plan is not None
        kept = cache.stats().nbytes
        retime(m, **FALLBACK, plan=plan)
        assert cache.stats().nbytes == kept  # the request is still running
    assert cache.stats().nbytes == plan_nbytes(plan) > kept


def test_two_threads_missing_on_one_motion_build_its_plan_once(monkeypatch):
    m = walk_motion(6 * PERIOD_FRAMES)
    calls = []

    def slow_prepare(*args, **kwargs):
        calls.append(threading.get_ident())
        time.sleep(0.3)  # long enough for the other thread to miss meanwhile
        return prepare_retime(*args, **kwargs)

    monkeypatch.setattr(analysis_cache, "prepare_retime", slow_prepare)
    cache = AnalysisCache(max_bytes=10 * 2**20)
    start = threading.Barrier(2)
    plans = [None, None]

    def request(i: int) -> None:
        start.wait()
        plans[i] = cache.plan(m)

    threads = [threading.Thread(target=request, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert len(calls) == 1 and plans[0] is not None and plans[0] is plans[1]
    stats = cache.stats()
    assert (stats.plans, stats.misses, stats.shared_builds) == (1, 2, 1)
    assert not cache._building
    out = retime(m, factor=1.7, plan=plans[0])
    assert np.array_equal(out.data, retime(m, factor=1.7).data)


def test_a_build_that_raises_keeps_nothing_and_its_waiter_builds_its_own(monkeypatch):
    m = walk_motion(6 * PERIOD_FRAMES)
    calls = []

    def failing_once(*args, **kwargs):
        calls.append(threading.get_ident())
        if len(calls) == 1:
            time.sleep(0.3)
            raise MemoryError("out of memory while analysing")
        return prepare_retime(*args, **kwargs)

    monkeypatch.setattr(analysis_cache, "prepare_retime", failing_once)
    cache = AnalysisCache(max_bytes=10 * 2**20)
    start = threading.Barrier(2)
    outcomes: list[object] = [None, None]

    def request(i: int) -> None:
        start.wait()
        try:
            outcomes[i] = cache.prepare(m)[0]
        except MemoryError as exc:
            outcomes[i] = exc

    threads = [threading.Thread(target=request, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    errors = [o for o in outcomes if isinstance(o, MemoryError)]
    plans = [o for o in outcomes if not isinstance(o, MemoryError)]
    assert len(calls) == 2 and len(errors) == 1 and len(plans) == 1 and plans[0] is not None
    assert not cache._building
    # The waiter's own build was kept; the failed one left nothing behind.
    assert cache.stats().plans == 1 and cache.get(next(iter(cache._plans))) is plans[0]


def test_a_build_that_raises_in_a_request_answers_as_without_the_cache_and_keeps_nothing(
        make_client, monkeypatch):
    body = {"motion": motion_to_json(walk_motion(6 * PERIOD_FRAMES)), "duration_s": 4.4}

    def failing(*args, **kwargs):
        raise MemoryError("out of memory while analysing")

    with make_client(analysis_cache_mb=0) as cold, make_client() as warm:
        cache = warm.app.state.analysis_cache
        expected = cold.post("/v1/retime", json=body, headers=JSON_OUT)
        assert expected.status_code == 200, expected.text[:300]
        with monkeypatch.context() as patch:
            patch.setattr(analysis_cache, "prepare_retime", failing)
            got = warm.post("/v1/retime", json=body, headers=JSON_OUT)
        assert got.content == expected.content  # retime made its own analysis
        assert (cache.stats().entries, cache._building) == (0, {})
        assert warm.post("/v1/retime", json=body, headers=JSON_OUT).content == expected.content
        assert (cache.stats().plans, cache.stats().nbytes) == (1, _true_nbytes(cache))


@pytest.mark.parametrize(("factor", "loop"), [(0.25, False), (8.0, True)])
def test_a_failed_growth_leaves_no_half_plan(monkeypatch, factor, loop):
    # The whole clip's plan (the fallback's) is kept only once it is made:
    # a failure while making it leaves the plan as it was, and the next
    # request makes it and answers as without a plan.
    core = importlib.import_module("motioncore.retime")  # (the package's `retime` is the function)
    m = _defective(ENDS_FRAMES)
    plan = prepare_retime(m)
    size = plan_nbytes(plan)
    real = core._prepare

    def failing(*args, **kwargs):
        if kwargs.get("find_ends") is False and kwargs.get("signals") is None:
            raise MemoryError("out of memory while analysing the whole clip")
        return real(*args, **kwargs)

    monkeypatch.setattr(core, "_prepare", failing)
    with pytest.raises(MemoryError):
        retime(m, factor=factor, loop=loop, plan=plan)
    assert plan.whole == {} and plan_nbytes(plan) == size
    monkeypatch.setattr(core, "_prepare", real)
    with_plan = retime(m, factor=factor, loop=loop, plan=plan)
    assert "plan" in plan.whole
    assert np.array_equal(with_plan.data, retime(m, factor=factor, loop=loop).data)


def _longer_legs(motion, scale: float = 1.4):
    """``motion``'s data and channels on a rig whose legs are ``scale`` longer."""
    joints = tuple(dataclasses.replace(j, offset=tuple(scale * v for v in j.offset))
                   if j.parent is not None and any(k in j.name for k in ("Leg", "Foot", "Toe")) else j
                   for j in motion.skeleton.joints)
    return type(motion)(motion.data, motion.channels, motion.frame_time, Skeleton(joints))


def test_the_same_data_on_another_skeleton_gets_its_own_plan(make_client):
    walk = walk_motion(6 * PERIOD_FRAMES)
    body = {"factor": 1.6}
    with make_client(analysis_cache_mb=0) as cold, make_client() as warm:
        for m in (walk, _longer_legs(walk)):
            expected = cold.post("/v1/retime", json={"motion": motion_to_json(m), **body}, headers=JSON_OUT)
            got = warm.post("/v1/retime", json={"motion": motion_to_json(m), **body}, headers=JSON_OUT)
            assert expected.status_code == 200 and got.content == expected.content
        assert warm.app.state.analysis_cache.stats().plans == 2


FLAT09 = CORPUS / "pfnn_LocomotionFlat09_000_jog_run_walk.bvh"


@pytest.mark.skipif(not FLAT09.is_file(), reason="corpus absent")
def test_a_pace_clip_on_a_longer_legged_rig_is_not_compressed_with_the_first_rigs_plan(make_client):
    # The compression judges its joins by FK of the skeleton (the feet's dips):
    # with the first rig's plan, x0.5 of this one came out up to 355 units off.
    flat09 = read_bvh(FLAT09)
    taller = {"motion": motion_to_json(_longer_legs(flat09)), "factor": 0.5}
    with make_client(analysis_cache_mb=0) as cold, make_client() as warm:
        expected = cold.post("/v1/retime", json=taller, headers=JSON_OUT)
        assert expected.status_code == 200, expected.text[:300]
        first = warm.post("/v1/retime", json={**taller, "motion": motion_to_json(flat09)}, headers=JSON_OUT)
        assert first.status_code == 200
        assert warm.post("/v1/retime", json=taller, headers=JSON_OUT).content == expected.content


@pytest.mark.skipif(not FLAT09.is_file(), reason="corpus absent")
def test_the_core_does_not_use_a_plan_made_for_another_skeleton() -> None:
    # The same data on a rig with longer legs: a compression of a pace clip
    # poses it by FK (hips heading, feet), so a plan of the first rig gave an
    # answer up to 355 units off; the core now makes the answer without it.
    m = read_bvh(FLAT09)
    plan = prepare_retime(m)
    retime(m, factor=0.5, plan=plan)  # the plan's compression, made for m's rig
    other = _longer_legs(m)
    np.testing.assert_array_equal(retime(other, factor=0.5, plan=plan).data,
                                  retime(other, factor=0.5).data)


def test_a_plan_of_other_data_is_refused_at_factor_one_too() -> None:
    # The factor-1 shortcut returned the plan's end segments for another motion
    # before the plan was checked.
    walk = walk_motion(6 * PERIOD_FRAMES)
    plan = prepare_retime(walk)
    reversed_walk = type(walk)(walk.data[:, ::-1].copy(), walk.channels, walk.frame_time, walk.skeleton)
    for factor in (1.0, 1.6):
        with pytest.raises(ParameterError, match="another motion"):
            retime(reversed_walk, factor=factor, plan=plan)
