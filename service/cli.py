"""The ``cadence`` command line, for asset pipelines.

::

    cadence serve --host 127.0.0.1 --port 8000 --data-dir ./data
    cadence retime walk.bvh --duration 3.7 --loop -o walk_3.7s.bvh        # local core
    cadence retime walk.bvh --factor 2 -o slow.bvh --url http://host:8000  # on a server
    cadence retime capture_120.bvh --factor 1 --fps 30 -o walk_30fps.bvh     # same motion, 30 fps
    cat walk.bvh | cadence retime - --factor 2 -o - > slow.bvh              # a pipe: - is stdin/stdout
    cadence cycles walk.bvh
    cadence batch clips/ --factor 1.5 -o out/                              # progress bar
    cadence batch clips/ --pattern '**/*.bvh' --factor 2 -o out/           # keeps clips/'s folder tree
    cadence worker                                                          # a Celery worker (scale-out)
    cadence --version

Every command runs on the local core (``motioncore``) unless ``--url`` names a
server; then it goes through ``service.client.CadenceClient`` (``--api-key`` or
``CADENCE_API_KEY`` for a server with keys). Errors print one line to stderr
and exit with status 1 (2 for bad usage); a server that does not answer is one
line naming its URL, and a bad ``CADENCE_*`` setting is one line naming it and
why (exit 2). Results go to stdout only when ``-o -`` asks; every message goes
to stderr, so a pipe carries nothing but BVH. A reader that closes the pipe
early (``| head``) ends the command quietly, with status 0.
"""

from __future__ import annotations

import contextlib
import os
import sys
from enum import Enum
from pathlib import Path
from typing import Any, Iterator, Optional

import typer
from typer.core import TyperGroup

__all__ = ["app", "main"]


