"""``cadence batch --url --clean-up`` cleans up after itself (issue 14): it releases
the motions it stored (its uploads, its outputs) when done, on an error and on a
cancel, so each is deleted unless something else holds it: never a motion the
server held before, nor one another client stored meanwhile (the store is keyed
by content and holds each motion per holder); without ``--clean-up`` what it stored
stays. It fetches each output as BVH rather than as one inline job answer, and
never imports the core to write it. Through the CLI against a live server."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest
from typer.testing import CliRunner

from motioncore import format_bvh, read_bvh
from service.cli import app
from tests.service.conftest import walk_motion
from tests.service.test_cli_issue14 import _clips, _server


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


def _stored(url: str) -> dict[str, str | None]:
    return {m["id"]: m["name"] for m in httpx.get(f"{url}/v1/motions?limit=1000").json()["items"]}


def test_a_remote_batch_leaves_only_what_the_server_held_before(runner: CliRunner, tmp_path: Path) -> None:
    folder = _clips(tmp_path)
    (folder / "twin.bvh").write_text(format_bvh(walk_motion(60)))  # the same motion as walk0.bvh
    with _server(tmp_path, workers=1, job_worker_mode="thread", job_poll_s=0.05) as url:
        mine = httpx.post(f"{url}/v1/motions?name=users.bvh", content=format_bvh(walk_motion(90)),
                          headers={"Content-Type": "application/x-bvh"})
        assert mine.status_code == 201  # a user's motion, the same as walk1.bvh
        result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(tmp_path / "out"),
                                     "--url", url, "--clean-up"])
        assert result.exit_code == 0, result.output
        assert "4 of 4 file(s) written" in result.stderr
        for name, n in (("walk0", 60), ("walk1", 90), ("walk2", 120), ("twin", 60)):
            assert read_bvh(tmp_path / "out" / f"{name}.bvh").n_frames == 2 * n
        assert _stored(url) == {mine.json()["id"]: "users.bvh"}  # the uploads and outputs are gone
        # The outputs came one by one (stored, fetched as BVH, deleted), not inline in the job's answer.
        job = httpx.get(f"{url}/v1/jobs").json()["items"][0]
        items = httpx.get(f"{url}/v1/jobs/{job['id']}/result").json()["items"]
        assert len(items) == 3 and all("motion" not in item["result"] for item in items)
        assert sorted(item["output_created"] for item in items) == [True, True, True]


def test_a_batch_output_the_server_held_before_is_kept(runner: CliRunner, tmp_path: Path) -> None:
    """Factor 1 gives back the input itself, so its output is the user's stored motion."""
    folder = _clips(tmp_path, (60,))
    with _server(tmp_path, workers=1, job_worker_mode="thread", job_poll_s=0.05) as url:
        mine = httpx.post(f"{url}/v1/motions?name=users.bvh", content=(folder / "walk0.bvh").read_text(),
                          headers={"Content-Type": "application/x-bvh"})
        result = runner.invoke(app, ["batch", str(folder), "--factor", "1", "-o", str(tmp_path / "out"),
                                     "--url", url, "--clean-up"])
        assert result.exit_code == 0, result.output
        assert _stored(url) == {mine.json()["id"]: "users.bvh"}
        assert read_bvh(tmp_path / "out" / "walk0.bvh").n_frames == 60


def test_a_failed_remote_batch_item_still_leaves_nothing_stored(runner: CliRunner, tmp_path: Path) -> None:
    folder = _clips(tmp_path, (60, 120))
    # 120 frames x2 is past the server's 200: that item fails, the other is written
    with _server(tmp_path, workers=1, job_worker_mode="thread", job_poll_s=0.05, max_frames=200) as url:
        result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(tmp_path / "out"),
                                     "--url", url, "--clean-up"])
        assert result.exit_code == 1, result.output
        message = " ".join(result.stderr.split())
        assert "1 of 2 file(s) written" in message and "walk1.bvh" in message and "240 frames" in message
        assert _stored(url) == {}


