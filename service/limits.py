"""What one request may demand of the server: memory, time, and a connection.

Three guards (issue 15 §3), each answering problem+json:

* ``check_request_memory`` estimates, from the sizes alone and before any
  work, the memory an operation will need (the motion's channels and frames,
  ``n_partials``, ``include_series``, ``max_frames``, the output length, the
  method) and refuses a request past ``CADENCE_MAX_REQUEST_MEMORY_MB`` with a
  422 that names the parameter to lower. The coefficients are measured peaks
  (``bench/request_memory.py`` prints each estimate beside the measured peak);
  they err on the high side.
* ``BodyTimeoutMiddleware`` gives a client ``CADENCE_BODY_TIMEOUT_S`` to send
  its whole request body, then answers 408 and closes the connection, so a
  stalled upload cannot hold a connection (and a file descriptor) forever.
* ``ConcurrencyLimitMiddleware`` serves at most ``CADENCE_MAX_CONCURRENT_REQUESTS``
  requests at once and answers 503 + ``Retry-After`` past that, at once and
  without reading the body. ``/healthz`` is neither counted nor refused, so
  liveness stays visible during a flood. (uvicorn's own ``--limit-concurrency``
  answers a plain-text 503 and counts /healthz too; this one speaks
  problem+json.)

``raise_fd_limit`` lifts the process's soft file-descriptor limit to what the
cap needs (up to the hard limit) and says so in the log when the hard limit is
lower: past it, the kernel refuses new connections before any of this runs.
What no ASGI middleware can do: time out a client that never finishes its
request *headers* (uvicorn does not either); put a proxy in front for that.
"""

from __future__ import annotations

import logging
import math
import resource
from typing import Any, Iterable

import anyio
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .errors import LimitExceeded, ProblemException, problem_response

__all__ = [
    "estimate_request_bytes",
    "check_request_memory",
    "BodyTimeoutMiddleware",
    "ConcurrencyLimitMiddleware",
    "raise_fd_limit",
]

log = logging.getLogger("cadence.api")

MB = 1024 * 1024

# -- memory: coefficients (bytes), from bench/request_memory.py -----------------------
# decompose_harmonics: what it keeps per channel × partial × frame, and the
# per-partial × frame work arrays of the channel block in flight.
_HARMONICS_PER_CKF = 32
_HARMONICS_PER_KF = 760
_PER_CF = 64  # per channel × frame: the input as floats, trends, residuals
# One float of a JSON answer: the NumPy value, its Python float in a list
# (24 + 8 bytes), and its text in the encoded body.
_PER_OUTPUT_VALUE = 52
# A motion-sized result: the array, its working copies and the JSON body
# (lct measured 64; retime 34 per input and output channel × frame; cycles 20).
_PER_OUTPUT_CF = 64
# retime(method="harmonic") synthesises with work arrays that grow with the
# square of the output length (measured: 2.4 GB for 32,000 output frames,
# whatever the channel count).
_HARMONIC_RETIME_PER_OUT2 = 2.6


def _n(value: Any, default: int) -> int:
    return int(value) if value is not None else default


def _retime_out_frames(params: Any, n_frames: int, fps: float) -> int:
    if getattr(params, "frames", None) is not None:
        return int(params.frames)
    if getattr(params, "factor", None) is not None:
        return int(math.ceil(params.factor * n_frames))
    if getattr(params, "duration_s", None) is not None:
        return int(math.ceil(params.duration_s * fps))
    return n_frames


def _at_output_fps(n_frames: int, fps: float, out_fps: float | None) -> int:
    """Frames of the result resampled to ``out_fps`` (another motion-sized
    result beside it), 0 without a frame-rate change."""
    return 0 if not out_fps else int(math.ceil(n_frames * float(out_fps) / fps))


def _harmonics_core(n_channels: int, n_frames: int, n_partials: int) -> int:
    return (_HARMONICS_PER_CKF * n_channels * n_partials * n_frames
            + _HARMONICS_PER_KF * n_partials * n_frames + _PER_CF * n_channels * n_frames)


