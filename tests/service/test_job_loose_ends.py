"""Issue 14, loose ends a user meets around jobs: a short loop's check before
the 202 shares the plan cache, the cache is re-measured off the event loop,
and a job's progress moves with its work. Through HTTP."""

from __future__ import annotations

from typing import Any

import importlib

import pytest

from motioncore import motion_to_json
from tests.service.conftest import walk_motion

# The module (``motioncore.retime`` the attribute is the function).
retime_module = importlib.import_module("motioncore.retime")


@pytest.fixture
def analyses(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The whole-motion analyses this process runs (``_prepare`` of a motion,
    not of the part between its end segments): one entry each, its frames."""
    made: list[int] = []
    prepare = retime_module._prepare

    def spy(raw: Any, *args: Any, **kwargs: Any) -> Any:
        if kwargs.get("find_ends", True):
            made.append(int(raw.shape[1]))
        return prepare(raw, *args, **kwargs)

    monkeypatch.setattr(retime_module, "_prepare", spy)
    return made


SHORT_LOOP = {"duration_s": 3.0, "loop": True}  # of a 20 s walk: a factor of 0.15, below the server's 0.25


def test_an_async_short_loop_is_analysed_once_for_its_check_and_the_retimes_after(client, analyses):
    walk = motion_to_json(walk_motion(600))
    taken = client.post("/v1/retime", json={"motion": walk, **SHORT_LOOP}, headers={"Prefer": "respond-async"})
    assert taken.status_code == 202, taken.text[:300]
    assert analyses == [600]  # the check before the 202
    # The same motion asked for synchronously, at the same and at another length: no new analysis.
    for duration_s in (3.0, 4.0):
        r = client.post("/v1/retime", json={"motion": walk, "duration_s": duration_s, "loop": True})
        assert r.status_code == 200, r.text[:300]
    assert analyses == [600]
    # A second async check of it reads the kept plan too.
    again = client.post("/v1/retime", json={"motion": walk, "duration_s": 4.0, "loop": True},
                        headers={"Prefer": "respond-async"})
    assert again.status_code == 202 and analyses == [600]


def test_a_stored_motion_analysed_on_upload_is_checked_without_a_new_analysis(client, analyses):
    walk = walk_motion(600)
    up = client.post("/v1/motions?analyse=true", json=motion_to_json(walk))
    assert up.status_code == 201 and up.json()["analysis"]["kept"] is True
    assert analyses == [600]
    taken = client.post("/v1/retime", json={"motion_id": up.json()["id"], **SHORT_LOOP},
                        headers={"Prefer": "respond-async"})
    assert taken.status_code == 202, taken.text[:300]
    assert analyses == [600]
    refused = client.post("/v1/retime", json={"motion_id": up.json()["id"], "duration_s": 0.5, "loop": True},
                          headers={"Prefer": "respond-async"})
    assert refused.status_code == 422 and "pace" in refused.json()["detail"]
    assert analyses == [600]


def test_with_the_cache_off_the_check_still_refuses_before_the_202(make_client, analyses):
    with make_client(analysis_cache_mb=0) as client:
        walk = motion_to_json(walk_motion(600))
        refused = client.post("/v1/retime", json={"motion": walk, "duration_s": 0.5, "loop": True},
                              headers={"Prefer": "respond-async"})
        assert refused.status_code == 422 and "pace" in refused.json()["detail"]
        assert analyses == [600]
        assert client.get("/v1/jobs").json()["total"] == 0


def test_the_plan_cache_is_measured_again_off_the_event_loop(client, monkeypatch):
    import asyncio
    import threading

    from service.analysis_cache import AnalysisCache

    where: list[tuple[str, bool]] = []
    remeasure = AnalysisCache.remeasure

    def spy(self: AnalysisCache, used: Any) -> None:
        try:
            asyncio.get_running_loop()
            on_loop = True
        except RuntimeError:
            on_loop = False
        where.append((threading.current_thread().name, on_loop))
        remeasure(self, used)

    monkeypatch.setattr(AnalysisCache, "remeasure", spy)
    walk = motion_to_json(walk_motion(300))
    for factor in (1.5, 2.0):
        assert client.post("/v1/retime", json={"motion": walk, "factor": factor}).status_code == 200
    assert len(where) == 2 and not any(on_loop for _, on_loop in where), where
    # the request ended after it: the table is counted at the plan's size now
    stats = client.app.state.analysis_cache.stats()
    assert stats.plans == 1 and stats.nbytes > 0
