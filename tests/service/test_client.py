"""The typed client, sync and async, against a live app: a real uvicorn on
loopback (with its lifespan and one worker process), and TestClient as the
sync transport for the 429 path."""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
import time
from pathlib import Path
from typing import Any, Iterator

import httpx
import pytest
import uvicorn
from fastapi.testclient import TestClient

from motioncore import format_bvh, motion_to_json, parse_bvh
from service.app import create_app
from service.client import (AsyncCadenceClient, CadenceAPIError, CadenceClient, CadenceConnectionError, JobTimeoutError,
                            RetryPolicy, is_done)
from service.settings import Settings
from tests.service.conftest import walk_motion

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def live_server(settings: Settings) -> Iterator[str]:
    """The base URL of a real uvicorn on loopback running ``create_app(settings)``,
    in a thread of this process, with the lifespan."""
    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(create_app(settings), host="127.0.0.1", port=port,
                                           log_level="warning", lifespan="on"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.02)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(30)


@pytest.fixture(scope="module")
def server_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A real uvicorn on loopback, in a thread of this process, with the lifespan."""
    with live_server(Settings(data_dir=tmp_path_factory.mktemp("client") / "data", workers=1)) as url:
        yield url


@pytest.fixture
def walk_file(tmp_path: Path) -> Path:
    path = tmp_path / "walk.bvh"
    path.write_text(format_bvh(walk_motion(120)))
    return path


def test_sync_client_motions_and_operations(server_url: str, walk_file: Path) -> None:
    with CadenceClient(server_url) as cadence:
        assert cadence.health()["status"] == "ok"
        assert cadence.ready() is not None
        stored = cadence.upload_motion(walk_file)
        # Content-addressed: the same motion by bytes, as text or as its JSON form has the same id.
        assert cadence.upload_motion(walk_file.read_bytes())["id"] == stored["id"]
        assert cadence.upload_motion(motion_to_json(parse_bvh(walk_file.read_text())))["id"] == stored["id"]
        assert stored["n_frames"] == 120
        assert stored["name"] == walk_file.name  # a path uploads under its file name
        named = cadence.upload_motion(format_bvh(walk_motion(121)), name="take 2.bvh")
        assert named["name"] == "take 2.bvh"

        page = cadence.list_motions(limit=10)
        assert stored["id"] in [m["id"] for m in page["items"]] and page["limit"] == 10
        as_json = cadence.get_motion(stored["id"])
        assert len(as_json["data"]) == len(as_json["channels"]) == 15
        as_bvh = cadence.get_motion(stored["id"], accept="bvh")
        assert parse_bvh(as_bvh).n_frames == 120

        by_file = cadence.cycles(bvh=walk_file, track=False)
        by_id = cadence.cycles(motion_id=stored["id"], track=False)
        assert by_file["period_frames"] == pytest.approx(by_id["period_frames"]) == pytest.approx(30.0, rel=0.05)

        # The LCT image goes back to the motion it came from (perfect reconstruction).
        image = cadence.lct(motion_id=stored["id"], block_length=30)
        back = cadence.lct_inverse(image)["motion"]
        assert len(back["data"]) == 15 and len(back["data"][0]) == 120
        source = as_json["data"]
        assert max(abs(a - b) for row_a, row_b in zip(back["data"], source) for a, b in zip(row_a, row_b)) < 1e-6

        with pytest.raises(CadenceAPIError) as missing:
            cadence.get_motion("no-such-motion")
        assert missing.value.status == 404 and missing.value.problem["status"] == 404
        assert "no-such-motion" in missing.value.detail
        with pytest.raises(ValueError):
            cadence.cycles(motion_id=stored["id"], bvh=walk_file)


def test_sync_client_jobs(server_url: str, walk_file: Path) -> None:
    with CadenceClient(server_url) as cadence:
        motion_id = cadence.upload_motion(walk_file)["id"]
        job = cadence.submit_job("cycles", {"motion_id": motion_id, "track": False})
        assert job["operation"] == "cycles" and job["status"] == "queued"
        seen: list[float] = []
        done = cadence.wait_for_job(job["id"], timeout=60, poll_s=0.05,
                                    on_progress=lambda j: seen.append(j["progress"]))
        assert done["status"] == "succeeded" and is_done(done) and done["progress"] == 1.0 and seen[-1] == 1.0
        assert done["finished_at"] >= done["started_at"] >= done["created_at"]  # ISO 8601, as the API sends
        assert cadence.get_job_result(job["id"])["period_frames"] == pytest.approx(30.0, rel=0.05)
        assert job["id"] in [j["id"] for j in cadence.list_jobs(status="succeeded")["items"]]

        # Prefer: respond-async through an operation method gives a Job too.
        async_job = cadence.cycles(motion_id=motion_id, track=False, respond_async=True)
        assert set(async_job) >= {"id", "status", "links"}
        assert cadence.wait_for_job(async_job["id"], timeout=60, poll_s=0.05)["status"] == "succeeded"

        # A long batch: wait_for_job times out with the last state, then cancel stops it.
        batch = cadence.submit_batch("cycles", [motion_id] * 5000, {"track": False})
        with pytest.raises(JobTimeoutError) as timed_out:
            cadence.wait_for_job(batch["id"], timeout=0.2, poll_s=0.05)
        assert timed_out.value.job["id"] == batch["id"] and not is_done(timed_out.value.job)
        cadence.cancel_job(batch["id"])
        assert cadence.wait_for_job(batch["id"], timeout=30, poll_s=0.05)["status"] == "cancelled"
        with pytest.raises(CadenceAPIError) as not_done:
            cadence.get_job_result(batch["id"])
        assert not_done.value.status == 409

        with pytest.raises(CadenceAPIError) as unknown:
            cadence.submit_job("levitate", {})
        assert unknown.value.status == 422 and "cycles" in unknown.value.problem["known"]


def test_sync_client_filter_unit_gain_is_identity(server_url: str, walk_file: Path) -> None:
    with CadenceClient(server_url) as cadence:
        motion_id = cadence.upload_motion(walk_file)["id"]
        source = cadence.get_motion(motion_id)["data"]
        out = cadence.filter(motion_id=motion_id, filter="equalize", bands=[{"lo_hz": 0.0, "hi_hz": 1e3, "gain": 1.0}])
        data = out["motion"]["data"]
        assert len(data) == len(source) and len(data[0]) == len(source[0])
        assert max(abs(a - b) for ra, rb in zip(data, source) for a, b in zip(ra, rb)) < 1e-6
        as_bvh = cadence.filter(bvh=walk_file, filter="texture_gain", gain=1.0, accept="bvh")
        assert parse_bvh(as_bvh).n_frames == 120


def test_sync_client_retime(server_url: str, walk_file: Path) -> None:
    with CadenceClient(server_url) as cadence:
        out = cadence.retime(bvh=walk_file, duration_s=6.0, accept="bvh")
        assert parse_bvh(out).n_frames == 180  # 6 s at 30 fps
        as_json = cadence.retime(motion=walk_motion(120), factor=2.0)
        assert len(as_json["motion"]["data"][0]) == 240 and "report" in as_json


def _frame_time_of(bvh: str) -> float:
    return float(next(s for s in bvh.splitlines() if s.startswith("Frame Time:")).split(":", 1)[1])


def test_client_fps_on_every_method_that_returns_a_motion(server_url: str, walk_file: Path) -> None:
    with CadenceClient(server_url) as cadence:
        # retime: 120 frames at 30 fps, x2 = 8 s, at 60 fps = 480 frames; as BVH (multipart) and JSON.
        bvh = cadence.retime(bvh=walk_file, factor=2.0, fps=60, accept="bvh")
        assert _frame_time_of(bvh) == 1 / 60 and parse_bvh(bvh).n_frames == 480
        answer = cadence.retime(motion=walk_motion(120), factor=2.0, fps=60)
        assert answer["motion"]["fps"] == 60 and len(answer["motion"]["data"][0]) == 480
        assert answer["frame_rate"]["input_fps"] == 30 and answer["frame_rate"]["n_frames_in"] == 240
        assert "frame_rate" not in cadence.retime(motion=walk_motion(120), factor=2.0)

        filtered = cadence.filter(bvh=walk_file, filter="texture_gain", gain=1.0, fps=15, accept="bvh")
        assert _frame_time_of(filtered) == 1 / 15 and parse_bvh(filtered).n_frames == 60

        image = cadence.lct(bvh=walk_file, block_length=30)
        back = cadence.lct_inverse(image, output_fps=15)
        assert back["motion"]["fps"] == 15 and len(back["motion"]["data"][0]) == 60
        assert back["frame_rate"]["input_fps"] == 30  # the image's own rate, sent as fps

        with pytest.raises(CadenceAPIError) as bad:
            cadence.retime(bvh=walk_file, factor=2.0, fps=0)
        assert bad.value.status == 422 and "fps" in bad.value.detail


def test_async_client_fps(server_url: str, walk_file: Path) -> None:
    async def scenario() -> None:
        async with AsyncCadenceClient(server_url) as cadence:
            bvh = await cadence.retime(bvh=walk_file, duration_s=3.0, fps=24, accept="bvh")
            assert _frame_time_of(bvh) == 1 / 24 and parse_bvh(bvh).n_frames == 72
            filtered = await cadence.filter(motion=walk_motion(120), filter="texture_gain", gain=1.0, fps=60)
            assert len(filtered["motion"]["data"][0]) == 240

    asyncio.run(scenario())


def test_async_client(server_url: str, walk_file: Path) -> None:
    async def scenario() -> None:
        async with AsyncCadenceClient(server_url) as cadence:
            assert (await cadence.health())["status"] == "ok"
            motion_id = (await cadence.upload_motion(walk_file))["id"]
            analysis = await cadence.cycles(motion_id=motion_id, track=False)
            assert analysis["period_frames"] == pytest.approx(30.0, rel=0.05)
            jobs = [await cadence.submit_job("cycles", {"motion_id": motion_id, "track": False}) for _ in range(2)]
            finished = await asyncio.gather(*(cadence.wait_for_job(j["id"], timeout=60, poll_s=0.05)
                                              for j in jobs))
            assert [j["status"] for j in finished] == ["succeeded", "succeeded"]
            result = await cadence.get_job_result(jobs[0]["id"])
            assert result == analysis
            page = await cadence.list_jobs(limit=1)
            assert len(page["items"]) == 1 and page["total"] >= 2
            with pytest.raises(CadenceAPIError) as missing:
                await cadence.get_job("nope")
            assert missing.value.status == 404

    asyncio.run(scenario())


def test_client_over_testclient_transport_sees_429_retry_after(tmp_path: Path) -> None:
    app = create_app(Settings(data_dir=tmp_path / "data", workers=0, max_queued_jobs=1))
    with TestClient(app) as http, CadenceClient(http_client=http, retries=0) as cadence:
        motion_id = cadence.upload_motion(motion_to_json(walk_motion(120)))["id"]
        first = cadence.submit_job("cycles", {"motion_id": motion_id})
        with pytest.raises(CadenceAPIError) as full:
            cadence.submit_job("cycles", {"motion_id": motion_id})
        assert full.value.status == 429 and full.value.retry_after_s is not None and full.value.retry_after_s >= 1
        cancelled = cadence.cancel_job(first["id"])
        assert cancelled["status"] == "cancelled" and cancelled["cancel_requested"]


# -- retries, connection errors, keys: a scripted transport, no sleeping ----------------------


def _scripted(answers: list[httpx.Response], seen: list[httpx.Request]) -> httpx.MockTransport:
    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        return answers.pop(0)
    return httpx.MockTransport(handler)


PROBLEM_429 = {"type": "urn:cadence:problem:queue-full", "title": "Too Many Requests", "status": 429}
JOB = {"id": "j1", "operation": "cycles", "status": "queued", "progress": 0.0, "created_at": "2026-01-01T00:00:00Z",
       "started_at": None, "finished_at": None, "cancel_requested": False, "attempts": 0, "error": None,
       "links": {"self": "/v1/jobs/j1"}}


@pytest.fixture
def slept(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    import service.client as client_module

    delays: list[float] = []
    monkeypatch.setattr(client_module, "_sleep", delays.append)

    async def record(delay: float) -> None:
        delays.append(delay)
    monkeypatch.setattr(client_module, "_async_sleep", record)
    return delays


def test_429_and_503_are_retried_honouring_retry_after_then_backoff(slept: list[float]) -> None:
    seen: list[httpx.Request] = []
    answers = [httpx.Response(429, json=PROBLEM_429, headers={"Retry-After": "2"}),
               httpx.Response(503, json={"title": "Store not open", "status": 503}),
               httpx.Response(202, json=JOB)]
    http = httpx.Client(base_url="http://cadence.test", transport=_scripted(answers, seen))
    with CadenceClient(http_client=http, retries=RetryPolicy(retries=3, backoff_s=0.25)) as cadence:
        job = cadence.submit_job("cycles", {"motion_id": "m"})
    assert job["id"] == "j1" and len(seen) == 3
    assert slept == [2.0, 0.5]  # Retry-After, then backoff_s * 2**1
    assert all(r.content == seen[0].content for r in seen)  # the same body every time


def test_retries_give_up_and_raise_the_last_answer(slept: list[float]) -> None:
    seen: list[httpx.Request] = []
    answers = [httpx.Response(429, json=PROBLEM_429, headers={"Retry-After": "1"}) for _ in range(3)]
    http = httpx.Client(base_url="http://cadence.test", transport=_scripted(answers, seen))
    with CadenceClient(http_client=http, retries=2) as cadence, pytest.raises(CadenceAPIError) as error:
        cadence.submit_job("cycles", {})
    assert error.value.status == 429 and error.value.retry_after_s == 1.0
    assert len(seen) == 3 and slept == [1.0, 1.0]


def test_retries_off_and_retry_after_longer_than_the_cap_are_not_waited(slept: list[float]) -> None:
    for retries, retry_after in ((0, "1"), (RetryPolicy(retries=5, max_retry_wait_s=10), "3600")):
        seen: list[httpx.Request] = []
        answers = [httpx.Response(429, json=PROBLEM_429, headers={"Retry-After": retry_after})]
        http = httpx.Client(base_url="http://cadence.test", transport=_scripted(answers, seen))
        with CadenceClient(http_client=http, retries=retries) as cadence, pytest.raises(CadenceAPIError):
            cadence.submit_job("cycles", {})
        assert len(seen) == 1
    assert slept == []
    # Other errors are never retried.
    seen = []
    http = httpx.Client(base_url="http://cadence.test",
                        transport=_scripted([httpx.Response(422, json={"status": 422, "title": "x"})], seen))
    with CadenceClient(http_client=http) as cadence, pytest.raises(CadenceAPIError):
        cadence.submit_job("cycles", {})
    assert len(seen) == 1 and slept == []


def test_retry_after_as_an_http_date(slept: list[float]) -> None:
    from email.utils import format_datetime
    from datetime import datetime, timedelta, timezone

    when = format_datetime(datetime.now(timezone.utc) + timedelta(seconds=20), usegmt=True)
    seen: list[httpx.Request] = []
    answers = [httpx.Response(503, json={"status": 503, "title": "x"}, headers={"Retry-After": when}),
               httpx.Response(200, json={"status": "ok"})]
    http = httpx.Client(base_url="http://cadence.test", transport=_scripted(answers, seen))
    with CadenceClient(http_client=http) as cadence:
        assert cadence.health() == {"status": "ok"}
    assert len(slept) == 1 and 15 < slept[0] <= 20


def test_async_client_retries_too(slept: list[float]) -> None:
    seen: list[httpx.Request] = []
    answers = [httpx.Response(429, json=PROBLEM_429, headers={"Retry-After": "0"}), httpx.Response(202, json=JOB)]

    async def scenario() -> None:
        def handler(request: httpx.Request) -> httpx.Response:
            seen.append(request)
            return answers.pop(0)
        http = httpx.AsyncClient(base_url="http://cadence.test", transport=httpx.MockTransport(handler))
        async with AsyncCadenceClient(http_client=http) as cadence:
            assert (await cadence.submit_job("cycles", {}))["id"] == "j1"
    asyncio.run(scenario())
    assert len(seen) == 2 and slept == [0.0]


def test_wait_for_job_asks_the_server_to_hold_and_does_not_sleep_when_it_did(slept: list[float]) -> None:
    seen: list[httpx.Request] = []
    answers = [httpx.Response(200, json=JOB, headers={"Preference-Applied": "wait=30"}),
               httpx.Response(200, json={**JOB, "status": "succeeded", "progress": 1.0},
                              headers={"Preference-Applied": "wait=30"})]
    http = httpx.Client(base_url="http://cadence.test", transport=_scripted(answers, seen))
    with CadenceClient(http_client=http) as cadence:
        done = cadence.wait_for_job("j1", timeout=120, poll_s=0.5)
    assert done["status"] == "succeeded"
    assert [r.headers["prefer"] for r in seen] == ["wait=30", "wait=30"]
    assert slept == []  # the server held each answer: no client-side sleep between them


def test_a_dead_server_is_one_connection_error_naming_the_url() -> None:
    url = f"http://127.0.0.1:{_free_port()}"  # nothing listens there
    with CadenceClient(url, retries=0) as cadence, pytest.raises(CadenceConnectionError) as error:
        cadence.health()
    assert url in str(error.value) and error.value.url.rstrip("/") == url


def test_api_key_is_sent_as_a_bearer_token(tmp_path: Path) -> None:
    app = create_app(Settings(data_dir=tmp_path / "data", workers=0, api_keys=["k-123"]))
    with TestClient(app) as http:
        with CadenceClient(http_client=http) as anonymous, pytest.raises(CadenceAPIError) as refused:
            anonymous.list_motions()
        assert refused.value.status == 401
    with TestClient(app) as http, CadenceClient(http_client=http, api_key="k-123") as cadence:
        assert cadence.list_motions()["total"] == 0
        assert cadence.health()["status"] == "ok"


def test_version_and_py_typed_ship_with_the_package() -> None:
    from importlib.metadata import files, version

    import service.client

    assert service.client.__version__ == version("cadence")
    shipped = {str(f) for f in files("cadence") or []}
    source_tree = Path(service.client.__file__).with_name("py.typed")
    assert source_tree.is_file() or any(f.endswith("service/py.typed") for f in shipped)


def test_harmonics_result_types_every_key_the_server_sends(server_url: str, walk_file: Path) -> None:
    """``HarmonicsResult`` names every key of a live ``/v1/harmonics`` answer
    (h-user11: trend, residual, times_s and six more were missing, so a
    user's mypy refused ``h["trend"]``), and its groups are ``HarmonicGroup``."""
    from service.client import HarmonicGroup, HarmonicsResult

    with CadenceClient(server_url) as cadence:
        answer = cadence.harmonics(bvh=walk_file, n_partials=2)
    missing = set(answer) - set(HarmonicsResult.__annotations__)
    assert not missing, f"HarmonicsResult lacks {sorted(missing)}"
    assert {"trend", "residual", "times_s", "phase_relations"} <= set(answer)
    assert answer["groups"] and all(set(g) == set(HarmonicGroup.__annotations__) for g in answer["groups"])
    assert isinstance(answer["mean_fundamental_hz"], list)