def estimate_request_bytes(operation: str, params: Any, *, n_channels: int, n_frames: int,
                           fps: float = 30.0) -> tuple[int, str]:
    """The peak memory ``operation`` with ``params`` will need on a motion of
    ``n_channels`` × ``n_frames``, bytes, and the parameter that drives it
    (the one to name when it is too much). Arithmetic only: nothing is allocated."""
    C, F = max(1, n_channels), max(1, n_frames)
    channels = getattr(params, "channels", None)
    if channels:
        C = len(channels)
    if operation == "harmonics":
        K = _n(getattr(params, "n_partials", None), 6)
        core = _harmonics_core(C, F, K)
        if not getattr(params, "include_series", True):
            return core, "n_partials"
        max_frames = getattr(params, "max_frames", None)
        stride = 1 if max_frames is None else max(1, math.ceil(F / int(max_frames)))
        f_out = math.ceil(F / stride)
        k_out = min(K, _n(getattr(params, "max_partials", None), K))
        values = f_out * (3 * C * k_out + 3 * C + 1)
        answer = 4 * 8 * C * K * F + _PER_OUTPUT_VALUE * values
        if answer > core:
            return answer, "max_frames" if f_out > 1000 else "n_partials"
        return core, "n_partials"
    out_fps = getattr(params, "fps", None)
    if operation == "filter":
        uses_harmonics = getattr(params, "filter", None) != "equalize" or getattr(params, "domain", None) == "harmonic"
        core = _harmonics_core(C, F, _n(getattr(params, "n_partials", None), 6)) if uses_harmonics else 0
        at_fps = _at_output_fps(F, fps, out_fps)
        work = core + _PER_OUTPUT_CF * n_channels * (F + at_fps)
        return work, "fps" if at_fps > F else "n_partials" if uses_harmonics else "motion"
    if operation == "retime":
        f_out = _retime_out_frames(params, F, fps)
        if out_fps and getattr(params, "frames", None) is not None:  # frames counts at the output rate
            f_out = int(math.ceil(f_out * fps / float(out_fps)))
        what = next((n for n in ("frames", "factor", "duration_s") if getattr(params, n, None) is not None), "factor")
        at_fps = _at_output_fps(f_out, fps, out_fps)
        work = _PER_OUTPUT_CF * C * (F + f_out + at_fps)
        if getattr(params, "method", None) == "harmonic":
            work += int(_HARMONIC_RETIME_PER_OUT2 * f_out * f_out) + _harmonics_core(C, F, 6)
        return work, "fps" if at_fps > max(F, f_out) else what
    if operation == "lct_inverse":
        f_out = _n(getattr(params, "n_frames", None), 0) or F
        return _PER_OUTPUT_CF * C * f_out, "n_frames"
    # cycles, lct: a few motion-sized arrays and an answer of the same order.
    return _PER_OUTPUT_CF * C * F, "motion"


def check_request_memory(operation: str, params: Any, *, n_channels: int, n_frames: int, fps: float,
                         budget_mb: float) -> None:
    """Raise ``LimitExceeded`` (422, naming the parameter) when the request's
    estimated memory exceeds ``budget_mb``."""
    need, parameter = estimate_request_bytes(operation, params, n_channels=n_channels, n_frames=n_frames, fps=fps)
    budget = int(budget_mb * MB)
    if need <= budget:
        return
    sizes = f"{n_channels} channels × {n_frames} frames"
    for name in ("n_partials", "include_series", "max_frames", "method", "factor", "frames", "duration_s",
                 "fps", "n_frames", "filter"):
        value = getattr(params, name, None)
        if value is not None:
            sizes += f", {name}={str(value).lower() if isinstance(value, bool) else value}"
    raise LimitExceeded(
        f"this {operation} request would need about {math.ceil(need / MB)} MB ({sizes}); this server allows "
        f"{budget_mb:g} MB per request (CADENCE_MAX_REQUEST_MEMORY_MB): lower {parameter}"
        + (" or set include_series=false" if operation == "harmonics" and parameter == "max_frames" else "")
        + " (a job, Prefer: respond-async, has the same budget)",
        limit_name="max_request_memory_mb", limit=budget_mb, parameter=parameter, estimated_mb=math.ceil(need / MB))


