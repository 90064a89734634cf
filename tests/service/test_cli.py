"""The ``cadence`` command line: local core, --url against a live server, serve."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from typer.testing import CliRunner

from motioncore import format_bvh, read_bvh
from motioncore import parse_bvh as parse_bvh_text
from service.cli import app
from tests.service.conftest import FPS, walk_motion
from tests.service.test_client import _free_port, server_url  # noqa: F401  (the live-server fixture)


@pytest.fixture
def runner() -> CliRunner:
    return CliRunner()


@pytest.fixture
def walk_file(tmp_path: Path) -> Path:
    path = tmp_path / "walk.bvh"
    path.write_text(format_bvh(walk_motion(120)))  # 4 cycles of 30 frames at 30 fps
    return path


def test_cycles_local_prints_the_fundamental(runner: CliRunner, walk_file: Path) -> None:
    result = runner.invoke(app, ["cycles", str(walk_file)])
    assert result.exit_code == 0, result.output
    first = result.stdout.splitlines()[0]
    assert first.startswith("walk.bvh: period ")
    period_frames = float(first.split("period ")[1].split(" frames")[0])
    assert period_frames == pytest.approx(30.0, rel=0.05)
    assert f"{30.0 / FPS:.2f}"[:3] in first  # about 1 s
    assert "all" in result.stdout  # the whole-skeleton group line


def test_cycles_reports_bad_input_without_a_traceback(runner: CliRunner, tmp_path: Path) -> None:
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    result = runner.invoke(app, ["cycles", str(bad)])
    assert result.exit_code == 1
    assert "line" in result.stderr and "Traceback" not in result.output


def test_retime_needs_exactly_one_target(runner: CliRunner, walk_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.bvh"
    for args in ([], ["--factor", "2", "--frames", "10"]):
        result = runner.invoke(app, ["retime", str(walk_file), "-o", str(out), *args])
        assert result.exit_code == 2 and "exactly one" in result.stderr
    assert not out.exists()


@pytest.mark.parametrize(("args", "n_frames"), [(["--duration", "3.7"], 111), (["--factor", "2"], 240),
                                                (["--frames", "77", "--loop"], 77)])
def test_retime_local_writes_a_bvh_of_the_right_length(runner: CliRunner, walk_file: Path, tmp_path: Path,
                                                       args: list[str], n_frames: int) -> None:
    out = tmp_path / "out.bvh"
    result = runner.invoke(app, ["retime", str(walk_file), *args, "-o", str(out)])
    assert result.exit_code == 0, result.output
    motion = read_bvh(out)
    source = read_bvh(walk_file)
    assert motion.n_frames == n_frames
    assert motion.channels == source.channels and motion.frame_time == source.frame_time


def test_retime_local_on_a_real_cmu_fixture(runner: CliRunner, fixtures_dir: Path, tmp_path: Path) -> None:
    source = fixtures_dir / "cmu_12_01_walk_40frames.bvh"
    out = tmp_path / "cmu.bvh"
    result = runner.invoke(app, ["retime", str(source), "--frames", "100", "--method", "resample", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert read_bvh(out).n_frames == 100 and read_bvh(out).skeleton == read_bvh(source).skeleton


def _frame_time_of(path: Path) -> float:
    return float(next(s for s in path.read_text().splitlines() if s.startswith("Frame Time:")).split(":", 1)[1])


@pytest.mark.parametrize(("args", "fps", "n_frames"), [(["--factor", "2"], "60", 480), (["--factor", "1"], "15", 60),
                                                       (["--duration", "3", "--loop"], "24", 72)])
def test_retime_local_fps(runner: CliRunner, walk_file: Path, tmp_path: Path, args: list[str], fps: str,
                          n_frames: int) -> None:
    out = tmp_path / "out.bvh"
    result = runner.invoke(app, ["retime", str(walk_file), *args, "--fps", fps, "-o", str(out), "--report"])
    assert result.exit_code == 0, result.output
    assert _frame_time_of(out) == 1 / float(fps)
    assert read_bvh(out).n_frames == n_frames
    assert f'"fps": {float(fps)}' in result.stdout  # the report says what changed


@pytest.mark.parametrize("bad", ["0", "-30", "1001", "nan"])
def test_a_bad_fps_is_bad_usage(runner: CliRunner, walk_file: Path, tmp_path: Path, bad: str) -> None:
    out = tmp_path / "out.bvh"
    for command in (["retime", str(walk_file)], ["batch", str(walk_file.parent)]):
        result = runner.invoke(app, [*command, "--factor", "2", "--fps", bad, "-o", str(out)])
        assert result.exit_code == 2, result.output
        assert "--fps must be" in result.stderr and "Traceback" not in result.output
    assert not out.exists()


def test_batch_local_fps(runner: CliRunner, tmp_path: Path) -> None:
    folder = tmp_path / "clips"
    folder.mkdir()
    (folder / "walk.bvh").write_text(format_bvh(walk_motion(120)))
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "--fps", "60", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert _frame_time_of(out / "walk.bvh") == 1 / 60 and read_bvh(out / "walk.bvh").n_frames == 480


def test_batch_local_with_a_failing_file(runner: CliRunner, tmp_path: Path) -> None:
    folder = tmp_path / "clips"
    folder.mkdir()
    for n in (90, 120):
        (folder / f"walk{n}.bvh").write_text(format_bvh(walk_motion(n)))
    (folder / "broken.bvh").write_text("HIERARCHY\n")
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(out)])
    assert result.exit_code == 1  # one file failed, and says so
    assert "broken.bvh" in result.stderr and "2 of 3" in result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["walk120.bvh", "walk90.bvh"]
    assert read_bvh(out / "walk90.bvh").n_frames == 180


def test_retime_and_batch_on_a_server(runner: CliRunner, server_url: str, walk_file: Path,  # noqa: F811
                                      tmp_path: Path) -> None:
    out = tmp_path / "remote.bvh"
    result = runner.invoke(app, ["retime", str(walk_file), "--factor", "1.5", "-o", str(out), "--url", server_url])
    assert result.exit_code == 0, result.output
    assert read_bvh(out).n_frames == 180
    folder = tmp_path / "clips"
    folder.mkdir()
    for n in (90, 120):
        (folder / f"walk{n}.bvh").write_text(format_bvh(walk_motion(n)))
    (folder / "same_as_walk90.bvh").write_text(format_bvh(walk_motion(90)))  # one stored motion, two files
    result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "-o", str(tmp_path / "o"), "--url", server_url])
    assert result.exit_code == 0, result.output
    assert "3 of 3" in result.stderr
    assert read_bvh(tmp_path / "o" / "walk90.bvh").n_frames == 180
    assert read_bvh(tmp_path / "o" / "same_as_walk90.bvh").n_frames == 180
    assert read_bvh(tmp_path / "o" / "walk120.bvh").n_frames == 240


def test_fps_on_a_server_matches_local(runner: CliRunner, server_url: str, walk_file: Path,  # noqa: F811
                                      tmp_path: Path) -> None:
    local, remote = tmp_path / "local.bvh", tmp_path / "remote.bvh"
    args = ["retime", str(walk_file), "--factor", "2", "--method", "resample", "--fps", "60"]
    assert runner.invoke(app, [*args, "-o", str(local)]).exit_code == 0
    result = runner.invoke(app, [*args, "-o", str(remote), "--url", server_url])
    assert result.exit_code == 0, result.output
    assert _frame_time_of(remote) == 1 / 60 and remote.read_text() == local.read_text()
    folder = tmp_path / "clips"
    folder.mkdir()
    (folder / "walk.bvh").write_text(walk_file.read_text())
    result = runner.invoke(app, ["batch", str(folder), "--factor", "2", "--fps", "15", "-o", str(tmp_path / "o"),
                                 "--url", server_url])
    assert result.exit_code == 0, result.output
    assert _frame_time_of(tmp_path / "o" / "walk.bvh") == 1 / 15 and read_bvh(tmp_path / "o" / "walk.bvh").n_frames == 120


def test_report_on_a_server_has_the_local_shape(runner: CliRunner, server_url: str, walk_file: Path,  # noqa: F811
                                                tmp_path: Path) -> None:
    """`--report` prints one JSON shape, local or `--url`: the retime's report
    with `frame_rate` beside it (not the operation's {"report": …} wrapper)."""
    args = ["retime", str(walk_file), "--factor", "1.5", "--fps", "60", "--report"]
    local = runner.invoke(app, [*args, "-o", str(tmp_path / "l.bvh")])
    remote = runner.invoke(app, [*args, "-o", str(tmp_path / "r.bvh"), "--url", server_url])
    assert local.exit_code == 0 and remote.exit_code == 0, (local.output, remote.output)
    mine, theirs = json.loads(local.stdout), json.loads(remote.stdout)
    assert "report" not in mine and mine["method"] and mine["frame_rate"]["fps"] == 60.0
    assert set(mine) == set(theirs)


def test_cycles_on_a_server_matches_local(runner: CliRunner, server_url: str, walk_file: Path) -> None:  # noqa: F811
    local = runner.invoke(app, ["cycles", str(walk_file)])
    remote = runner.invoke(app, ["cycles", str(walk_file), "--url", server_url])
    assert remote.exit_code == 0, remote.output
    assert remote.stdout.splitlines()[0] == local.stdout.splitlines()[0]


def _cli() -> list[str]:
    exe = Path(sys.executable).with_name("cadence")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "service.cli"]


