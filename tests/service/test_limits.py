"""What one request may demand (issue 15 §3): memory estimated and refused
before any work, a body that must arrive in time, a cap on requests at once
that /healthz stays outside of, and the file-descriptor limit."""

from __future__ import annotations

import os
import resource
import socket
import subprocess
import sys
import time
from types import SimpleNamespace

import httpx
import numpy as np
import orjson
import pytest

from service.limits import MB, estimate_request_bytes, raise_fd_limit
from tests.conftest import ROOT
from tests.distributed.servers import free_port
from tests.service.conftest import assert_problem


def _harmonics(**kw):
    values = {"n_partials": 6, "include_series": True, "max_frames": 1000, "max_partials": None,
              "channels": None, "method": "stft", **kw}
    return SimpleNamespace(**values)


# -- memory ---------------------------------------------------------------------------


def test_the_issue_request_is_estimated_far_past_the_default_budget():
    need, parameter = estimate_request_bytes(
        "harmonics", _harmonics(n_partials=64, max_frames=20_000), n_channels=96, n_frames=20_000)
    assert need > 4 * 1024 * MB and parameter == "max_frames"  # the issue measured 7.7 GB before it failed
    # without the series, the decomposition alone still needs GBs: n_partials is the lever then
    need, parameter = estimate_request_bytes(
        "harmonics", _harmonics(n_partials=64, include_series=False), n_channels=96, n_frames=20_000)
    assert need > 1024 * MB and parameter == "n_partials"
    # the defaults on the same motion fit a 1 GB budget
    need, _ = estimate_request_bytes("harmonics", _harmonics(), n_channels=96, n_frames=20_000)
    assert need < 1024 * MB


def test_estimates_grow_with_what_drives_them():
    base = estimate_request_bytes("harmonics", _harmonics(), n_channels=8, n_frames=2000)[0]
    assert estimate_request_bytes("harmonics", _harmonics(n_partials=12), n_channels=8, n_frames=2000)[0] > base
    assert estimate_request_bytes("harmonics", _harmonics(), n_channels=16, n_frames=2000)[0] > base
    assert estimate_request_bytes("harmonics", _harmonics(channels=["a"]), n_channels=8, n_frames=2000)[0] < base
    retime = SimpleNamespace(factor=2.0, frames=None, duration_s=None, method="auto", channels=None)
    harmonic = SimpleNamespace(**{**vars(retime), "method": "harmonic"})
    lct = estimate_request_bytes("retime", retime, n_channels=8, n_frames=4000)[0]
    assert estimate_request_bytes("retime", harmonic, n_channels=8, n_frames=4000)[0] > 10 * lct


def test_the_issue_request_is_refused_through_http_before_any_work(client):
    motion = {"fps": 30.0, "channels": [f"J{c}.Zrotation" for c in range(96)],
              "data": np.zeros((96, 20_000), dtype=np.int8)}
    body = orjson.dumps({"motion": motion, "n_partials": 64, "max_frames": 20_000, "include_series": True},
                        option=orjson.OPT_SERIALIZE_NUMPY)
    started = time.monotonic()
    r = client.post("/v1/harmonics", content=body, headers={"Content-Type": "application/json"})
    problem = assert_problem(r, 422)
    assert problem["limit_name"] == "max_request_memory_mb" and problem["parameter"] == "max_frames"
    assert "CADENCE_MAX_REQUEST_MEMORY_MB" in problem["detail"] and problem["estimated_mb"] > 1024
    assert time.monotonic() - started < 30  # refused, not computed (the old path ran 45 s, then 500)


def test_memory_budget_is_a_setting_and_jobs_have_it_too(make_client, walk_json):
    with make_client(max_request_memory_mb=1) as client:
        r = client.post("/v1/harmonics", json={"motion": walk_json, "n_partials": 64})
        assert assert_problem(r, 422)["parameter"] in ("n_partials", "max_frames")
        r = client.post("/v1/jobs", json={"operation": "harmonics", "params": {"motion": walk_json,
                                                                              "n_partials": 64}})
        assert assert_problem(r, 422)["limit_name"] == "max_request_memory_mb"
    with make_client() as client:  # the default budget takes it
        assert client.post("/v1/harmonics", json={"motion": walk_json, "n_partials": 64}).status_code == 200


def test_max_frames_is_bounded_in_the_schema(client, walk_json):
    r = client.post("/v1/harmonics", json={"motion": walk_json, "max_frames": 10**12})
    assert "max_frames" in assert_problem(r, 422)["detail"]


# -- file descriptors ----------------------------------------------------------------------


def test_fd_limit_is_raised_to_what_the_cap_needs():
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    try:
        if hard != resource.RLIM_INFINITY and hard < 600:
            pytest.skip(f"the hard fd limit here is {hard}")
        resource.setrlimit(resource.RLIMIT_NOFILE, (256, hard))
        now, _ = raise_fd_limit(300, spare=44)
        assert now == 344 == resource.getrlimit(resource.RLIMIT_NOFILE)[0]
        assert raise_fd_limit(10)[0] == 344  # never lowered
    finally:
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


# -- a flood of stalled uploads against a real server -----------------------------------------


@pytest.fixture
def server(tmp_path):
    port = free_port()
    env = {**os.environ, "CADENCE_DATA_DIR": str(tmp_path / "data"), "CADENCE_WORKERS": "0",
           "CADENCE_MAX_CONCURRENT_REQUESTS": "8", "CADENCE_BODY_TIMEOUT_S": "1.5"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
         "--port", str(port), "--log-level", "warning"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 30
    while True:
        try:
            if httpx.get(url + "/healthz", timeout=1).status_code == 200:
                break
        except httpx.TransportError:
            pass
        assert proc.poll() is None, proc.stdout.read().decode()
        assert time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.1)
    yield port
    proc.terminate()
    proc.wait(20)


def _stalled_upload(port: int) -> socket.socket:
    """A POST whose headers promise 100 kB of body, of which 10 bytes come."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(b"POST /v1/motions HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-bvh\r\n"
              b"Content-Length: 100000\r\n\r\nHIERARCHY\n")
    return s


def _answer(s: socket.socket) -> bytes:
    data = b""
    try:
        while b"\r\n\r\n" not in data or len(data) < data.index(b"\r\n\r\n") + 20:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    except socket.timeout:
        pass
    return data


def test_stalled_uploads_get_503_past_the_cap_408_in_time_and_healthz_stays_up(server):
    port = server
    stalled = [_stalled_upload(port) for _ in range(24)]
    try:
        time.sleep(0.3)
        # liveness answers during the flood, at once
        started = time.monotonic()
        assert httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=5).status_code == 200
        assert time.monotonic() - started < 1.0
        answers = [_answer(s) for s in stalled]
    finally:
        for s in stalled:
            s.close()
    statuses = [a.split(b" ", 2)[1] if a.startswith(b"HTTP/1.1 ") else a[:40] for a in answers]
    assert statuses.count(b"503") == 16 and statuses.count(b"408") == 8, statuses
    for a in answers:
        assert b"content-type: application/problem+json" in a.lower()
    refused = next(a for a in answers if b" 503 " in a[:13])
    assert b"retry-after: 1" in refused.lower() and b"CADENCE_MAX_CONCURRENT_REQUESTS" in refused
    timed_out = next(a for a in answers if b" 408 " in a[:13])
    assert b"CADENCE_BODY_TIMEOUT_S" in timed_out
    # and the server serves again once the flood is gone
    assert httpx.get(f"http://127.0.0.1:{port}/v1/motions", timeout=5).status_code == 200
