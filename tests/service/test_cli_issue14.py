"""What a user session found in the ``cadence`` CLI (issue 14, second pass):
Latin-1 BVH, parser warnings, batch footguns, a remote batch that filled the
store, a taken port and bad CADENCE_* settings. Each test goes through the CLI's
entry point (typer's runner, or the console script in a subprocess)."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
from pathlib import Path

import httpx
import pytest
from typer.testing import CliRunner

from motioncore import format_bvh, read_bvh
from service.cli import app
from service.settings import Settings
from tests.service.conftest import walk_motion
from tests.service.test_cli import _cli
from tests.service.test_client import live_server

# The bytes of a tiny BVH whose root joint is "Héps" in Latin-1 (0xE9), as some exporters write it.
LATIN1_BVH = (b"HIERARCHY\nROOT H\xe9ps\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n"
              b"  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n1 1 1\n")


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


def _server(tmp_path: Path, **settings: object) -> contextlib.AbstractContextManager[str]:
    return live_server(Settings(data_dir=tmp_path / "data", **settings))  # type: ignore[arg-type]


def _clips(tmp_path: Path, lengths: tuple[int, ...] = (60, 90, 120)) -> Path:
    folder = tmp_path / "clips"
    folder.mkdir()
    for i, n in enumerate(lengths):
        (folder / f"walk{i}.bvh").write_text(format_bvh(walk_motion(n)))
    return folder


# -- 2. Latin-1 joint names are decoded as the core and the server decode them ---------


def test_retime_keeps_a_latin1_joint_name(runner: CliRunner, tmp_path: Path) -> None:
    src = tmp_path / "latin1.bvh"
    src.write_bytes(LATIN1_BVH)
    out = tmp_path / "out.bvh"
    result = runner.invoke(app, ["retime", str(src), "--frames", "4", "--method", "resample", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert read_bvh(out).skeleton.joints[0].name == "Héps"  # not "H\ufffdps"
    cycles = runner.invoke(app, ["cycles", str(src), "--json"])
    assert cycles.exit_code == 0 and "Traceback" not in cycles.output


def test_batch_retimes_a_latin1_file(runner: CliRunner, tmp_path: Path) -> None:
    folder = tmp_path / "clips"
    folder.mkdir()
    (folder / "latin1.bvh").write_bytes(LATIN1_BVH)
    result = runner.invoke(app, ["batch", str(folder), "--frames", "4", "--method", "resample",
                                 "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output  # was: a bare 'utf-8' codec error, rc 1
    assert read_bvh(tmp_path / "out" / "latin1.bvh").skeleton.joints[0].name == "Héps"


# -- 7. a parser warning is one cadence: warning line -----------------------------------


def test_a_parser_warning_is_one_cadence_line(runner: CliRunner, fixtures_dir: Path, tmp_path: Path) -> None:
    src = fixtures_dir / "frames_count_mismatch.bvh"  # says Frames: 5, holds 3
    result = runner.invoke(app, ["retime", str(src), "--factor", "2", "-o", str(tmp_path / "o.bvh")])
    assert result.exit_code == 0, result.output
    lines = result.stderr.splitlines()
    warned = [line for line in lines if "Frames: 5" in line]
    assert warned == ["cadence: warning: frames_count_mismatch.bvh: header says Frames: 5 but the MOTION "
                      "block holds 3 frames; using 3"], result.stderr
    assert "BVHWarning" not in result.stderr and "warnings.warn" not in result.stderr
    (tmp_path / "clips").mkdir()
    (tmp_path / "clips" / src.name).write_bytes(src.read_bytes())
    batch = runner.invoke(app, ["batch", str(tmp_path / "clips"), "--factor", "2", "-o", str(tmp_path / "out")])
    assert batch.exit_code == 0, batch.output
    assert f"cadence: warning: {tmp_path / 'clips' / src.name}: header says Frames: 5" in batch.stderr
    assert "BVHWarning" not in batch.stderr


# -- 6. batch footguns --------------------------------------------------------------------


def test_batch_never_reads_its_output_folder_as_input(runner: CliRunner, tmp_path: Path) -> None:
    """``-o clips/out`` inside the input tree: a second recursive run retimes the
    inputs again, not the first run's results (it found clips/out/*.bvh and
    wrote clips/out/out/*.bvh)."""
    folder = _clips(tmp_path, (60, 90))
    args = ["batch", str(folder), "--pattern", "**/*.bvh", "--factor", "2", "-o", str(folder / "out")]
    first = runner.invoke(app, args)
    assert first.exit_code == 0, first.output
    second = runner.invoke(app, [*args, "--overwrite"])
    assert second.exit_code == 0, second.output
    assert "2 of 2 file(s) written" in second.stderr
    written = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.bvh"))
    assert written == ["out/walk0.bvh", "out/walk1.bvh", "walk0.bvh", "walk1.bvh"]
    assert read_bvh(folder / "out" / "walk1.bvh").n_frames == 180  # ×2 of the input, not ×4
    same = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(folder), "--overwrite"])
    assert same.exit_code == 2 and "write over the inputs" in " ".join(same.stderr.split())