def test_a_dead_server_is_one_line_naming_the_url_and_exit_1(runner: CliRunner, walk_file: Path,
                                                             tmp_path: Path) -> None:
    url = f"http://127.0.0.1:{_free_port()}"  # nothing listens there
    for args in (["retime", str(walk_file), "--factor", "2", "-o", str(tmp_path / "o.bvh")],
                 ["cycles", str(walk_file)],
                 ["batch", str(walk_file.parent), "--factor", "2", "-o", str(tmp_path / "out")]):
        result = runner.invoke(app, [*args, "--url", url])
        assert result.exit_code == 1, result.output
        assert result.exception is None or isinstance(result.exception, SystemExit)
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and url in lines[0] and "cannot reach" in lines[0], result.stderr
        assert "Traceback" not in result.output
    assert not (tmp_path / "o.bvh").exists()


def test_dash_is_stdin_and_stdout_through_a_real_pipe(walk_file: Path, tmp_path: Path) -> None:
    run = subprocess.run([*_cli(), "retime", "-", "--factor", "2", "-o", "-"], input=walk_file.read_bytes(),
                         capture_output=True, timeout=120)
    assert run.returncode == 0, run.stderr.decode()
    out = parse_bvh_text(run.stdout.decode())  # stdout carries the BVH and nothing else
    assert out.n_frames == 240 and out.channels == read_bvh(walk_file).channels
    assert b"240 frames" in run.stderr
    assert not (tmp_path / "-").exists() and not Path("-").exists()