# -- time to send a body -----------------------------------------------------------


class BodyTimeoutMiddleware:
    """408 problem+json when the request body has not all arrived within ``timeout_s``.

    The clock starts when the request reaches the app (its headers are in);
    the body may come in any number of chunks until then. Raised from the
    app's own body read, so the error handlers answer it (with
    ``Connection: close``: the rest of the body is not read).
    """

    def __init__(self, app: ASGIApp, *, timeout_s: float) -> None:
        self.app = app
        self.timeout_s = float(timeout_s)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        deadline = anyio.current_time() + self.timeout_s
        body_done = False

        async def timed_receive() -> Message:
            nonlocal body_done
            if body_done:  # after the body: http.disconnect, whenever it comes
                return await receive()
            remaining = deadline - anyio.current_time()
            with anyio.move_on_after(max(0.0, remaining)) as scope_:
                message = await receive()
            if scope_.cancelled_caught:
                raise ProblemException(
                    408, "Request Timeout",
                    f"the request body did not arrive within {self.timeout_s:g} s (CADENCE_BODY_TIMEOUT_S)",
                    type="body-timeout", headers={"Connection": "close"}, limit_name="body_timeout_s",
                    limit=self.timeout_s)
            if message["type"] != "http.request" or not message.get("more_body", False):
                body_done = True
            return message

        await self.app(scope, timed_receive, send)


# -- requests at once --------------------------------------------------------------


class ConcurrencyLimitMiddleware:
    """503 problem+json + ``Retry-After`` past ``max_requests`` HTTP requests in
    flight; paths in ``exempt`` (``/healthz``) are never counted nor refused."""

    def __init__(self, app: ASGIApp, *, max_requests: int, exempt: Iterable[str] = ("/healthz",),
                 retry_after_s: int = 1) -> None:
        self.app = app
        self.max_requests = int(max_requests)
        self.exempt = frozenset(exempt)
        self.retry_after_s = int(retry_after_s)
        self.in_flight = 0

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or self.max_requests <= 0 or scope.get("path") in self.exempt:
            await self.app(scope, receive, send)
            return
        if self.in_flight >= self.max_requests:
            problem = ProblemException(
                503, "Service Unavailable",
                f"{self.in_flight} requests are in flight, the most this server serves at once "
                "(CADENCE_MAX_CONCURRENT_REQUESTS); retry shortly", type="too-many-connections",
                limit_name="max_concurrent_requests", limit=self.max_requests)
            response = problem_response(problem.to_problem(), instance=scope.get("path"),
                                        headers={"Retry-After": str(self.retry_after_s), "Connection": "close"})
            await response(scope, receive, send)
            return
        self.in_flight += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.in_flight -= 1


# -- file descriptors ----------------------------------------------------------------


def raise_fd_limit(max_requests: int, *, spare: int = 256) -> tuple[int, int]:
    """Lift the soft RLIMIT_NOFILE to ``max_requests + spare`` (the store's files,
    worker pipes, the listening socket...) where the hard limit allows; log a
    warning when it does not. Returns the (soft, hard) limits now in force."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    wanted = max(soft, (max_requests if max_requests > 0 else 1024) + spare)
    ceiling = wanted if hard == resource.RLIM_INFINITY else min(wanted, hard)
    if ceiling > soft:
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (ceiling, hard))
            soft = ceiling
        except (ValueError, OSError) as exc:
            log.warning("could not raise the file-descriptor limit from %d to %d: %s", soft, ceiling, exc)
    if soft < wanted:
        log.warning("the file-descriptor limit is %d (hard %d), below the %d that %d requests at once need "
                    "(CADENCE_MAX_CONCURRENT_REQUESTS): connections past it are refused before the app sees them",
                    soft, hard, wanted, max_requests)
    return soft, hard
