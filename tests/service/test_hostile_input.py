"""Hostile input over HTTP (issue 15 §1, §2, §3's error echo, §5): each
reproduction of the issue answers a clear 4xx problem+json, fast, or works.

The /healthz latency test runs a real ``uvicorn --factory`` process (the GIL
and the event loop are the server's own, not shared with the test client).
"""

from __future__ import annotations

import math
import os
import socket
import subprocess
import sys
import threading
import time
from typing import Any, Iterator

import httpx
import numpy as np
import pytest

from motioncore import format_bvh, motion_to_json
from service.settings import Settings
from tests.conftest import ROOT
from tests.service.conftest import assert_problem, walk_motion

HEAD = (
    "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
    " End Site\n {\n OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n"
)
# The reproduction: a 30 KB run of digits ending in a letter.
HOSTILE_DIGITS = (HEAD + "0 0 " + "9" * 30000 + "x\n").encode()


# -- §1: the hostile upload -----------------------------------------------------


def test_the_30kb_digit_run_answers_422_at_once_naming_line_and_column(client):
    start = time.perf_counter()
    r = client.post("/v1/motions", files={"file": ("r.bvh", HOSTILE_DIGITS)})
    elapsed = time.perf_counter() - start
    body = assert_problem(r, 422)
    assert (body["line"], body["column"]) == (14, 5)
    assert elapsed < 0.5, f"{elapsed:.2f} s"
    assert len(r.content) < 1000  # the 30 kB token is not echoed