def test_without_clean_up_a_remote_batch_keeps_what_it_stored(runner: CliRunner, tmp_path: Path) -> None:
    folder = _clips(tmp_path, (60, 90))
    with _server(tmp_path, workers=1, job_worker_mode="thread", job_poll_s=0.05) as url:
        result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(tmp_path / "out"),
                                     "--url", url])
        assert result.exit_code == 0, result.output
        names = sorted(name or "" for name in _stored(url).values())
        assert names == ["walk0.bvh", "walk0_retimed.bvh", "walk1.bvh", "walk1_retimed.bvh"], names


def test_clean_up_releases_what_another_client_stored_meanwhile(runner: CliRunner, tmp_path: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """Another client uploads the same motion as this run's input, and the same
    motion as one of its outputs, while the run goes: --clean-up releases this
    run's holds (POST /v1/motions/{id}/release), so both stay, and only what
    nothing else holds is deleted."""
    from service.client import CadenceClient

    folder = _clips(tmp_path, (60, 90))
    theirs: dict[str, str] = {}
    held: dict[str, str] = {}  # motion id: the holder their upload answered
    with _server(tmp_path, workers=1, job_worker_mode="thread", job_poll_s=0.05) as url:
        submit, fetch = CadenceClient.submit_batch, CadenceClient.get_motion

        def submit_then_they_upload(self: CadenceClient, *args: object, **kwargs: object) -> object:
            r = httpx.post(f"{url}/v1/motions?name=theirs.bvh", content=(folder / "walk0.bvh").read_text(),
                           headers={"Content-Type": "application/x-bvh"})
            assert r.status_code == 200  # this run stored it first: they found it
            theirs["input"] = r.json()["id"]
            held[r.json()["id"]] = r.json()["holder"]
            return submit(self, *args, **kwargs)

        def they_store_the_output_too(self: CadenceClient, motion_id: str, **kwargs: object) -> object:
            if "output" not in theirs:
                same = httpx.get(f"{url}/v1/motions/{motion_id}").json()
                r = httpx.post(f"{url}/v1/motions", json=same)
                assert r.status_code == 200 and r.json()["id"] == motion_id
                theirs["output"] = motion_id
                held[motion_id] = r.json()["holder"]
            return fetch(self, motion_id, **kwargs)

        monkeypatch.setattr(CadenceClient, "submit_batch", submit_then_they_upload)
        monkeypatch.setattr(CadenceClient, "get_motion", they_store_the_output_too)
        result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(tmp_path / "out"),
                                     "--url", url, "--clean-up"])
        assert result.exit_code == 0, result.output
        assert "could not" not in result.stderr
        assert set(_stored(url)) == {theirs["input"], theirs["output"]}
        # Their holds are theirs to give up: one release each deletes them.
        for motion_id in theirs.values():
            released = httpx.post(f"{url}/v1/motions/{motion_id}/release", params={"holder": held[motion_id]})
            assert released.status_code == 200 and released.json() == {
                "id": motion_id, "holder": held[motion_id], "released": True, "deleted": True, "holds_left": 0}
        assert _stored(url) == {}
        gone = httpx.post(f"{url}/v1/motions/{theirs['input']}/release", params={"holder": held[theirs["input"]]})
        assert gone.status_code == 404 and gone.headers["content-type"].startswith("application/problem+json")


def test_a_remote_batch_that_fetches_bvh_never_imports_the_core(tmp_path: Path) -> None:
    """Its outputs come as BVH text and are written as they are: importing
    motioncore (and SciPy) for them took seconds before the first download."""
    import subprocess
    import sys

    folder = _clips(tmp_path, (60,))
    script = ("import sys\nfrom service.cli import main\nsys.argv = ['cadence', *sys.argv[1:]]\n"
              "try:\n    main()\nexcept SystemExit as exc:\n    code = exc.code\n"
              "print('core imported:', 'motioncore' in sys.modules, 'scipy' in sys.modules, 'rc', code)\n")
    with _server(tmp_path, workers=1, job_worker_mode="thread", job_poll_s=0.05) as url:
        run = subprocess.run([sys.executable, "-c", script, "batch", str(folder), "--factor", "2",
                              "-o", str(tmp_path / "out"), "--url", url, "--clean-up"],
                             capture_output=True, text=True, timeout=120)
    assert "core imported: False False rc 0" in run.stdout, (run.stdout, run.stderr[-2000:])
    assert (tmp_path / "out" / "walk0.bvh").read_text().startswith("HIERARCHY")
