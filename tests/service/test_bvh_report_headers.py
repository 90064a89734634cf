"""A retime answered as BVH says what its JSON report says of the method and
the cadence (h-user11 defect 8: a reparam/resample retime's "steps slow down;
feet will slide" was silent wherever the answer was BVH): the ``Cadence-Method``,
``Cadence-Path`` and ``Cadence-Cadence`` headers, readable cross-origin and
declared in the contract; and ``cadence retime`` / ``cadence batch`` print the
warning on stderr when the cadence changed, locally and with ``--url``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from motioncore import format_bvh
from service.cli import app
from tests.service.conftest import walk_motion
from tests.service.test_cli_issue14 import _server

BVH = {"Accept": "application/x-bvh"}


def _retime_bvh(client: TestClient, walk_bvh: bytes, method: str, factor: str = "2") -> Any:
    return client.post("/v1/retime", files={"file": ("walk.bvh", walk_bvh)},
                       data={"factor": factor, "method": method}, headers=BVH)


@pytest.mark.parametrize("method,factor,words", [("reparam", "2", "steps slow down"),
                                                 ("resample", "0.5", "steps speed up")])
def test_a_cadence_changing_retime_as_bvh_says_so_in_headers(client: TestClient, walk_bvh: bytes, method: str,
                                                              factor: str, words: str) -> None:
    r = _retime_bvh(client, walk_bvh, method, factor)
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/x-bvh")
    report = client.post("/v1/retime", files={"file": ("walk.bvh", walk_bvh)},
                         data={"factor": factor, "method": method}).json()["report"]
    assert r.headers["Cadence-Method"] == report["method"] == method
    assert r.headers["Cadence-Path"] == report["path"]
    assert r.headers["Cadence-Cadence"] == report["cadence"]
    assert r.headers["Cadence-Cadence"].startswith("changed: " + words) and "feet will slide" in report["cadence"]


def test_a_cadence_keeping_retime_and_a_stored_motion_by_id(client: TestClient, walk_bvh: bytes) -> None:
    stored = client.post("/v1/motions", files={"file": ("walk.bvh", walk_bvh)}).json()
    r = client.post("/v1/retime", json={"motion_id": stored["id"], "factor": 2, "method": "lct"}, headers=BVH)
    assert r.status_code == 200
    assert r.headers["Cadence-Method"] == "lct" and r.headers["Cadence-Cadence"].startswith("kept")
    # a JSON answer has them in its report, not twice; a motion without a report (filter) has none
    assert "Cadence-Cadence" not in client.post("/v1/retime", json={"motion_id": stored["id"], "factor": 2}).headers
    f = client.post("/v1/filter", json={"motion_id": stored["id"], "filter": "texture_gain", "gain": 1.0},
                    headers=BVH)
    assert f.status_code == 200 and "Cadence-Method" not in f.headers


def test_a_job_result_as_bvh_carries_them_too(make_client: Any, walk_bvh: bytes) -> None:
    with make_client(workers=1, job_worker_mode="thread", job_poll_s=0.05) as client:
        job = client.post("/v1/retime", files={"file": ("walk.bvh", walk_bvh)},
                          data={"factor": "2", "method": "reparam"}, headers={"Prefer": "respond-async"}).json()
        done = client.get(f"/v1/jobs/{job['id']}", headers={"Prefer": "wait=30"}).json()
        assert done["status"] == "succeeded"
        r = client.get(f"/v1/jobs/{job['id']}/result", headers=BVH)
    assert r.status_code == 200 and r.headers["Cadence-Method"] == "reparam"
    assert r.headers["Cadence-Cadence"].startswith("changed: steps slow down")


def test_they_are_exposed_cross_origin_and_declared_in_the_contract(make_client: Any) -> None:
    with make_client(cors_origins=["https://tools.example"]) as client:
        r = client.get("/healthz", headers={"Origin": "https://tools.example"})
        spec = client.get("/openapi.json").json()
    exposed = {h.strip().lower() for h in r.headers["access-control-expose-headers"].split(",")}
    assert {"cadence-method", "cadence-path", "cadence-cadence"} <= exposed
    for path in ("/v1/retime", "/v1/jobs/{job_id}/result"):
        op = spec["paths"][path]["post" if path == "/v1/retime" else "get"]
        assert {"Cadence-Method", "Cadence-Path", "Cadence-Cadence"} <= set(op["responses"]["200"]["headers"])


def test_header_words_are_latin1_safe() -> None:
    from service.negotiation import header_words

    assert header_words("changed: steps slow down (x0.5 speed)") == "changed: steps slow down (x0.5 speed)"
    spelt = header_words("changed: ×2 … feet\nslide")
    assert spelt == "UTF-8''changed%3A%20%C3%972%20%E2%80%A6%20feet%20slide"
    spelt.encode("latin-1")


# -- the CLI ----------------------------------------------------------------------


def _walk_file(tmp_path: Path) -> Path:
    src = tmp_path / "walk.bvh"
    src.write_text(format_bvh(walk_motion(120)))
    return src


def _retime(url: list[str], tmp_path: Path, method: str) -> Any:
    src = _walk_file(tmp_path)
    return CliRunner().invoke(app, ["retime", str(src), "--factor", "2", "--method", method,
                                    "-o", str(tmp_path / f"out_{method}.bvh"), *url])


def _changed_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if "the cadence changed" in line]


def test_cli_retime_warns_when_the_cadence_changed_local_and_url(tmp_path: Path) -> None:
    local = _retime([], tmp_path, "reparam")
    assert local.exit_code == 0, local.output
    (line,) = _changed_lines(local.stderr)
    assert line.startswith("cadence: warning: ") and "walk.bvh" in line and "feet will slide" in line
    assert _changed_lines(_retime([], tmp_path, "lct").stderr) == []
    with _server(tmp_path) as url:
        remote = _retime(["--url", url], tmp_path, "reparam")
        kept = _retime(["--url", url], tmp_path, "lct")
    assert remote.exit_code == 0, remote.output
    assert _changed_lines(remote.stderr) == [line]  # the same words as locally
    assert kept.exit_code == 0 and _changed_lines(kept.stderr) == []


def test_cli_batch_warns_per_file_local_and_url(tmp_path: Path) -> None:
    folder = tmp_path / "clips"
    folder.mkdir()
    for i in range(2):
        (folder / f"walk{i}.bvh").write_text(format_bvh(walk_motion(90 + 30 * i)))
    local = CliRunner().invoke(app, ["batch", str(folder), "--factor", "2", "--method", "resample",
                                     "-o", str(tmp_path / "out_local")])
    assert local.exit_code == 0, local.output
    assert len(_changed_lines(local.stderr)) == 2
    assert {"walk0.bvh", "walk1.bvh"} == {Path(ln.split(": ")[2]).name for ln in _changed_lines(local.stderr)}
    with _server(tmp_path, workers=1, job_worker_mode="thread", job_poll_s=0.05) as url:
        remote = CliRunner().invoke(app, ["batch", str(folder), "--factor", "2", "--method", "resample",
                                          "-o", str(tmp_path / "out_remote"), "--url", url])
        kept = CliRunner().invoke(app, ["batch", str(folder), "--factor", "2", "--method", "lct",
                                        "-o", str(tmp_path / "out_kept"), "--url", url])
    assert remote.exit_code == 0, remote.output
    assert sorted(_changed_lines(remote.stderr)) == sorted(_changed_lines(local.stderr))
    assert kept.exit_code == 0 and _changed_lines(kept.stderr) == []
