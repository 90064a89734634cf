"""The ``cadence`` command line, for asset pipelines.

::

    cadence serve --host 127.0.0.1 --port 8000 --data-dir ./data
    cadence retime walk.bvh --duration 3.7 --loop -o walk_3.7s.bvh        # local core
    cadence retime walk.bvh --factor 2 -o slow.bvh --url http://host:8000  # on a server
    cadence cycles walk.bvh
    cadence batch clips/ --factor 1.5 -o out/                              # progress bar
    cadence worker                                                          # a Celery worker (scale-out)

Every command runs on the local core (``motioncore``) unless ``--url`` names a
server; then it goes through ``service.client.CadenceClient``. Errors print one
line to stderr and exit with status 1 (2 for bad usage).
"""

from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path
from typing import Any, Optional

import typer

__all__ = ["app", "main"]

app = typer.Typer(
    name="cadence",
    help="Cadence: change how long a motion lasts without changing what the motion is (BVH in, BVH out).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


class Method(str, Enum):
    auto = "auto"
    lct = "lct"
    reparam = "reparam"
    harmonic = "harmonic"
    resample = "resample"


def _fail(message: str, code: int = 1) -> "typer.Exit":
    typer.secho(f"cadence: {message}", err=True, fg=typer.colors.RED)
    return typer.Exit(code)


def _target(duration: float | None, factor: float | None, frames: int | None) -> dict[str, Any]:
    given = {k: v for k, v in (("duration_s", duration), ("factor", factor), ("frames", frames)) if v is not None}
    if len(given) != 1:
        raise _fail("give exactly one of --duration, --factor or --frames", code=2)
    return given


# -- local core -------------------------------------------------------------------


def _retime_local(path: Path, target: dict[str, Any], *, method: str, loop: bool) -> tuple[Any, dict[str, Any]]:
    """(retimed Motion, report dict) on the local core."""
    import motioncore
    from motioncore.retime import retime as core_retime

    motion = motioncore.read_bvh(path)
    result = core_retime(motion, method=method, loop=loop, **target)
    out = result.motion if hasattr(result, "motion") else motion.with_data(result.data)
    report = result.report
    report_dict = report.to_dict() if hasattr(report, "to_dict") else dict(report) if report else {}
    return out, report_dict


def _retime_file_local(args: tuple[Path, Path, dict[str, Any], str, bool]) -> tuple[str, str | None]:
    """Worker of the local batch: (input name, error or None)."""
    import motioncore

    src, dst, target, method, loop = args
    try:
        out, _ = _retime_local(src, target, method=method, loop=loop)
        motioncore.write_bvh(out, dst)
    except (OSError, ValueError) as exc:
        return src.name, str(exc)
    return src.name, None


# -- commands ---------------------------------------------------------------------


@app.command()
def serve(
    host: str = typer.Option("127.0.0.1", envvar="CADENCE_HOST", help="Interface to listen on."),
    port: int = typer.Option(8000, envvar="CADENCE_PORT", help="TCP port."),
    data_dir: Optional[Path] = typer.Option(None, "--data-dir", envvar="CADENCE_DATA_DIR",
                                            help="Store folder (default ./data)."),
    workers: Optional[int] = typer.Option(None, envvar="CADENCE_WORKERS", help="Job worker processes (default 2)."),
    log_level: str = typer.Option("info", envvar="CADENCE_LOG_LEVEL", help="uvicorn log level."),
) -> None:
    """Start the HTTP service (the embedded default: SQLite store, in-process job queue)."""
    import uvicorn

    from service.app import create_app
    from service.settings import Settings

    overrides: dict[str, Any] = {"host": host, "port": port, "log_level": log_level}
    if data_dir is not None:
        overrides["data_dir"] = data_dir
    if workers is not None:
        overrides["workers"] = workers
    settings = Settings(**overrides)
    typer.echo(f"cadence: serving on http://{host}:{port} (data in {Path(settings.data_dir).resolve()})", err=True)
    uvicorn.run(create_app(settings), host=host, port=port, log_level=log_level)


@app.command()
def retime(
    input: Path = typer.Argument(..., exists=True, dir_okay=False, readable=True, help="Input BVH file."),
    output: Path = typer.Option(..., "-o", "--output", help="Output BVH file."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Target duration, s."),
    factor: Optional[float] = typer.Option(None, "--factor", help="Output length / input length."),
    frames: Optional[int] = typer.Option(None, "--frames", help="Target frame count."),
    loop: bool = typer.Option(False, "--loop", help="Make the result loop seamlessly."),
    method: Method = typer.Option(Method.auto, "--method", help="Retiming method."),
    url: Optional[str] = typer.Option(None, "--url", help="Run on this Cadence server instead of locally."),
    report: bool = typer.Option(False, "--report", help="Print the quality report as JSON."),
) -> None:
    """Retime one BVH file to a duration, a factor or a frame count."""
    target = _target(duration, factor, frames)
    try:
        if url:
            from service.client import CadenceAPIError, CadenceClient

            try:
                with CadenceClient(url) as client:
                    text = client.retime(bvh=input, method=method.value, loop=loop, accept="bvh", **target)
            except CadenceAPIError as exc:
                raise _fail(str(exc)) from None
            output.write_text(text)
            n_frames = _frames_in_bvh_text(text)
        else:
            import motioncore

            out, report_dict = _retime_local(input, target, method=method.value, loop=loop)
            motioncore.write_bvh(out, output)
            n_frames = out.n_frames
            if report:
                import orjson

                typer.echo(orjson.dumps(report_dict, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY,
                                        default=str).decode())
    except (OSError, ValueError) as exc:
        raise _fail(str(exc)) from None
    typer.echo(f"{output}: {n_frames} frames", err=True)


def _frames_in_bvh_text(text: str) -> int | None:
    for line in text.splitlines():
        if line.strip().lower().startswith("frames:"):
            try:
                return int(line.split(":", 1)[1])
            except ValueError:
                return None
    return None


@app.command()
def cycles(
    input: Path = typer.Argument(..., exists=True, dir_okay=False, readable=True, help="Input BVH file."),
    url: Optional[str] = typer.Option(None, "--url", help="Ask this Cadence server instead of the local core."),
    as_json: bool = typer.Option(False, "--json", help="Print the whole analysis as JSON."),
) -> None:
    """Print the fundamental cycle and the per-group cycles of a BVH file."""
    import orjson

    try:
        if url:
            from service.client import CadenceAPIError, CadenceClient

            try:
                with CadenceClient(url) as client:
                    analysis = client.cycles(bvh=input)
            except CadenceAPIError as exc:
                raise _fail(str(exc)) from None
        else:
            import motioncore
            from motioncore.cycles import detect_cycles

            analysis = detect_cycles(motioncore.read_bvh(input), track=as_json).to_dict()
    except (OSError, ValueError) as exc:
        raise _fail(str(exc)) from None
    if as_json:
        typer.echo(orjson.dumps(analysis, option=orjson.OPT_INDENT_2).decode())
        return
    fundamental = analysis.get("fundamental", analysis)
    typer.echo(f"{input.name}: {_cycle_line(fundamental)}")
    groups = analysis.get("groups") or {}
    items = groups.items() if isinstance(groups, dict) else ((g.get("name", "?"), g) for g in groups)
    for name, group in items:
        typer.echo(f"  {name:<16} {_cycle_line(group)}")


def _cycle_line(c: dict[str, Any]) -> str:
    period = c.get("period_frames")
    if period is None:
        return f"no cycle found (confidence {c.get('confidence', 0):.2f})"
    return (f"period {period:.2f} frames = {c.get('period_s', float('nan')):.3f} s, "
            f"confidence {c.get('confidence', float('nan')):.2f}")


@app.command()
def batch(
    folder: Path = typer.Argument(..., exists=True, file_okay=False, help="Folder of BVH files."),
    output_dir: Path = typer.Option(..., "-o", "--output-dir", help="Folder for the results (created)."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Target duration, s."),
    factor: Optional[float] = typer.Option(None, "--factor", help="Output length / input length."),
    frames: Optional[int] = typer.Option(None, "--frames", help="Target frame count."),
    loop: bool = typer.Option(False, "--loop", help="Make every result loop seamlessly."),
    method: Method = typer.Option(Method.auto, "--method"),
    pattern: str = typer.Option("*.bvh", "--pattern", help="Which files of the folder (glob)."),
    url: Optional[str] = typer.Option(None, "--url", help="Run as one batch job on this Cadence server."),
    jobs: int = typer.Option(1, "--jobs", "-j", min=1, help="Local worker processes."),
    timeout: float = typer.Option(3600.0, "--timeout", help="With --url: how long to wait for the job, s."),
) -> None:
    """Retime every BVH file of a folder, with a progress bar."""
    from tqdm import tqdm

    target = _target(duration, factor, frames)
    files = sorted(p for p in folder.glob(pattern) if p.is_file())
    if not files:
        raise _fail(f"no file matches {pattern!r} in {folder}")
    output_dir.mkdir(parents=True, exist_ok=True)
    if url:
        failed = _batch_remote(url, files, output_dir, target, method=method.value, loop=loop, timeout_s=timeout)
    else:
        tasks = [(src, output_dir / src.name, target, method.value, loop) for src in files]
        failed = []
        with tqdm(total=len(tasks), unit="file", desc="retime", file=sys.stderr) as bar:
            if jobs == 1:
                outcomes = map(_retime_file_local, tasks)
                for name, error in outcomes:
                    bar.update(1)
                    if error:
                        failed.append((name, error))
            else:
                from concurrent.futures import ProcessPoolExecutor

                with ProcessPoolExecutor(max_workers=jobs) as pool:
                    for name, error in pool.map(_retime_file_local, tasks):
                        bar.update(1)
                        if error:
                            failed.append((name, error))
    for name, error in failed:
        typer.secho(f"cadence: {name}: {error}", err=True, fg=typer.colors.RED)
    typer.echo(f"{len(files) - len(failed)} of {len(files)} file(s) written to {output_dir}", err=True)
    if failed:
        raise typer.Exit(1)


def _batch_remote(url: str, files: list[Path], output_dir: Path, target: dict[str, Any], *, method: str,
                  loop: bool, timeout_s: float) -> list[tuple[str, str]]:
    """Upload, run one ``batch`` job, download: the (name, error) of each failure."""
    from tqdm import tqdm

    import motioncore
    from motioncore.motion_json import motion_from_json
    from service.client import CadenceAPIError, CadenceClient, JobTimeoutError

    failed: list[tuple[str, str]] = []
    try:
        with CadenceClient(url) as client:
            ids: dict[str, list[Path]] = {}  # two identical files share one stored motion
            for src in tqdm(files, unit="file", desc="upload", file=sys.stderr):
                try:
                    ids.setdefault(client.upload_motion(src)["id"], []).append(src)
                except CadenceAPIError as exc:
                    failed.append((src.name, str(exc)))
            if not ids:
                return failed
            job = client.submit_batch("retime", list(ids), {**target, "method": method, "loop": loop})
            with tqdm(total=1.0, unit="job", desc="retime", file=sys.stderr,
                      bar_format="{l_bar}{bar}| {n:.0%} [{elapsed}<{remaining}]") as bar:
                def show(j: Any) -> None:
                    bar.n = j.progress
                    bar.refresh()

                done = client.wait_for_job(job.id, timeout=timeout_s, poll_s=0.5, on_progress=show)
            if done.status != "succeeded":
                raise _fail(f"batch job {done.id} ended {done.status}: {(done.error or {}).get('detail', '')}")
            result = client.get_job_result(done.id)
            for item in result["items"]:
                sources = ids[item["motion_id"]]
                if not item["ok"]:
                    failed += [(src.name, str(item["error"].get("detail", item["error"]))) for src in sources]
                    continue
                try:
                    if item.get("output_motion_id"):  # stored on the server: fetch it as BVH
                        text = client.get_motion(item["output_motion_id"], accept="bvh")
                    else:
                        text = motioncore.format_bvh(motion_from_json(item["result"]["motion"]))
                except (ValueError, KeyError, CadenceAPIError) as exc:
                    failed += [(src.name, f"could not fetch the result: {exc}") for src in sources]
                    continue
                for src in sources:
                    try:
                        (output_dir / src.name).write_text(text)
                    except OSError as exc:
                        failed.append((src.name, f"could not write the result: {exc}"))
    except JobTimeoutError as exc:
        raise _fail(str(exc)) from None
    except CadenceAPIError as exc:
        raise _fail(str(exc)) from None
    return failed


@app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def worker(
    ctx: typer.Context,
    concurrency: Optional[int] = typer.Option(None, "--concurrency", "-c", help="Worker processes."),
    loglevel: str = typer.Option("info", "--loglevel", "-l"),
) -> None:
    """Start a Celery worker for the scale-out backend (needs the 'scale' extra)."""
    try:
        from service import worker as worker_module
    except ImportError as exc:
        raise _fail(f"the Celery worker is not available in this installation ({exc}); "
                    "install the scale extra: pip install 'cadence[scale]'") from None
    try:
        worker_module.main(concurrency=concurrency, loglevel=loglevel, argv=list(ctx.args))
    except ImportError as exc:  # celery/redis/psycopg missing: imported only when the worker starts
        raise _fail(f"the Celery worker needs the scale extra ({exc}); pip install 'cadence[scale]'") from None


def main() -> None:
    """Console-script entry point (``cadence``)."""
    app()


if __name__ == "__main__":  # python -m service.cli
    main()