@pytest.mark.parametrize("where", ["offset", "frame_time"])
def test_long_header_tokens_answer_422_at_once(client, where):
    text = HEAD.replace(" OFFSET 0 0 0", " OFFSET 0 0 " + "9" * 30000 + "x") if where == "offset" \
        else HEAD.replace("0.033333", "9" * 30000 + "x")
    start = time.perf_counter()
    body = assert_problem(client.post("/v1/motions", files={"file": ("r.bvh", text + "0 0 0\n")}), 422)
    assert time.perf_counter() - start < 0.5
    assert body["line"] == (4 if where == "offset" else 13) and len(body["detail"]) < 300


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """``uvicorn --factory service.app:create_app`` in its own process."""
    port = _free_port()
    env = {**os.environ, "CADENCE_DATA_DIR": str(tmp_path_factory.mktemp("hostile") / "data"),
           "CADENCE_WORKERS": "0"}
    server = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
         "--port", str(port), "--log-level", "warning"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                if httpx.get(f"{base}/healthz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert server.poll() is None, server.stdout.read().decode()  # type: ignore[union-attr]
            assert time.monotonic() < deadline, "uvicorn did not start"
            time.sleep(0.1)
        yield base
    finally:
        server.terminate()
        server.wait(timeout=30)


# The goal is p99 < 50 ms; this shared 2-core machine (and CI beside
# other work) adds scheduling noise of its own, so the test asserts a looser
# bound that still tells a stalled loop (the old parser: 47 s) from a live one.
# bench/fuzz.py --healthz measures the figure against the 50 ms goal.
HEALTHZ_P99_BOUND_S = 0.1


@pytest.mark.slow
def test_healthz_stays_fast_while_four_hostile_uploads_run(live_server):
    stop = threading.Event()
    answers: list[tuple[int, float]] = []

    def upload() -> None:
        with httpx.Client(timeout=30) as c:
            while not stop.is_set():
                start = time.perf_counter()
                r = c.post(f"{live_server}/v1/motions", files={"file": ("r.bvh", HOSTILE_DIGITS)})
                answers.append((r.status_code, time.perf_counter() - start))

    threads = [threading.Thread(target=upload) for _ in range(4)]
    for t in threads:
        t.start()
    latencies = []
    try:
        time.sleep(0.2)
        with httpx.Client(timeout=10) as c:
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:
                start = time.perf_counter()
                assert c.get(f"{live_server}/healthz").status_code == 200
                latencies.append(time.perf_counter() - start)
                time.sleep(0.005)
    finally:
        stop.set()
        for t in threads:
            t.join(30)
    latencies.sort()
    p99 = latencies[int(0.99 * (len(latencies) - 1))]
    assert len(latencies) >= 50
    assert answers and {status for status, _ in answers} == {422}
    assert p99 < HEALTHZ_P99_BOUND_S, f"/healthz p99 {p99 * 1e3:.1f} ms over {len(latencies)} requests"
    assert np.median([t for _, t in answers]) < 0.5


# -- §2: the five kinds of 500 ---------------------------------------------------


def _bvh_with(walk_bvh: bytes, *, frame_time: str | None = None) -> bytes:
    text = walk_bvh.decode()
    if frame_time is not None:
        lines = text.split("\n")
        index = next(i for i, line in enumerate(lines) if line.startswith("Frame Time:"))
        lines[index] = f"Frame Time: {frame_time}"
        text = "\n".join(lines)
    return text.encode()


@pytest.mark.parametrize("path", ["/v1/retime", "/v1/motions"])
def test_frame_time_1e_300_is_a_422_naming_the_range(client, walk_bvh, path):
    data = {"factor": "1.5"} if path == "/v1/retime" else None
    body = assert_problem(client.post(path, files={"file": ("w.bvh", _bvh_with(walk_bvh, frame_time="1e-300"))},
                                      data=data), 422)
    assert "frame time '1e-300' is outside [1e-06, 3600] s" in body["detail"] and body["line"]


def test_fps_1e300_in_json_is_a_422_naming_fps(client, walk_json):
    motion = {**{k: v for k, v in walk_json.items() if k != "frame_time"}, "fps": 1e300}
    body = assert_problem(client.post("/v1/retime", json={"motion": motion, "factor": 2}), 422)
    assert "fps 1e+300 is outside" in body["detail"] and body["field"] == "motion.fps"


@pytest.mark.parametrize("value", [1e308, 1e200, -2e9])
@pytest.mark.parametrize("path", ["/v1/harmonics", "/v1/filter", "/v1/retime"])
def test_values_beyond_the_range_are_a_422_naming_channel_and_frame(client, walk_json, value, path):
    motion = {**walk_json, "data": [list(row) for row in walk_json["data"]]}
    motion["data"][4][7] = value
    extra = {"/v1/harmonics": {}, "/v1/filter": {"filter": "texture_gain", "gain": 0.5},
             "/v1/retime": {"factor": 1.5}}[path]
    body = assert_problem(client.post(path, json={"motion": motion, **extra}), 422)
    assert f"channel {walk_json['channels'][4]!r} (4), frame 7" in body["detail"]
    assert "non-finite" not in body["detail"] and "±1e+09" in body["detail"]


def test_a_bvh_value_beyond_the_range_names_line_channel_and_frame(client, walk):
    lines = format_bvh(walk).split("\n")
    first = lines.index("MOTION") + 3
    values = lines[first + 5].split(" ")
    values[2] = "1e308"
    lines[first + 5] = " ".join(values)
    body = assert_problem(client.post("/v1/motions", files={"file": ("w.bvh", "\n".join(lines))}), 422)
    assert body["line"] == first + 6 and "frame 5 (0-based" in body["detail"] and "Hips.Zposition" in body["detail"]


def _finite(value: Any) -> bool:
    """No NaN/inf anywhere (orjson writes them as null: a null inside a list of
    numbers is one)."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        if any(v is None for v in value) and any(isinstance(v, float) for v in value):
            return False
        return all(_finite(v) for v in value)
    return True


@pytest.mark.parametrize("shape", ["offset", "amplitude", "spike"])
def test_every_operation_is_finite_near_the_bound(client, shape):
    """Inside the range (half the bound: a filter's overshoot stays inside), every
    operation answers 200 with finite numbers."""
    walk = walk_motion(240)
    data = np.array(walk.data)
    bound = 0.5e9
    if shape == "offset":
        data[0] += bound - data[0].max()
    elif shape == "amplitude":
        data[4] = data[4] / np.abs(data[4]).max() * bound
    else:
        data[7, 100] = -bound
    motion = motion_to_json(walk.with_data(data))
    calls = [("/v1/harmonics", {"include_series": True, "n_partials": 8}),
             ("/v1/filter", {"filter": "texture_gain", "gain": 0.5}),
             ("/v1/filter", {"filter": "equalize", "bands": [{"lo_hz": 1, "hi_hz": 5, "gain": 0.5}]}),
             ("/v1/cycles", {}),
             *[("/v1/retime", {"factor": f, "method": m}) for m in ("auto", "reparam", "resample", "harmonic")
               for f in (0.25, 1.7, 8)]]
    for path, params in calls:
        r = client.post(path, json={"motion": motion, **params})
        assert r.status_code == 200, (path, params, r.text[:300])
        body = r.json()
        assert _finite(body), (path, params)


def test_a_result_that_leaves_the_range_is_a_422_saying_so(client, walk_json):
    loud = {**walk_json, "data": [[1000.0 * v for v in row] for row in walk_json["data"]]}  # up to 9e4
    r = client.post("/v1/filter", json={"motion": loud, "filter": "equalize",
                                          "bands": [{"lo_hz": 0, "hi_hz": 15, "gain": 1e6}]})
    body = assert_problem(r, 422)
    assert body["detail"].startswith("the result of filter leaves the range of a motion") and "±1e+09" in body["detail"]


@pytest.mark.parametrize("name", ["日本.bvh", "😀.bvh", "a\x01b.bvh", "a\"; filename*=UTF-8''evil.exe; x=\".bvh",
                                  "../../etc/passwd.bvh", "x" * 250 + ".bvh"])
def test_retime_download_names_are_safe_and_never_500(client, walk_bvh, name):
    r = client.post("/v1/retime", files={"file": (name, walk_bvh)}, data={"factor": "1.5"},
                    headers={"accept": "application/x-bvh"})
    assert r.status_code == 200, r.text[:300]
    disposition = r.headers["content-disposition"]
    disposition.encode("ascii")  # a header is ASCII
    assert disposition.startswith('attachment; filename="') and disposition.count('"') == 2
    assert disposition.count("filename*=") <= 1
    quoted = disposition.split('"')[1]
    assert all(ch.isalnum() or ch in " ._-+,()[]" for ch in quoted), quoted
    if "filename*=" in disposition:
        from urllib.parse import unquote

        exact = unquote(disposition.split("filename*=UTF-8''", 1)[1])
        assert exact.endswith("_retimed.bvh") and "/" not in exact


def test_motion_and_retime_downloads_share_the_helper(client, walk_bvh):
    stored = client.post("/v1/motions", params={"name": "日本.bvh"}, content=walk_bvh,
                         headers={"content-type": "application/x-bvh"}).json()
    got = client.get(f"/v1/motions/{stored['id']}", headers={"accept": "application/x-bvh"})
    assert got.headers["content-disposition"] == \
        "attachment; filename=\"__.bvh\"; filename*=UTF-8''%E6%97%A5%E6%9C%AC.bvh"


# -- §3 (last bullet): what an error echoes is bounded ----------------------------


def test_a_5mb_unknown_json_key_gives_a_small_422(client, walk_json):
    key = "k" * (5 * 1024 * 1024)
    r = client.post("/v1/retime", json={"motion": walk_json, "factor": 2, key: 1})
    body = assert_problem(r, 422)
    assert len(r.content) < 4096, len(r.content)
    assert body["errors"][0]["loc"][-1].startswith("kkkk") and "characters" in body["errors"][0]["loc"][-1]


def test_a_long_motion_id_is_not_echoed_whole(client):
    r = client.post("/v1/retime", files={"file": ("", b"")}, data={"motion_id": "m" * 100_000, "factor": "2"})
    assert r.status_code in (404, 422) and len(r.content) < 4096


# -- §5: the async paths run the synchronous checks --------------------------------


def _no_cycle(n_frames: int) -> dict[str, Any]:
    """A clip without a cycle: a slow quadratic drift."""
    t = np.arange(n_frames) / n_frames
    return {"fps": 30, "channels": ["a", "b"], "data": [(t**2).tolist(), (t**3).tolist()]}


ASYNC_CASES = {
    "factor_range": ("retime", lambda walk: {"motion": walk, "factor": 50}, "factor_range"),
    "output_frames": ("retime", lambda walk: {"motion": walk, "frames": 900}, "max_frames"),
    "lct_needs_a_cycle": ("retime", lambda walk: {"motion": _no_cycle(200), "factor": 1.5, "method": "lct"},
                          "needs a cycle"),
    "harmonic_retime_16_frames": ("retime", lambda walk: {"motion": {**walk, "data": [r[:10] for r in walk["data"]]},
                                                          "factor": 1.5, "method": "harmonic"}, "16 frames"),
    "harmonics_16_frames": ("harmonics", lambda walk: {"motion": {**walk, "data": [r[:10] for r in walk["data"]]}},
                            "16 frames"),
    "lct_block_from_no_cycle": ("lct", lambda walk: {"motion": _no_cycle(200)}, "no fundamental cycle"),
    "unknown_channel": ("harmonics", lambda walk: {"motion": walk, "channels": ["nope"]}, "nope"),
}


def _sync_detail(client: Any, op: str, params: dict[str, Any]) -> str:
    path = {"lct_inverse": "/v1/lct/inverse"}.get(op, f"/v1/{op}")
    return assert_problem(client.post(path, json=params), 422).get("detail", "")


@pytest.mark.parametrize("case", sorted(ASYNC_CASES))
def test_prefer_respond_async_refuses_what_the_sync_call_refuses(make_client, walk_json, case):
    op, make, expected = ASYNC_CASES[case]
    params = make(walk_json)
    with make_client(max_frames=800) as c:
        sync = c.post(f"/v1/{op}", json=params)
        sync_body = assert_problem(sync, 422)
        assert expected in sync_body["detail"] or sync_body.get("limit_name") == expected
        r = c.post(f"/v1/{op}", json=params, headers={"prefer": "respond-async"})
        body = assert_problem(r, 422)
        assert body["detail"] == sync_body["detail"]
        assert c.get("/v1/jobs").json()["total"] == 0  # nothing was queued


@pytest.mark.parametrize("case", sorted(ASYNC_CASES))
def test_post_jobs_refuses_what_the_sync_call_refuses(make_client, walk_json, case):
    op, make, _ = ASYNC_CASES[case]
    params = make(walk_json)
    with make_client(max_frames=800) as c:
        sync_body = assert_problem(c.post(f"/v1/{op}", json=params), 422)
        body = assert_problem(c.post("/v1/jobs", json={"operation": op, "params": params}), 422)
        assert body["detail"] == sync_body["detail"]
        assert c.get("/v1/jobs").json()["total"] == 0


def test_async_paths_still_accept_what_the_sync_call_accepts(make_client, walk_json):
    with make_client() as c:
        for op, params in (("retime", {"motion": walk_json, "factor": 1.5, "method": "lct"}),
                           ("harmonics", {"motion": walk_json}), ("lct", {"motion": walk_json})):
            assert c.post(f"/v1/{op}", json=params).status_code == 200
            assert c.post(f"/v1/{op}", json=params, headers={"prefer": "respond-async"}).status_code == 202
            assert c.post("/v1/jobs", json={"operation": op, "params": params}).status_code == 202


# -- issue 13 leftover: the server's factor range lies inside the core's ----------


def test_a_factor_range_wider_than_the_core_is_refused_at_startup(monkeypatch):
    from pydantic import ValidationError

    from motioncore.retime import FACTOR_RANGE

    monkeypatch.setenv("CADENCE_MAX_FACTOR", "12")
    with pytest.raises(ValidationError, match=r"within the retime core's factor range \[0.25, 8\]"):
        Settings()
    with pytest.raises(ValidationError):
        Settings(min_factor=0.1)
    monkeypatch.delenv("CADENCE_MAX_FACTOR")
    assert (Settings().min_factor, Settings().max_factor) == FACTOR_RANGE


def test_every_factor_the_server_accepts_the_core_accepts(client, walk_json):
    from motioncore.retime import FACTOR_RANGE

    for factor in (*FACTOR_RANGE, 8.0):
        assert client.post("/v1/retime", json={"motion": walk_json, "factor": factor}).status_code == 200
    body = assert_problem(client.post("/v1/retime", json={"motion": walk_json, "factor": 10}), 422)
    assert body["limit_name"] == "factor_range"


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.text(st.characters(blacklist_categories=("Cs",)), min_size=1, max_size=40))
def test_any_upload_name_gives_a_safe_download_name(client, walk_bvh, name):
    """Fuzzed file names (non-Latin-1, controls, quotes): the BVH answer is 200
    with an ASCII header whose quoted fallback holds no quote or separator."""
    r = client.post("/v1/retime", files={"file": (name + ".bvh", walk_bvh)}, data={"factor": "1.5"},
                    headers={"accept": "application/x-bvh"})
    assert r.status_code == 200, (name, r.text[:300])
    disposition = r.headers["content-disposition"]
    disposition.encode("ascii")
    assert disposition.count('"') == 2 and disposition.count(";") <= 2