def test_batch_into_a_folder_above_the_inputs_reads_every_input(runner: CliRunner, tmp_path: Path) -> None:
    """``-o`` an ancestor of the input folder holds every input: none is skipped
    (the output-folder rule skipped them all: "no file matches")."""
    folder = _clips(tmp_path, (60, 90))
    result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(folder.parent)])
    assert result.exit_code == 0, result.output
    assert "2 of 2 file(s) written" in result.stderr
    assert read_bvh(folder.parent / "walk1.bvh").n_frames == 180

def test_batch_default_pattern_matches_the_extension_in_any_case(runner: CliRunner, tmp_path: Path) -> None:
    folder = tmp_path / "clips"
    folder.mkdir()
    (folder / "Walk.BVH").write_text(format_bvh(walk_motion(60)))
    (folder / "run.Bvh").write_text(format_bvh(walk_motion(60)))
    (folder / "notes.txt").write_text("not a motion")
    result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["Walk.BVH", "run.Bvh"]
    assert read_bvh(tmp_path / "out" / "Walk.BVH").n_frames == 120


# -- 3. a remote batch leaves nothing in the store, and a timeout cancels its job -------------


def test_remote_batch_writes_every_output_without_filling_the_store(runner: CliRunner, tmp_path: Path) -> None:
    folder = _clips(tmp_path)  # 3 inputs on a server that keeps at most 3 motions
    with _server(tmp_path, workers=1, max_stored_motions=3, job_worker_mode="thread") as url:
        result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(tmp_path / "out"),
                                     "--url", url, "--clean-up"])
        assert result.exit_code == 0, result.output  # was: "the store already holds 3 motions"
        assert "3 of 3 file(s) written" in result.stderr
        for i, n in enumerate((60, 90, 120)):
            assert read_bvh(tmp_path / "out" / f"walk{i}.bvh").n_frames == 2 * n
        stored = httpx.get(f"{url}/v1/motions").json()
        assert stored["total"] == 0  # the uploads deleted when done; the outputs came inline (a full store)


def test_remote_batch_timeout_cancels_its_job(runner: CliRunner, tmp_path: Path) -> None:
    folder = _clips(tmp_path, (60,))
    with _server(tmp_path, workers=0) as url:  # jobs queue and never run
        result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(tmp_path / "out"),
                                     "--url", url, "--timeout", "0.5", "--clean-up"])
        assert result.exit_code == 1
        message = " ".join(result.stderr.split())
        assert "cancelled job" in message, result.stderr
        jobs = httpx.get(f"{url}/v1/jobs").json()["items"]
        assert [j["status"] for j in jobs] == ["cancelled"]
        assert httpx.get(f"{url}/v1/motions").json()["total"] == 0  # its upload deleted too


# -- 5. a taken port, 8. bad settings -----------------------------------------------------------


def test_serve_on_a_taken_port_is_one_line_and_exit_1(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        run = subprocess.run([*_cli(), "serve", "--port", str(port), "--data-dir", str(tmp_path / "d")],
                             capture_output=True, text=True, timeout=60)
    assert run.returncode == 1, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and f"127.0.0.1:{port}" in lines[0] and "in use" in lines[0], run.stderr
    assert not (tmp_path / "d").exists()  # nothing started: no store was made


@pytest.mark.parametrize("env, named", [
    ({"CADENCE_PORT": "abc"}, "CADENCE_PORT=abc"),
    ({"CADENCE_CORS_ORIGINS": "not a url"}, "CADENCE_CORS_ORIGINS=not a url"),
    ({"CADENCE_CORS_ORIGINS": "https://tools.example.com/"}, "https://tools.example.com"),
])
def test_a_bad_setting_names_its_value(tmp_path: Path, env: dict[str, str], named: str) -> None:
    run = subprocess.run([*_cli(), "serve", "--data-dir", str(tmp_path / "d")],
                         env={**os.environ, **env}, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("cadence: bad setting") and named in lines[0], run.stderr


def test_cors_origins_accept_origins_and_star() -> None:
    assert Settings(cors_origins=["https://a.example", "http://localhost:5173", "*"]).cors_origins == [
        "https://a.example", "http://localhost:5173", "*"]
    with pytest.raises(ValueError, match="not an origin"):
        Settings(cors_origins=["a.example"])
