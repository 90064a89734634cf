"""POST /v1/retime over HTTP: JSON and multipart, BVH out, limits; and the
README's curl line against a real ``uvicorn --factory`` process."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from motioncore import format_bvh, parse_bvh
from tests.conftest import ROOT
from tests.service.conftest import PERIOD_FRAMES, assert_problem



def test_retime_json_duration_gives_exact_length_and_report(client, walk, walk_json):
    r = client.post("/v1/retime", json={"motion": walk_json, "duration_s": 3.7, "loop": False})
    assert r.status_code == 200, r.text[:500]
    body = r.json()
    n_out = round(3.7 * walk.fps)
    motion = body["motion"]
    assert motion["fps"] == pytest.approx(walk.fps)
    assert motion["channels"] == list(walk.channels)
    assert np.array(motion["data"]).shape == (walk.n_channels, n_out)
    report = body["report"]
    assert report["n_frames_in"] == walk.n_frames and report["n_frames_out"] == n_out
    assert report["method_requested"] == "auto"
    assert report["cycle"]["period_frames"] == pytest.approx(PERIOD_FRAMES, rel=0.02)
    # The start pose stays at the start.
    np.testing.assert_allclose(np.array(motion["data"])[:, 0], walk.data[:, 0], atol=1e-6)


@pytest.mark.parametrize("method", ["auto", "lct", "resample"])
def test_retime_methods_factor_and_frames(client, walk_json, method):
    by_factor = client.post("/v1/retime", json={"motion": walk_json, "factor": 1.5, "method": method})
    assert by_factor.status_code == 200, by_factor.text[:500]
    assert by_factor.json()["report"]["n_frames_out"] == 180
    by_frames = client.post("/v1/retime", json={"motion": walk_json, "frames": 180, "method": method})
    assert by_frames.json()["motion"]["data"] == by_factor.json()["motion"]["data"]


def test_retime_multipart_bvh_in_bvh_out_loop(client, walk):
    r = client.post("/v1/retime", files={"file": ("walk.bvh", format_bvh(walk))},
                    data={"duration_s": "3.7", "loop": "true"}, headers={"accept": "application/x-bvh"})
    assert r.status_code == 200, r.text[:500]
    assert r.headers["content-type"].startswith("application/x-bvh")
    assert "walk_retimed.bvh" in r.headers["content-disposition"]
    out = parse_bvh(r.text)
    assert out.n_frames == round(3.7 * walk.fps)
    assert out.channels == walk.channels and out.frame_time == pytest.approx(walk.frame_time)
    assert [j.name for j in out.skeleton.joints] == [j.name for j in walk.skeleton.joints]


def test_retime_stored_motion_equals_inline(client, walk_json):
    motion_id = client.post("/v1/motions", json=walk_json).json()["id"]
    stored = client.post("/v1/retime", json={"motion_id": motion_id, "factor": 2})
    inline = client.post("/v1/retime", json={"motion": walk_json, "factor": 2})
    assert stored.status_code == 200
    assert stored.json() == inline.json()


def test_retime_errors(client, walk_json):
    none = assert_problem(client.post("/v1/retime", json={"motion": walk_json}), 422)
    assert "exactly one of factor, frames, duration_s" in none["detail"]
    assert_problem(client.post("/v1/retime", json={"motion": walk_json, "factor": 2, "frames": 10}), 422)
    assert_problem(client.post("/v1/retime", json={"motion": walk_json, "factor": 2, "method": "magic"}), 422)
    assert_problem(client.post("/v1/retime", json={"motion": walk_json, "factor": -1}), 422)
    assert_problem(client.post("/v1/retime", json={"motion": walk_json, "duration_s": "long"}), 422)
    assert_problem(client.post("/v1/retime", files={"file": ("w.bvh", b"HIERARCHY\n")}, data={"factor": "2"}), 422)
    form = client.post("/v1/retime", files={"file": ("w.bvh", format_bvh_text(walk_json))},
                       data={"factor": "two"})
    assert assert_problem(form, 422)["errors"][0]["loc"] == ["factor"]


def format_bvh_text(walk_json):
    from motioncore import motion_from_json

    return format_bvh(motion_from_json(walk_json))


def test_retime_limits(make_client, walk_json):
    with make_client() as c:
        body = assert_problem(c.post("/v1/retime", json={"motion": walk_json, "factor": 50}), 422)
        assert body["limit_name"] == "factor_range" and "50" in body["detail"]
        body = assert_problem(c.post("/v1/retime", json={"motion": walk_json, "duration_s": 1000}), 422)
        assert body["limit_name"] == "factor_range"
    with make_client(max_frames=200) as c:
        body = assert_problem(c.post("/v1/retime", json={"motion": walk_json, "factor": 2}), 422)
        assert body["limit_name"] == "max_frames" and "200" in body["detail"]
    with make_client(min_factor=0.9, max_factor=1.1) as c:
        assert c.post("/v1/retime", json={"motion": walk_json, "factor": 1.05}).status_code == 200
        assert_problem(c.post("/v1/retime", json={"motion": walk_json, "factor": 1.5}), 422)


def test_retime_without_skeleton_bvh_406_explains(client):
    motion = {"fps": 30, "channels": ["a", "b"],
              "data": [np.sin(np.arange(120) * 2 * np.pi / 30).tolist(), np.cos(np.arange(120)).tolist()]}
    body = assert_problem(client.post("/v1/retime", json={"motion": motion, "factor": 2},
                                      headers={"accept": "application/x-bvh"}), 406)
    assert "BVH" in body["detail"] and "skeleton" in body["detail"]
    assert client.post("/v1/retime", json={"motion": motion, "factor": 2}).status_code == 200


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("curl") is None, reason="curl not installed")
def test_readme_curl_line_against_uvicorn_factory(tmp_path, walk):
    """`curl -F file=@walk.bvh -F duration_s=3.7 -F loop=true -H 'Accept: application/x-bvh'
    localhost:PORT/v1/retime -o out.bvh` against `uvicorn --factory service.app:create_app`."""
    port = _free_port()
    env = {**os.environ, "CADENCE_DATA_DIR": str(tmp_path / "data"), "CADENCE_WORKERS": "0"}
    server = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
         "--port", str(port), "--log-level", "warning"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert server.poll() is None, server.stdout.read().decode()
            assert time.monotonic() < deadline, "uvicorn did not start"
            time.sleep(0.1)
        (tmp_path / "walk.bvh").write_text(format_bvh(walk))
        done = subprocess.run(
            ["curl", "-sS", "-f", "-F", "file=@walk.bvh", "-F", "duration_s=3.7", "-F", "loop=true",
             "-H", "Accept: application/x-bvh", f"localhost:{port}/v1/retime", "-o", "out.bvh"],
            cwd=tmp_path, capture_output=True, timeout=60,
        )
        assert done.returncode == 0, done.stderr.decode()
        out = parse_bvh((tmp_path / "out.bvh").read_text())
        assert out.n_frames == round(3.7 * walk.fps) and out.channels == walk.channels
        assert (tmp_path / "data" / "cadence.sqlite3").is_file()  # CADENCE_DATA_DIR was used
    finally:
        server.terminate()
        server.wait(timeout=30)