class _CadenceGroup(TyperGroup):
    """The command group: a reader that closes the pipe early (``| head``) ends
    the command quietly, with status 0, as ripgrep or ``git log`` do, not with
    click's status 1 and Python's "Exception ignored ... BrokenPipeError"."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except BrokenPipeError:
            _silence_closed_pipes()
            raise typer.Exit(0) from None


def _silence_closed_pipes() -> None:
    """Point stdout and stderr at /dev/null (the Python docs' recipe for EPIPE:
    the interpreter's last flush then has nowhere to fail)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        try:
            os.dup2(devnull, stream.fileno())
        except (OSError, ValueError, AttributeError):  # not a real file (a test runner's buffer)
            pass
    os.close(devnull)


app = typer.Typer(
    cls=_CadenceGroup,
    name="cadence",
    help="Cadence: change how long a motion lasts without changing what the motion is (BVH in, BVH out).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

STDIO = "-"


def _show_version(value: bool) -> None:
    if value:
        from service.version import __version__

        typer.echo(f"cadence {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(False, "--version", callback=_show_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """Cadence: change how long a motion lasts without changing what the motion is (BVH in, BVH out)."""


class Method(str, Enum):
    auto = "auto"
    lct = "lct"
    lct_coefficients = "lct-coefficients"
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


def _read_input(source: str) -> tuple[str, bytes]:
    """(name for messages, bytes) of a file path, or of stdin for ``-``."""
    if source == STDIO:
        return "<stdin>", sys.stdin.buffer.read()
    path = Path(source)
    if not path.is_file():
        raise _fail(f"{source}: no such file", code=2)
    return path.name, path.read_bytes()


def _write_output(target: str, text: str) -> None:
    """Write BVH text to a file, or to stdout for ``-``."""
    if target == STDIO:
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        Path(target).write_text(text)


def _parse_local(raw: bytes, name: str, warned: list[str] | None = None) -> Any:
    """The Motion of BVH bytes, decoded as the core and the server decode them
    (UTF-8, else Latin-1: ``motioncore.parse_bvh`` of bytes). Each parser warning
    is one ``cadence: warning: <name>: ...`` line on stderr, or, with ``warned``,
    appended to it (a batch worker process prints nothing itself)."""
    import motioncore

    def warn(message: str) -> None:
        line = f"cadence: warning: {name}: {message.removeprefix('BVH: ')}"
        if warned is not None:
            warned.append(line)
        else:
            typer.secho(line, err=True, fg=typer.colors.YELLOW)

    return motioncore.parse_bvh(raw, on_warning=warn)


def _retime_local(motion: Any, target: dict[str, Any], *, method: str, loop: bool,
                  fps: float | None = None) -> tuple[Any, dict[str, Any]]:
    """(retimed Motion, report dict) on the local core: the server's own retime
    operation (``service.operations``: ``frames`` counted at ``fps``, the
    frame-rate change with the end segments apart), under no server's limits."""
    from .operations import OPERATIONS, _never_cancelled

    params = {**target, "method": method, "loop": loop, **({"fps": fps} if fps is not None else {})}
    out = OPERATIONS["retime"].execute(params, store=None, progress=_never_cancelled, motion=motion,
                                       limits=_local_limits())
    # The report as `--url` prints it: the retime's report with the frame-rate change beside it.
    report = dict(out.fields["report"])
    if "frame_rate" in out.fields:
        report["frame_rate"] = out.fields["frame_rate"]
    return out.motion, report


def _local_limits() -> Any:
    """The core's own refusals only: no frame, channel or memory caps, and the
    factor range left to the core (its ParameterError, not a server's 422 naming
    CADENCE_* settings)."""
    import math

    from .operations import Limits

    return Limits(max_frames=sys.maxsize, max_channels=sys.maxsize, min_factor=0.0, max_factor=math.inf,
                  max_request_memory_mb=sys.maxsize)


def _client(url: str, api_key: str | None) -> Any:
    from service.client import CadenceClient

    return CadenceClient(url, api_key=api_key)


@contextlib.contextmanager
def _client_hearing(url: str, api_key: str | None, heard: dict[str, str]) -> Iterator[Any]:
    """``_client``, and ``heard`` filled with the last answer's headers (a BVH
    answer's report is in them: ``Cadence-Cadence``)."""
    import httpx

    from service.client import CadenceClient

    def hear(response: httpx.Response) -> None:
        heard.clear()
        heard.update({k.lower(): v for k, v in response.headers.items()})

    with httpx.Client(base_url=url, timeout=60.0, event_hooks={"response": [hear]}) as http, \
            CadenceClient(url, api_key=api_key, http_client=http) as client:
        yield client


def _cadence_warning(name: str, cadence: str | None) -> str | None:
    """The ``cadence: warning: <name>: ...`` line when a retime changed the
    cadence (``report.cadence`` starts ``changed:``: reparam, resample), else None.
    ``cadence`` may be a header's RFC 8187 ``UTF-8''...`` value."""
    if not cadence:
        return None
    if cadence.startswith("UTF-8''"):
        from urllib.parse import unquote

        cadence = unquote(cadence.removeprefix("UTF-8''"))
    if not cadence.startswith("changed"):
        return None
    return f"cadence: warning: {name}: the cadence {cadence}"


def _warn(line: str | None) -> None:
    if line:
        typer.secho(line, err=True, fg=typer.colors.YELLOW)


def _retime_file_local(args: tuple[Path, Path, dict[str, Any], str, bool, float | None],
                       ) -> tuple[str, str | None, list[str]]:
    """Worker of the local batch: (input name, error or None, warning lines)."""
    import motioncore

    src, dst, target, method, loop, fps = args
    warned: list[str] = []
    try:
        motion = _parse_local(src.read_bytes(), str(src), warned)
        out, report = _retime_local(motion, target, method=method, loop=loop, fps=fps)
        warned += filter(None, [_cadence_warning(str(src), report.get("cadence"))])
        dst.parent.mkdir(parents=True, exist_ok=True)
        motioncore.write_bvh(out, dst)
    except (OSError, ValueError) as exc:
        return str(src), str(exc), warned
    return str(src), None, warned


# -- commands ---------------------------------------------------------------------


@app.command()
def serve(
    # No typer envvar= here: Settings reads CADENCE_HOST, CADENCE_PORT, ... itself, so a bad
    # value is its one line naming the setting (typer's would be a box without the value).
    host: Optional[str] = typer.Option(None, help="Interface to listen on (CADENCE_HOST; default 127.0.0.1)."),
    port: Optional[int] = typer.Option(None, help="TCP port (CADENCE_PORT; default 8000)."),
    data_dir: Optional[Path] = typer.Option(None, "--data-dir",
                                            help="Store folder (CADENCE_DATA_DIR; default ./data)."),
    workers: Optional[int] = typer.Option(None, help="Job worker processes (CADENCE_WORKERS; default 2)."),
    log_level: Optional[str] = typer.Option(None, help="uvicorn log level (CADENCE_LOG_LEVEL; default info)."),
) -> None:
    """Start the HTTP service (the embedded default: SQLite store, in-process job queue)."""
    from service.settings import Settings

    given = {"host": host, "port": port, "data_dir": data_dir, "workers": workers, "log_level": log_level}
    try:
        settings = Settings(**{k: v for k, v in given.items() if v is not None})
    except ValueError as exc:  # pydantic's ValidationError: a CADENCE_* variable or an option
        raise _fail(_settings_problem(exc), code=2) from None
    _check_port_free(settings.host, settings.port)  # before the app starts its workers
    import uvicorn

    from service.app import create_app

    typer.echo(f"cadence: serving on http://{settings.host}:{settings.port} "
               f"(data in {Path(settings.data_dir).resolve()})", err=True)
    # The app warns too (its lifespan reads settings.host, which is this host).
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level=settings.log_level)


def _check_port_free(host: str, port: int) -> None:
    """One line and exit 1 when ``host:port`` cannot be listened on (taken, or
    an address this machine does not have), as uvicorn would find out only
    after the app and its job workers had started. SO_REUSEADDR as uvicorn
    binds, so a port in TIME_WAIT is not called taken."""
    import errno
    import socket

    if port == 0:  # the OS picks one
        return
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM,
                                                             flags=socket.AI_PASSIVE)[0]
        with socket.socket(family, kind, proto) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind(address)
    except OSError as exc:  # socket.gaierror is one
        why = exc.strerror or str(exc)
        taken = exc.errno == errno.EADDRINUSE
        hint = "; another server is listening there: stop it or choose another --port" if taken else ""
        raise _fail(f"cannot listen on http://{host}:{port}: {why}{hint}") from None


def _settings_problem(exc: ValueError) -> str:
    """One line naming each bad setting, its value and why (from pydantic's
    ValidationError; the variable is CADENCE_ plus the field's name)."""
    errors = getattr(exc, "errors", None)
    if not callable(errors):
        return f"bad setting: {exc}"
    parts = []
    for e in errors(include_url=False):
        why = str(e.get("msg", "")).removeprefix("Value error, ")
        loc = e.get("loc") or ()
        if loc:
            value = e.get("input")
            if isinstance(value, list):
                value = ",".join(map(str, value))
            setting = f"CADENCE_{str(loc[0]).upper()}"
            parts.append(f"{setting}={value}: {why}" if not isinstance(value, dict) else f"{setting}: {why}")
        else:  # a check across settings names them itself
            parts.append(why)
    return "bad setting: " + "; ".join(parts)


API_KEY_OPTION = typer.Option(None, "--api-key", envvar="CADENCE_API_KEY",
                              help="With --url: the server's API key (sent as Authorization: Bearer).")


@app.command()
def retime(
    input: str = typer.Argument(..., help="Input BVH file, or - for stdin."),
    output: str = typer.Option(..., "-o", "--output", help="Output BVH file, or - for stdout."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Target duration, s."),
    factor: Optional[float] = typer.Option(None, "--factor", help="Output length / input length."),
    frames: Optional[int] = typer.Option(None, "--frames", help="Target frame count."),
    loop: bool = typer.Option(False, "--loop", help="Make the result loop seamlessly."),
    method: Method = typer.Option(Method.auto, "--method", help="Retiming method."),
    fps: Optional[float] = typer.Option(None, "--fps", help="Output frame rate (e.g. 30 for a 120 fps "
                                        "capture): the same duration, resampled. Default: the input's."),
    url: Optional[str] = typer.Option(None, "--url", help="Run on this Cadence server instead of locally."),
    api_key: Optional[str] = API_KEY_OPTION,
    report: bool = typer.Option(False, "--report", help="Print the quality report as JSON (to stderr "
                                "when the result goes to stdout)."),
) -> None:
    """Retime one BVH file to a duration, a factor or a frame count."""
    target = _target(duration, factor, frames)
    _check_fps(fps)
    if input != "-" and output != "-" and Path(output).resolve() == Path(input).resolve():
        raise _fail(f"-o {output} is the input file itself: write the result elsewhere "
                    "(the input would be lost)", code=2)
    name, raw = _read_input(input)
    try:
        if url:
            from service.client import CadenceError

            heard: dict[str, str] = {}
            try:
                with _client_hearing(url, api_key, heard) as client:
                    if report:
                        answer = client.retime(bvh=raw, method=method.value, loop=loop, fps=fps, **target)
                        import motioncore
                        from motioncore.motion_json import motion_from_json

                        text = motioncore.format_bvh(motion_from_json(answer["motion"]))
                        report_dict = answer["report"]
                        if "frame_rate" in answer:
                            report_dict = {**report_dict, "frame_rate": answer["frame_rate"]}
                    else:
                        text = client.retime(bvh=raw, method=method.value, loop=loop, fps=fps, accept="bvh",
                                             **target)
                        report_dict = {"cadence": heard.get("cadence-cadence")}
            except CadenceError as exc:
                raise _fail(str(exc)) from None
            n_frames = _frames_in_bvh_text(text)
        else:
            import motioncore

            out, report_dict = _retime_local(_parse_local(raw, name), target,
                                             method=method.value, loop=loop, fps=fps)
            text = motioncore.format_bvh(out)
            n_frames = out.n_frames
        _write_output(output, text)
    except BrokenPipeError:
        raise  # the reader left (| head): _CadenceGroup ends quietly
    except (OSError, ValueError) as exc:
        raise _fail(f"{name}: {exc}") from None
    if report:
        import orjson

        typer.echo(orjson.dumps(report_dict, option=orjson.OPT_INDENT_2 | orjson.OPT_SERIALIZE_NUMPY,
                                default=str).decode(), err=output == STDIO)
    typer.echo(f"{'<stdout>' if output == STDIO else output}: {n_frames} frames", err=True)
    _warn(_cadence_warning(name, report_dict.get("cadence")))


def _check_fps(fps: float | None) -> None:
    """A bad --fps is bad usage (exit 2), before any file is read or any server asked."""
    if fps is None:
        return
    from motioncore.errors import ParameterError
    from motioncore.frame_rate import check_fps

    try:
        check_fps(fps)
    except ParameterError as exc:
        raise _fail(f"--{exc}", code=2) from None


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
    input: str = typer.Argument(..., help="Input BVH file, or - for stdin."),
    url: Optional[str] = typer.Option(None, "--url", help="Ask this Cadence server instead of the local core."),
    api_key: Optional[str] = API_KEY_OPTION,
    as_json: bool = typer.Option(False, "--json", help="Print the whole analysis as JSON."),
) -> None:
    """Print the fundamental cycle and the per-group cycles of a BVH file."""
    import orjson

    name, raw = _read_input(input)
    try:
        if url:
            from service.client import CadenceError

            try:
                with _client(url, api_key) as client:
                    analysis: dict[str, Any] = dict(client.cycles(bvh=raw))
            except CadenceError as exc:
                raise _fail(str(exc)) from None
        else:
            from motioncore.cycles import detect_cycles

            motion = _parse_local(raw, name)
            analysis = detect_cycles(motion, track=as_json).to_dict()
    except (OSError, ValueError) as exc:
        raise _fail(f"{name}: {exc}") from None
    if as_json:
        typer.echo(orjson.dumps(analysis, option=orjson.OPT_INDENT_2).decode())
        return
    fundamental = analysis.get("fundamental", analysis)
    typer.echo(f"{name}: {_cycle_line(fundamental)}")
    groups = analysis.get("groups") or {}
    items = groups.items() if isinstance(groups, dict) else ((g.get("name", "?"), g) for g in groups)
    for group_name, group in items:
        typer.echo(f"  {group_name:<16} {_cycle_line(group)}")


def _cycle_line(c: dict[str, Any]) -> str:
    period = c.get("period_frames")
    if period is None:
        return f"no cycle found (confidence {c.get('confidence', 0):.2f})"
    return (f"period {period:.2f} frames = {c.get('period_s', float('nan')):.3f} s, "
            f"confidence {c.get('confidence', float('nan')):.2f}")


def _any_case(pattern: str) -> str:
    """``pattern`` with every letter outside a ``[...]`` class matching either
    case, so ``*.bvh`` finds ``Walk.BVH`` on any file system (Python 3.11's
    ``Path.glob`` has no ``case_sensitive``)."""
    out, in_class = [], False
    for c in pattern:
        if c == "[":
            in_class = True
        elif c == "]":
            in_class = False
        out.append(f"[{c.lower()}{c.upper()}]" if c.isalpha() and not in_class and c.lower() != c.upper() else c)
    return "".join(out)


def _batch_plan(folder: Path, pattern: str, output_dir: Path, *, overwrite: bool) -> list[tuple[Path, Path]]:
    """(source, destination) pairs: each match's path under ``folder`` is kept under
    ``output_dir``, so ``a/walk.bvh`` and ``b/walk.bvh`` stay two files. Refuses
    (exit 1) to replace a file that exists unless ``overwrite``, before any work."""
    into = output_dir.resolve()
    if into == folder.resolve():
        raise _fail(f"-o {output_dir} is the input folder: the results would write over the inputs; "
                    "choose another folder", code=2)
    # A results folder inside the input tree is never read as input, so the next
    # recursive run does not retime the results again (one above it, `-o .` for
    # `clips/a`, holds every input: nothing is skipped then).
    inside = folder.resolve() in into.parents
    files = sorted(p for p in folder.glob(_any_case(pattern))
                   if p.is_file() and not (inside and into in p.resolve().parents))
    if not files:
        raise _fail(f"no file matches {pattern!r} in {folder}")
    plan = [(src, output_dir / src.relative_to(folder)) for src in files]
    if not overwrite:
        existing = [dst for _, dst in plan if dst.exists()]
        if existing:
            more = f" and {len(existing) - 1} more" if len(existing) > 1 else ""
            verb, them = ("already exist", "them") if len(existing) > 1 else ("already exists", "it")
            raise _fail(f"{existing[0]}{more} {verb}; pass --overwrite to replace {them}")
    return plan


# A hold this run took on the server: (motion id, holder).
Hold = tuple[str, str]


@app.command()
def batch(
    folder: Path = typer.Argument(..., exists=True, file_okay=False, help="Folder of BVH files."),
    output_dir: Path = typer.Option(..., "-o", "--output-dir", help="Folder for the results (created); "
                                    "each result keeps its path under FOLDER."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Target duration, s."),
    factor: Optional[float] = typer.Option(None, "--factor", help="Output length / input length."),
    frames: Optional[int] = typer.Option(None, "--frames", help="Target frame count."),
    loop: bool = typer.Option(False, "--loop", help="Make every result loop seamlessly."),
    method: Method = typer.Option(Method.auto, "--method"),
    fps: Optional[float] = typer.Option(None, "--fps", help="Output frame rate (e.g. 30 for a 120 fps "
                                        "capture): the same duration, resampled. Default: the input's."),
    pattern: str = typer.Option("*.bvh", "--pattern", help="Which files of the folder (glob; '**/*.bvh' "
                                "for every subfolder)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace results that already exist "
                                   "(by default the batch refuses to start)."),
    url: Optional[str] = typer.Option(None, "--url", help="Run as one batch job on this Cadence server."),
    api_key: Optional[str] = API_KEY_OPTION,
    jobs: int = typer.Option(1, "--jobs", "-j", min=1, help="Local worker processes."),
    timeout: float = typer.Option(3600.0, "--timeout", help="With --url: how long to wait for the job, s."),
    clean_up: bool = typer.Option(False, "--clean-up", help="With --url: release what this run stored on the "
                                  "server (its uploads and outputs) when done: each is deleted unless another "
                                  "client's upload or job holds the same motion too (the store is keyed by "
                                  "content)."),
) -> None:
    """Retime every BVH file of a folder, with a progress bar."""
    from tqdm import tqdm

    target = _target(duration, factor, frames)
    _check_fps(fps)
    plan = _batch_plan(folder, pattern, output_dir, overwrite=overwrite)
    output_dir.mkdir(parents=True, exist_ok=True)
    if url:
        failed = _batch_remote(url, api_key, plan, target, method=method.value, loop=loop, fps=fps,
                               timeout_s=timeout, clean_up=clean_up)
    else:
        tasks = [(src, dst, target, method.value, loop, fps) for src, dst in plan]
        with tqdm(total=len(tasks), unit="file", desc="retime", file=sys.stderr) as bar:
            if jobs == 1:
                outcomes: Any = map(_retime_file_local, tasks)
                failed = _tally(outcomes, bar)
            else:
                from concurrent.futures import ProcessPoolExecutor

                with ProcessPoolExecutor(max_workers=jobs) as pool:
                    failed = _tally(pool.map(_retime_file_local, tasks), bar)
    for name, error in failed:
        typer.secho(f"cadence: {name}: {error}", err=True, fg=typer.colors.RED)
    typer.echo(f"{len(plan) - len(failed)} of {len(plan)} file(s) written to {output_dir}", err=True)
    if failed:
        raise typer.Exit(1)


def _tally(outcomes: Any, bar: Any) -> list[tuple[str, str]]:
    """The (name, error) of each failed local outcome; warnings printed above the bar."""
    failed = []
    for name, error, warned in outcomes:
        for line in warned:
            bar.write(line, file=sys.stderr)
        bar.update(1)
        if error:
            failed.append((name, error))
    return failed


def _batch_remote(url: str, api_key: str | None, plan: list[tuple[Path, Path]], target: dict[str, Any], *,
                  method: str, loop: bool, fps: float | None, timeout_s: float,
                  clean_up: bool = False) -> list[tuple[str, str]]:
    """Upload, run one ``batch`` job, download each result as BVH, and with
    ``clean_up`` release what this run holds (its uploads, its outputs; also on
    an error or a cancel): the (name, error) of each failure. A release deletes
    only what nothing else holds (``POST /v1/motions/{id}/release``): the store
    is keyed by content, so another client may hold the same motion. Without
    ``clean_up`` what it stored stays.

    The uploads are held for one holder of this run's own, the outputs for the
    batch job's holder, ``job:<job id>`` (the result does not name it): a
    release is per holder and idempotent, so releasing never drops another
    client's hold."""
    import uuid

    from service.client import CadenceError

    failed: list[tuple[str, str]] = []
    made: list[Hold] = []  # each hold this run took: its uploads', its batch's outputs'
    holder = f"cli-batch-{uuid.uuid4().hex}"
    params = {**target, "method": method, "loop": loop, **({"fps": fps} if fps is not None else {})}
    try:
        with _client(url, api_key) as client:
            client.health()  # a dead server is one line, before any progress bar
            try:
                ids = _upload_all(client, plan, made, failed, holder=holder)
                if ids:
                    failed += _retime_remote(client, ids, params, made, timeout_s=timeout_s, clean_up=clean_up)
            finally:
                if clean_up:
                    _release_stored(client, made)
    except CadenceError as exc:
        raise _fail(str(exc)) from None
    return failed


def _upload_all(client: Any, plan: list[tuple[Path, Path]], made: list[Hold],
                failed: list[tuple[str, str]], *, holder: str) -> dict[str, list[tuple[Path, Path]]]:
    """Upload each input, held for ``holder``: {motion id: its (input, output)
    pairs}; ``made`` gets each motion's hold (stored now or found: either is
    held; two identical files are one hold), ``failed`` the refused inputs."""
    from tqdm import tqdm

    from service.client import CadenceAPIError

    ids: dict[str, list[tuple[Path, Path]]] = {}  # two identical files share one stored motion
    for src, dst in tqdm(plan, unit="file", desc="upload", file=sys.stderr):
        try:
            summary = client.upload_motion(src, holder=holder)
        except CadenceAPIError as exc:
            failed.append((str(src), str(exc)))
            continue
        if summary["id"] not in ids:
            made.append((summary["id"], summary.get("holder", holder)))
        ids.setdefault(summary["id"], []).append((src, dst))
    return ids


def _retime_remote(client: Any, ids: dict[str, list[tuple[Path, Path]]], params: dict[str, Any],
                   made: list[Hold], *, timeout_s: float, clean_up: bool) -> list[tuple[str, str]]:
    """The batch job, its outputs stored on the server and fetched one by one
    as BVH (a 28-file corpus batch inline was one 49 MB JSON answer); the items
    a full store could not keep (CADENCE_MAX_STORED_MOTIONS) run again in a
    second job with their outputs inline."""
    from service.holders import job_holder

    failed: list[tuple[str, str]] = []
    job = _submit_batch(client, list(ids), params, store_results=True)
    result = _wait_for_batch(client, job, made, timeout_s=timeout_s)
    full = [item["motion_id"] for item in result["items"] if not item["ok"] and _store_full(item["error"])]
    failed += _write_items(client, [item for item in result["items"] if item["motion_id"] not in full], ids,
                           made if clean_up else [], job_holder(job["id"]))
    if full:
        job = _submit_batch(client, full, params, store_results=False)
        failed += _write_items(client, _wait_for_batch(client, job, made, timeout_s=timeout_s)["items"], ids,
                               made if clean_up else [])
    return failed


def _store_full(problem: dict[str, Any]) -> bool:
    return problem.get("limit_name") == "max_stored_motions"


def _submit_batch(client: Any, motion_ids: list[str], params: dict[str, Any], *, store_results: bool) -> Any:
    return client.submit_batch("retime", motion_ids, params, store_results=store_results)


def _wait_for_batch(client: Any, job: Any, made: list[Hold], *, timeout_s: float) -> dict[str, Any]:
    """The finished job's result, with a progress bar; ``made`` gets its outputs
    (a cancelled or failed batch releases its own). A timeout or Ctrl-C cancels
    the job (and ``made`` gets the outputs of one that ended first)."""
    from tqdm import tqdm

    from service.client import Job, JobTimeoutError

    with tqdm(total=1.0, unit="job", desc="retime", file=sys.stderr,
              bar_format="{l_bar}{bar}| {n:.0%} [{elapsed}<{remaining}]") as bar:
        def show(j: Job) -> None:
            bar.n = j["progress"]
            bar.refresh()

        try:
            done = client.wait_for_job(job["id"], timeout=timeout_s, poll_s=0.5, on_progress=show)
        except (JobTimeoutError, KeyboardInterrupt) as exc:
            message, ended = _cancelled(client, job["id"], exc)
            if ended == "succeeded":  # it ended before the cancel: its outputs are stored
                made.extend(_outputs(client.get_job_result(job["id"], operation="batch"), job["id"]))
            raise _fail(message, code=1 if isinstance(exc, Exception) else 130) from None
    if done["status"] != "succeeded":
        raise _fail(f"batch job {done['id']} ended {done['status']}: {(done['error'] or {}).get('detail', '')}")
    result: dict[str, Any] = client.get_job_result(done["id"], operation="batch")
    made.extend(_outputs(result, done["id"]))
    return result


def _outputs(result: dict[str, Any], job_id: str) -> list[Hold]:
    """The outputs a batch stored or found stored, each held for the batch's
    holder (``output_created`` says only whether it was new), so each is released."""
    from service.holders import job_holder

    holder = job_holder(job_id)
    return [(item["output_motion_id"], holder) for item in result["items"] if item.get("output_motion_id")]


def _write_items(client: Any, items: list[dict[str, Any]], ids: dict[str, list[tuple[Path, Path]]],
                 made: list[Hold], holder: str = "") -> list[tuple[str, str]]:
    """Write each item's output (fetched as BVH, or inline) to its files, and
    release a fetched output's hold in ``made`` (``holder``'s: the batch's; with
    --clean-up) as soon as it is written."""
    from tqdm import tqdm

    from service.client import CadenceAPIError

    failed: list[tuple[str, str]] = []
    for item in tqdm(items, unit="file", desc="download", file=sys.stderr):
        pairs = ids[item["motion_id"]]
        if not item["ok"]:
            failed += [(str(src), str(item["error"].get("detail", item["error"]))) for src, _ in pairs]
            continue
        try:
            text = _item_bvh(client, item)
        except (ValueError, KeyError, CadenceAPIError) as exc:  # one item lost, not the run
            failed += [(str(src), f"could not fetch the result: {exc}") for src, _ in pairs]
            continue
        cadence = ((item.get("result") or {}).get("report") or {}).get("cadence")
        for src, dst in pairs:
            try:
                dst.parent.mkdir(parents=True, exist_ok=True)
                dst.write_text(text)
            except OSError as exc:
                failed.append((str(src), f"could not write the result: {exc}"))
            else:
                if line := _cadence_warning(str(src), cadence):
                    tqdm.write(line, file=sys.stderr)
        output = (str(item.get("output_motion_id")), holder)
        if output in made:  # (its input's hold is another entry, released at the end)
            made.remove(output)
            _release_stored(client, [output])
    return failed


def _item_bvh(client: Any, item: dict[str, Any]) -> str:
    if "output_motion_id" in item:
        # Fetched as BVH text and written as it is: no parsing, so no core (and
        # no SciPy) to import, which took seconds before the first download.
        text: str = client.get_motion(item["output_motion_id"], accept="bvh")
        return text
    import motioncore
    from motioncore.motion_json import motion_from_json

    return motioncore.format_bvh(motion_from_json(item["result"]["motion"]))


def _release_stored(client: Any, holds: list[Hold]) -> None:
    """Release this run's holds (motion id, holder): each motion is deleted only
    when nothing else holds it; one line for what could not be released (never
    an error of the run)."""
    from service.client import CadenceAPIError, CadenceError

    left = []
    for motion_id, holder in holds:
        try:
            client.release_motion(motion_id, holder)
        except CadenceAPIError as exc:
            if exc.status != 404:  # gone already is what was wanted
                left.append(motion_id)
        except CadenceError:
            left.append(motion_id)
    if left:
        typer.secho(f"cadence: could not release {len(left)} motion(s) this batch stored on the server: "
                    f"{', '.join(left[:5])}{' …' if len(left) > 5 else ''}", err=True, fg=typer.colors.YELLOW)


def _cancelled(client: Any, job_id: str, why: BaseException) -> tuple[str, str | None]:
    """Cancel a batch job the CLI stops waiting for (``--timeout``, Ctrl-C), so it
    does not run on unseen: what happened to it, in words, and its status."""
    from service.client import CadenceError

    reason = str(why) if isinstance(why, Exception) else "interrupted"
    try:
        job = client.cancel_job(job_id)
    except CadenceError as exc:
        return f"{reason}; could not cancel job {job_id}: {exc}", None
    return f"{reason}; cancelled job {job_id} (status: {job['status']})", job["status"]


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