def test_dash_through_the_runner_locally_and_on_a_server(runner: CliRunner, walk_file: Path,
                                                        server_url: str) -> None:  # noqa: F811
    for extra in ([], ["--url", server_url]):
        result = runner.invoke(app, ["retime", "-", "--frames", "90", "-o", "-", *extra],
                               input=walk_file.read_bytes())
        assert result.exit_code == 0, result.output
        assert parse_bvh_text(result.stdout).n_frames == 90
    # --report with -o -: the report goes to stderr, so stdout stays a BVH.
    result = runner.invoke(app, ["retime", "-", "--factor", "2", "-o", "-", "--report"], input=walk_file.read_bytes())
    assert result.exit_code == 0, result.output
    assert parse_bvh_text(result.stdout).n_frames == 240 and '"method"' in result.stderr
    missing = runner.invoke(app, ["retime", "no/such.bvh", "--factor", "2", "-o", "-"])
    assert missing.exit_code == 2 and "no such file" in missing.stderr


def test_version(runner: CliRunner) -> None:
    from importlib.metadata import version

    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.strip() == f"cadence {version('cadence')}"


def _tree(tmp_path: Path) -> Path:
    folder = tmp_path / "clips"
    for sub, n in (("a", 90), ("b", 120), ("b/deep", 60)):
        (folder / sub).mkdir(parents=True)
        (folder / sub / "walk.bvh").write_text(format_bvh(walk_motion(n)))
    return folder


@pytest.mark.parametrize("remote", [False, True])
def test_batch_recursive_keeps_the_tree_and_never_overwrites_silently(
        runner: CliRunner, tmp_path: Path, remote: bool, request: pytest.FixtureRequest) -> None:
    folder = _tree(tmp_path)
    out = tmp_path / "out"
    extra = ["--url", request.getfixturevalue("server_url")] if remote else []
    args = ["batch", str(folder), "--pattern", "**/*.bvh", "--factor", "2", "-o", str(out), *extra]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "3 of 3" in result.stderr
    assert {str(p.relative_to(out)): read_bvh(p).n_frames for p in out.rglob("*.bvh")} == {
        "a/walk.bvh": 180, "b/walk.bvh": 240, "b/deep/walk.bvh": 120}

    before = {p: p.stat().st_mtime_ns for p in out.rglob("*.bvh")}
    again = runner.invoke(app, args)
    assert again.exit_code == 1
    assert "--overwrite" in again.stderr and "already exist" in again.stderr
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.bvh")} == before  # nothing was touched

    (folder / "a" / "walk.bvh").write_text(format_bvh(walk_motion(30)))
    forced = runner.invoke(app, [*args, "--overwrite"])
    assert forced.exit_code == 0, forced.output
    assert read_bvh(out / "a" / "walk.bvh").n_frames == 60


def test_batch_refuses_to_write_over_its_inputs(runner: CliRunner, tmp_path: Path) -> None:
    folder = _tree(tmp_path)
    result = runner.invoke(app, ["batch", str(folder), "--pattern", "**/*.bvh", "--factor", "2", "-o", str(folder),
                                 "--overwrite"])
    assert result.exit_code == 2 and "input" in result.stderr
    assert read_bvh(folder / "a" / "walk.bvh").n_frames == 90


def test_serve_console_script_starts_the_service(tmp_path: Path) -> None:
    port = _free_port()
    proc = subprocess.Popen([*_cli(), "serve", "--port", str(port), "--data-dir", str(tmp_path / "d"),
                             "--workers", "0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env={**os.environ, "CADENCE_LOG_LEVEL": "warning"})
    try:
        deadline = time.monotonic() + 60
        while True:
            assert proc.poll() is None, proc.stdout.read().decode() if proc.stdout else ""
            try:
                if httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "cadence serve did not answer /healthz"
            time.sleep(0.2)
        assert (tmp_path / "d" / "cadence.sqlite3").exists()  # --data-dir was honoured
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert proc.returncode in (0, -15)


def test_worker_without_the_scale_module_says_what_to_install(runner: CliRunner,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    import service

    # As if the module were not installed (also when another test imported it already).
    monkeypatch.setitem(sys.modules, "service.worker", None)
    monkeypatch.delattr(service, "worker", raising=False)
    result = runner.invoke(app, ["worker"])
    assert result.exit_code == 1
    assert "scale" in result.stderr and "Traceback" not in result.output


@pytest.mark.parametrize("env, named", [({"CADENCE_MAX_FACTOR": "12"}, "CADENCE_MAX_FACTOR"),
                                        ({"CADENCE_MAX_FRAMES": "lots"}, "CADENCE_MAX_FRAMES=lots")])
def test_a_bad_setting_is_one_line_naming_it_and_exit_2(tmp_path: Path, env: dict[str, str], named: str) -> None:
    run = subprocess.run([*_cli(), "serve", "--port", str(_free_port()), "--data-dir", str(tmp_path / "d")],
                         env={**os.environ, **env}, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stderr
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and named in lines[0] and lines[0].startswith("cadence: bad setting"), run.stderr
    assert "Traceback" not in run.stderr and not (tmp_path / "d").exists()


def test_a_reader_that_closes_the_pipe_ends_the_command_quietly(tmp_path: Path) -> None:
    """`cadence retime … -o - --report 2>&1 | head -8`: the reader leaves after
    a few lines while the BVH (about 700 KB, more than a pipe holds) and the
    report are still being written: exit 0, and nothing about a broken pipe."""
    src = tmp_path / "long_walk.bvh"
    src.write_text(format_bvh(walk_motion(600)))
    proc = subprocess.Popen([*_cli(), "retime", str(src), "--factor", "8", "-o", "-", "--report"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    assert proc.stdout is not None
    head = proc.stdout.read(200)
    proc.stdout.close()
    assert proc.wait(timeout=120) == 0
    assert head.startswith(b"HIERARCHY")
    # stdout alone to the closed pipe: stderr (a file here) shows no traceback either
    with open(tmp_path / "err.txt", "wb") as err:
        proc = subprocess.Popen([*_cli(), "retime", str(src), "--factor", "8", "-o", "-"],
                                stdout=subprocess.PIPE, stderr=err)
        assert proc.stdout is not None
        proc.stdout.read(200)
        proc.stdout.close()
        assert proc.wait(timeout=120) == 0
    messages = (tmp_path / "err.txt").read_text()
    assert "Traceback" not in messages and "BrokenPipe" not in messages and "Broken pipe" not in messages, messages


def test_batch_says_exists_for_one_file_and_exist_for_several(runner: CliRunner, tmp_path: Path) -> None:
    folder = _tree(tmp_path)
    out = tmp_path / "out"
    (out / "a").mkdir(parents=True)
    (out / "a" / "walk.bvh").write_text("taken")
    one = runner.invoke(app, ["batch", str(folder), "--pattern", "**/*.bvh", "--factor", "2", "-o", str(out)])
    assert one.exit_code == 1
    assert f"{out / 'a' / 'walk.bvh'} already exists; pass --overwrite to replace it" in " ".join(one.stderr.split())
    for sub in ("b", "b/deep"):
        (out / sub).mkdir(parents=True, exist_ok=True)
        (out / sub / "walk.bvh").write_text("taken")
    several = runner.invoke(app, ["batch", str(folder), "--pattern", "**/*.bvh", "--factor", "2", "-o", str(out)])
    assert several.exit_code == 1
    assert "and 2 more already exist; pass --overwrite to replace them" in " ".join(several.stderr.split())
    assert (out / "a" / "walk.bvh").read_text() == "taken"


def test_retime_refuses_to_write_over_its_input(runner: CliRunner, walk_file: Path, tmp_path: Path) -> None:
    src = tmp_path / "walk.bvh"
    src.write_text(walk_file.read_text())
    before = src.read_text()
    result = runner.invoke(app, ["retime", str(src), "--factor", "2", "-o", str(tmp_path / "." / "walk.bvh")])
    assert result.exit_code == 2 and "is the input file itself" in result.stderr
    assert src.read_text() == before
