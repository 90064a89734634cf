"""Service benchmark: uvicorn on loopback in a subprocess, load from this process (httpx).

    .venv/bin/python bench/service.py            # the full run (about a minute)
    .venv/bin/python bench/service.py --quick    # fewer requests, for a smoke run

Prints throughput and p50/p99 latency for each line, with its baseline beside it:

1. ``GET /healthz`` (idle) — the floor of one HTTP round trip;
2. ceiling — ``POST /_bench/ceiling``: the same request body as line 4, parsed
   with orjson, answered with a precomputed answer of the same size (line 4's
   own response, primed once and re-encoded with orjson on every call: the
   same bytes and the same encode time as the real route's NumPy form), both
   in one worker-thread hop as the real route does them, through the same
   middleware stack, so the cost of HTTP + JSON alone is known. The route
   exists only in this script's server process (it wraps ``create_app``),
   never in the real app;
3. service floor — ``POST /_bench/service-floor``: the retime endpoint's own
   handler (the same body read, JSON decode, motion validation, params and
   limits, thread hop, report and JSON answer; checked to answer the same bytes)
   with the core's answer computed once and reused: what the service costs
   around the core, a zero-cost core's throughput (bench-only, like line 2);
4. ``POST /v1/retime`` of a one-cycle clip (120 frames × 96 channels at 120 fps
   → 3.7 s), JSON in and out, the same inline motion every request: it takes
   the one-cycle shortcut (``path`` "tile": whole cycles laid end to end), not
   the real path, and its analysis plan is cached after the first request;
4b. the real path on a real multi-cycle walk (``cmu_12_01_walk.bvh``: 524
   frames × 96 channels at 120 fps, 3.4 strides; skipped without the corpus)
   → 600 frames, in two modes, each beside a ceiling of its own request and
   answer sizes (``/_bench/ceiling?slot=…``): **cold**, a new inline motion
   every request (one value changed, so the content key is new and the whole
   analysis runs; goal ≥ 25% of its ceiling), and **warm**, one motion stored
   with ``?analyse=true`` and retimed by id to a different length every request
   (600, 599, 601, … frames; goal ≥ 50% of its ceiling); with the warm
   service floor (the stored walk by id, core precomputed) and the warm line
   again with gzip for comparison. Lines 2-4b send ``Accept-Encoding:
   identity`` (a game server on loopback; httpx asks for gzip by default).
   The cold and warm lines also print their ratio in each of the 4 rounds:
   on a shared machine the rounds drift apart, and the spread says how far
   one run's overall ratio can be trusted;
5. a ~2 MB corpus BVH (``cmu_01_01_hops.bvh``) uploaded as a multipart file to
   ``POST /v1/retime`` with ``Accept: application/x-bvh`` (upload + retime + BVH
   download in one round trip, the curl form). Goal: p50 ≤ 250 ms. Baseline:
   the same parse + retime + format on the local core, no HTTP;
6. ``GET /healthz`` while batch-retime jobs keep both workers busy (the queue
   is kept topped up). Goal: p99 < 50 ms. Baselines: line 1, and /healthz
   beside plain CPU hogs at the workers' priority (what any load costs here).

Every load is bounded in count and in time. Lines 2, 3 and 4 use the same
client concurrency (one connection per core) and run in alternating rounds, so
their ratios hold on a noisy machine even when absolute times do not. Also
printed: orjson against the stdlib ``json`` encoding line 4's response, so
"JSON encoding is not the bottleneck" is a measured claim; the server
process's CPU per request on lines 2, 3 and 4 (from /proc: line 4 minus line 3
is the core's share); and line 4's work in this process without HTTP (decode +
motion, core retime and its report, the JSON answer). A ``--quick`` run's
rounds are too short for the ratio (a fixed per-round cost weighs on every
line): read the ratio from a full run.

``--code DIR`` (the walk lines): a second server from another checkout
(``DIR/bench/service.py --serve``, that checkout first on PYTHONPATH; e.g.
``git archive main | tar -x -C /tmp/base``), whose walk cold and warm lines
run in the same alternating rounds as ours, each with its own server CPU per
request and its share of our ceiling: a before/after through the same drift.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import httpx
import numpy as np
import orjson

ROOT = Path(__file__).resolve().parent.parent
# Run as a script, this file's folder comes first on sys.path, and this file
# ("service.py") would shadow the ``service`` package it benchmarks.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
if str(ROOT) not in sys.path:  # the helpers live in tests/
    sys.path.insert(0, str(ROOT))

from tests.distributed.servers import free_port, terminate  # noqa: E402
CORPUS = Path(os.environ.get("CADENCE_CORPUS", ROOT.parent / "shared" / "corpus"))
BIG_BVH = "cmu_01_01_hops.bvh"


# -- the server side (runs in the subprocess) ---------------------------------------------


def _bench_app(data_dir: str, workers: int) -> Any:
    """The real app plus two bench-only routes (this process only)."""
    import anyio.to_thread
    from starlette.requests import Request
    from starlette.responses import Response
    from starlette.routing import Route

    from service.app import create_app
    from service.operations import OPERATIONS
    from service.routers.operations import _endpoint
    from service.settings import Settings

    app = create_app(Settings(data_dir=Path(data_dir), workers=workers, max_queued_jobs=10_000))
    primed: dict[str, Any] = {}

    # One primed answer per slot (?slot=…): each ceiling answers the size of its own line.
    async def prime(request: Request) -> Response:
        primed[request.query_params.get("slot", "")] = orjson.loads(await request.body())
        return Response(status_code=204)

    async def ceiling(request: Request) -> Response:
        body = await request.body()
        answer = primed[request.query_params.get("slot", "")]

        def work() -> bytes:
            orjson.loads(body)  # the request's JSON cost
            return orjson.dumps(answer, option=orjson.OPT_SERIALIZE_NUMPY)

        # The JSON work in one worker-thread hop under the app's compute limiter,
        # as the operation endpoints do it: on the event loop it stalled the other
        # connection's I/O, and the ceiling measured 4-7% lower than this.
        out = await anyio.to_thread.run_sync(work, limiter=request.app.state.compute_limiter)
        return Response(out, media_type="application/json")

    # The service floor: the real retime endpoint (the same handler: body read,
    # JSON decode, the motion's validation, params, limits, the thread hop, the
    # report's dict, the JSON answer) with the core's answer computed once and
    # then reused, so what the service costs around the core is known.
    real = OPERATIONS["retime"]

    def core_once() -> Callable[..., Any]:
        memo: dict[str, Any] = {}

        def compute(params: Any, **kwargs: Any) -> Any:
            if "out" not in memo:
                memo["out"] = real.compute(params, **kwargs)
            return memo["out"]

        return compute

    # One floor per clip (the one-cycle clip inline; the stored walk by id).
    for path in ("/_bench/service-floor", "/_bench/service-floor-walk"):
        app.add_api_route(path, _endpoint(replace(real, compute=core_once())), methods=["POST"],
                          include_in_schema=False)
        floor_route = app.router.routes.pop()
        # In front of every route (the static page is mounted at "/" and would shadow them).
        app.router.routes.insert(0, floor_route)
    app.router.routes.insert(0, Route("/_bench/prime", prime, methods=["POST"]))
    app.router.routes.insert(0, Route("/_bench/ceiling", ceiling, methods=["POST"]))
    return app


def _serve(port: int, data_dir: str, workers: int) -> None:
    import uvicorn

    uvicorn.run(_bench_app(data_dir, workers), host="127.0.0.1", port=port, log_level="warning",
                access_log=False)


# -- inputs -------------------------------------------------------------------------------


def one_cycle_clip(n_frames: int = 120, n_joints: int = 32, fps: float = 120.0) -> dict[str, Any]:
    """A 96-channel JSON motion (root: 6 channels; 30 joints × 3 rotations) whose
    every channel repeats once in ``n_frames``: a one-cycle clip."""
    rng = np.random.default_rng(7)
    t = np.arange(n_frames) / n_frames
    channels, rows = [], []
    joints = [{"name": "Hips", "parent": None, "offset": [0.0, 90.0, 0.0],
               "channels": ["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation"],
               "end_site": None}]
    for j in range(1, n_joints - 1):
        joints.append({"name": f"J{j}", "parent": "Hips" if j == 1 else f"J{j - 1}",
                       "offset": [0.0, 5.0, 0.0], "channels": ["Zrotation", "Xrotation", "Yrotation"],
                       "end_site": [0.0, 5.0, 0.0] if j == n_joints - 2 else None})
    for joint in joints:
        for c in joint["channels"]:
            channels.append(f"{joint['name']}.{c}")
            a1, a2 = rng.uniform(2, 30), rng.uniform(0, 8)
            p1, p2 = rng.uniform(0, 2 * np.pi, 2)
            base = 90.0 if c == "Yposition" else 0.0
            rows.append(base + a1 * np.sin(2 * np.pi * t + p1) + a2 * np.sin(4 * np.pi * t + p2))
    assert len(channels) == 96 or n_joints != 32
    return {"fps": fps, "channels": channels, "data": np.round(np.array(rows), 4).tolist(),
            "skeleton": {"joints": joints}}


# -- the load side --------------------------------------------------------------------------


@dataclass
class Figures:
    name: str
    n: int
    seconds: float
    latencies_s: list[float]
    errors: int

    @property
    def throughput(self) -> float:
        return self.n / self.seconds if self.seconds > 0 else float("nan")

    def pct(self, q: float) -> float:
        if not self.latencies_s:
            return float("nan")
        return float(np.percentile(np.array(self.latencies_s) * 1000.0, q))

    def line(self, note: str = "") -> str:
        return (f"{self.name:<62} {self.throughput:8.1f} req/s   p50 {self.pct(50):8.2f} ms   "
                f"p99 {self.pct(99):8.2f} ms   n={self.n}{f' errors={self.errors}' if self.errors else ''}"
                f"{'   ' + note if note else ''}")


def drive(name: str, base_url: str, request: Callable[[httpx.Client], httpx.Response], *, count: int,
          seconds: float, concurrency: int, ok: Callable[[httpx.Response], bool] = lambda r: r.status_code < 300,
          warmup: int = 3) -> Figures:
    """``count`` requests (or until ``seconds`` pass) from ``concurrency`` keep-alive clients."""
    latencies: list[float] = []
    errors = 0
    lock = threading.Lock()
    issued = 0
    deadline = time.perf_counter() + seconds

    def worker() -> None:
        nonlocal errors, issued
        with httpx.Client(base_url=base_url, timeout=60.0) as client:
            for _ in range(warmup):
                request(client)
            while True:
                with lock:
                    if issued >= count or time.perf_counter() > deadline:
                        return
                    issued += 1
                t0 = time.perf_counter()
                response = request(client)
                dt = time.perf_counter() - t0
                with lock:
                    latencies.append(dt)
                    if not ok(response):
                        errors += 1

    start = time.perf_counter()
    with ThreadPoolExecutor(concurrency) as pool:
        for f in [pool.submit(worker) for _ in range(concurrency)]:
            f.result()
    return Figures(name, len(latencies), time.perf_counter() - start - 0.0, latencies, errors)


def _merge(name: str, parts: list[Figures]) -> Figures:
    return Figures(name, sum(p.n for p in parts), sum(p.seconds for p in parts),
                   [x for p in parts for x in p.latencies_s], sum(p.errors for p in parts))


def _wait_up(base_url: str, proc: subprocess.Popen, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"the server exited with {proc.returncode}")
        try:
            if httpx.get(f"{base_url}/readyz", timeout=1.0).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise SystemExit("the server did not come up")


def _local_round_trip(bvh_bytes: bytes, factor: float, repeats: int) -> Figures:
    """Baseline of line 4: parse + retime + format on the local core, no HTTP."""
    import motioncore
    from motioncore.retime import retime as core_retime

    latencies = []
    t_start = time.perf_counter()
    for _ in range(repeats):
        t0 = time.perf_counter()
        motion = motioncore.parse_bvh(bvh_bytes.decode())
        result = core_retime(motion, factor=factor)
        out = result.motion if hasattr(result, "motion") else motion.with_data(result.data)
        motioncore.format_bvh(out)
        latencies.append(time.perf_counter() - t0)
    return Figures("  baseline: same on the local core, no HTTP", repeats, time.perf_counter() - t_start,
                   latencies, 0)


def _encode_figures(answer: Any, repeats: int = 20) -> str:
    # Best of several: this runs beside the server and its job workers, and a
    # mean over 20 calls took in whatever else the cores were doing (4 ms once).
    def best(fn, n: int) -> float:
        times = []
        for _ in range(n):
            t0 = time.perf_counter()
            out = fn()
            times.append(time.perf_counter() - t0)
        best.out = out  # type: ignore[attr-defined]
        return min(times)

    t_orjson = best(lambda: orjson.dumps(answer), repeats)
    fast = best.out  # type: ignore[attr-defined]
    t_json = best(lambda: json.dumps(answer), max(3, repeats // 4))
    return (f"JSON encode of the retime response ({len(fast) / 1e6:.2f} MB), best of several: "
            f"orjson {t_orjson * 1000:.2f} ms, "
            f"stdlib json {t_json * 1000:.2f} ms ({t_json / t_orjson:.1f}× slower)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--data-dir", default="", help=argparse.SUPPRESS)
    parser.add_argument("--workers", type=int, default=2, help="job worker processes of the server")
    parser.add_argument("--quick", action="store_true", help="fewer requests (smoke run)")
    parser.add_argument("--concurrency", type=int, default=os.cpu_count() or 2,
                        help="client connections for lines 2 and 3 (default: one per core)")
    parser.add_argument("--seconds", type=float, default=15.0, help="time bound of each line, s")
    parser.add_argument("--only", choices=["small", "walk", "big", "load"], action="append",
                        help="run only these lines (repeatable; /healthz idle always runs)")
    parser.add_argument("--code", type=Path, default=None,
                        help="another checkout: its server's walk lines beside ours, in the same rounds")
    args = parser.parse_args(argv)
    if args.serve:
        _serve(args.port, args.data_dir, args.workers)
        return 0

    scale = 0.2 if args.quick else 1.0
    seconds = args.seconds * (0.5 if args.quick else 1.0)
    n_health, n_small, n_big, n_loaded = (int(k * scale) for k in (2000, 400, 40, 400))
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    with tempfile.TemporaryDirectory(prefix="cadence-bench-") as data_dir:
        proc = _start_server(ROOT, port, data_dir, args.workers)
        other = None
        try:
            _wait_up(base, proc)
            if args.code is not None:
                other_port = free_port()
                other = _start_server(args.code.resolve(), other_port, os.path.join(data_dir, "code"), args.workers)
                _wait_up(f"http://127.0.0.1:{other_port}", other)
                args.other = (f"http://127.0.0.1:{other_port}", other.pid)
            return _run(base, n_health, n_small, n_big, n_loaded, seconds, args, server_pid=proc.pid)
        finally:
            if other is not None:
                terminate(other, timeout_s=30)
            terminate(proc, timeout_s=30)


def _start_server(tree: Path, port: int, data_dir: str, workers: int) -> subprocess.Popen:
    """The bench server of checkout ``tree`` (its own bench/service.py and code)."""
    os.makedirs(data_dir, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": f"{tree}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen([sys.executable, str(tree / "bench" / "service.py"), "--serve", "--port", str(port),
                             "--data-dir", data_dir, "--workers", str(workers)], env=env, cwd=str(tree))


def _run(base: str, n_health: int, n_small: int, n_big: int, n_loaded: int, seconds: float,
         args: argparse.Namespace, *, server_pid: int | None = None) -> int:
    print(f"cadence service benchmark: uvicorn on {base} (1 process + {args.workers} job workers), "
          f"os.cpu_count()={os.cpu_count()}, client concurrency {args.concurrency}")
    clip = one_cycle_clip()
    small_body = orjson.dumps({"motion": clip, "duration_s": 3.7})
    # identity: a game server on loopback would not ask for gzip (httpx does by default;
    # the server gzips answers >= 4 kB at level 1). One line below measures it with gzip.
    headers = {"Content-Type": "application/json", "Accept": "application/json", "Accept-Encoding": "identity"}
    with httpx.Client(base_url=base, timeout=60.0) as c:
        first = c.post("/v1/retime", content=small_body, headers=headers)
        if first.status_code != 200:
            print(f"POST /v1/retime failed: {first.status_code} {first.text[:300]}")
            return 1
        answer = first.json()
        c.post("/_bench/prime", params={"slot": "one-cycle"}, content=first.content)
        floor = c.post("/_bench/service-floor", content=small_body, headers=headers)
        if floor.content != first.content:
            print(f"the service floor's answer differs from POST /v1/retime's ({floor.status_code})")
            return 1
        n_out = len(answer["motion"]["data"][0])
    print(f"one-cycle clip: {len(clip['channels'])} channels × {len(clip['data'][0])} frames → {n_out} frames; "
          f"request {len(small_body) / 1e6:.2f} MB, response {len(first.content) / 1e6:.2f} MB")
    print()

    health = drive("GET /healthz", base, lambda c: c.get("/healthz"), count=n_health, seconds=seconds,
                   concurrency=1)
    print(health.line())
    only = set(args.only or ["small", "walk", "big", "load"])
    if "small" in only:
        _small_lines(base, small_body, headers, answer, n_small, seconds, args, server_pid)
    if "walk" in only:
        _walk_lines(base, headers, n_small, seconds, args, server_pid)
    if "big" in only:
        _big_lines(base, n_big, seconds)
    if "load" in only:
        loaded = _healthz_under_load(base, clip, n_loaded, seconds, args.workers)
        print(loaded.line(f"goal p99 < 50 ms {'OK' if loaded.pct(99) < 50 else 'MISSED'}"))
        print(health.line("(line 1)").replace("GET /healthz", "  baseline: GET /healthz idle", 1))
        print(_healthz_beside_hogs(base, n_loaded, seconds, args.workers).line(
            "(what any CPU load at the workers' priority costs)"))
    return 0


def _cpu_s(pid: int | None) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (Linux /proc), or None."""
    if pid is None:
        return None
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _interleaved(base: str, lines: dict[str, Any], n: int,
                 seconds: float, args: argparse.Namespace, server_pid: int | None,
                 rounds: int = 4) -> tuple[dict[str, Figures], dict[str, float | None], dict[str, list[float]]]:
    """Each of ``lines`` driven for ``n`` requests (or ``seconds``) in alternating
    rounds, the server process's own CPU per request of each (ms, or None
    without /proc), and each line's throughput in each round (req/s).
    Interleaved: the machine's load drifts (other processes come and go), and
    alternating the lines exposes all of them to the same drift. The job
    workers are other processes, idle here; the client shares the cores."""
    per_round = max(1, n // rounds)
    parts: dict[str, list[Figures]] = {key: [] for key in lines}
    cpu_s: dict[str, float | None] = {key: 0.0 for key in lines}
    # A line may name its own server: (base URL, pid, request) (--code's lines).
    served = {key: value if isinstance(value, tuple) else (base, server_pid, value) for key, value in lines.items()}
    for _ in range(rounds):
        for key, (url, pid, request) in served.items():
            before = _cpu_s(pid)
            parts[key].append(drive(key, url, request, count=per_round, seconds=seconds / rounds,
                                    concurrency=args.concurrency))
            after = _cpu_s(pid)
            if before is None or after is None or cpu_s[key] is None:
                cpu_s[key] = None
            else:
                cpu_s[key] += after - before  # type: ignore[operator]
    merged = {key: _merge(key, figs) for key, figs in parts.items()}
    # Warm-up requests are counted in the CPU but not in n: a few percent high.
    per_ms = {key: None if cpu_s[key] is None or not merged[key].n else
              cpu_s[key] / (merged[key].n + 3 * args.concurrency * rounds) * 1000.0  # type: ignore[operator]
              for key in lines}
    return merged, per_ms, {key: [f.throughput for f in figs] for key, figs in parts.items()}


def _round_ratios(rates: dict[str, list[float]], line: str, ceiling: str) -> str:
    """``line``'s throughput over ``ceiling``'s in each round (the drift between rounds)."""
    return " ".join(f"{a / b:.0%}" for a, b in zip(rates[line], rates[ceiling]))


def _named(fig: Figures, name: str) -> Figures:
    return replace(fig, name=name)


def _small_lines(base: str, small_body: bytes, headers: dict[str, str], answer: Any, n_small: int,
                 seconds: float, args: argparse.Namespace, server_pid: int | None = None) -> None:
    def post(path: str) -> Callable[[httpx.Client], httpx.Response]:
        return lambda c: c.post(path, content=small_body, headers=headers)

    figs, per, _ = _interleaved(base, {"ceiling": post("/_bench/ceiling?slot=one-cycle"),
                                    "floor": post("/_bench/service-floor"), "retime": post("/v1/retime")},
                             n_small, seconds, args, server_pid)
    ceiling = _named(figs["ceiling"], "ceiling: POST /_bench/ceiling (same sizes)")
    floor = _named(figs["floor"], "service floor: the retime handler, core precomputed")
    path = answer["report"]["path"]
    small = _named(figs["retime"], f"POST /v1/retime one-cycle 120×96 → 3.7 s (JSON; path {path})")
    ratio = small.throughput / ceiling.throughput
    print(f"one-cycle clip, the same inline motion every request: path {path!r} (the one-cycle shortcut "
          "whole cycles laid end to end, not the real path); its plan is cached after the first request")
    print(ceiling.line())
    print(floor.line(f"{floor.throughput / ceiling.throughput:.0%} of the ceiling (a zero-cost core)"))
    print(small.line(f"{ratio:.0%} of the ceiling (goal ≥ 50%) {'OK' if ratio >= 0.5 else 'MISSED'}"))
    if all(per[k] is not None for k in per):
        print(f"  server CPU per request (/proc, ±1 clock tick per round): ceiling {per['ceiling']:.2f} ms, "
              f"service floor {per['floor']:.2f} ms, retime {per['retime']:.2f} ms "
              f"({per['retime'] / per['ceiling']:.2f}× the ceiling; the core's share "
              f"{per['retime'] - per['floor']:.2f} ms)")
    print("  " + _encode_figures(answer))
    print("  " + _local_work_figures(small_body))


WALK_BVH = "cmu_12_01_walk.bvh"
WALK_FRAMES_OUT = 600  # 5.0 s at 120 fps from 524 frames (4.4 s): the size of every walk ceiling


def _walk_lines(base: str, headers: dict[str, str], n: int, seconds: float, args: argparse.Namespace,
                server_pid: int | None) -> None:
    """The small retime on a real multi-cycle walk (cmu_12_01_walk: 524 frames,
    96 channels, 120 fps, 3.4 strides), on the real path, in two modes, each
    beside a ceiling of its own request and answer sizes:

    - cold: a new inline motion every request (one value of it changed, so its
      content key is new and the whole analysis runs), → 600 frames;
    - warm: one stored motion (uploaded with ?analyse=true), a different
      duration every request (600, 601, 599, 602, … frames: no answer repeats,
      their mean size is the ceiling's), by ``motion_id``.

    And warm again with gzip (httpx's default Accept-Encoding), for comparison."""
    import motioncore

    walk_path = CORPUS / WALK_BVH
    if not walk_path.is_file():
        print(f"walk lines: skipped ({walk_path} not found)")
        return
    walk = motioncore.parse_bvh(walk_path.read_text())
    walk_json = motioncore.motion_to_json(walk)
    fps = walk.fps
    duration_s = WALK_FRAMES_OUT / fps
    # The cold bodies: the walk's JSON split around one value (a sentinel), so
    # each request puts a different number there without re-encoding 0.9 MB.
    row, col = 10, walk.n_frames // 2
    value = float(walk.data[row, col])
    sentinel = 987654.0625
    walk_json["data"] = [list(r) for r in walk_json["data"]]
    walk_json["data"][row][col] = sentinel
    template = orjson.dumps({"motion": walk_json, "duration_s": duration_s})
    head, tail = template.split(orjson.dumps(sentinel), 1)
    assert orjson.dumps(sentinel) not in tail
    walk_json["data"][row][col] = value
    counter = itertools.count(1)

    def cold_body() -> bytes:
        return head + repr(value + next(counter) * 1e-9).encode() + tail

    with httpx.Client(base_url=base, timeout=60.0) as c:
        stored = c.post("/v1/motions", params={"analyse": "true", "name": WALK_BVH},
                        content=orjson.dumps(walk_json), headers=headers)
        if stored.status_code >= 300:
            print(f"POST /v1/motions?analyse=true failed: {stored.status_code} {stored.text[:300]}")
            return
        motion_id, analysis = stored.json()["id"], stored.json()["analysis"]
        warm_body = orjson.dumps({"motion_id": motion_id, "duration_s": duration_s})
        warm_first = c.post("/v1/retime", content=warm_body, headers=headers)
        cold_first = c.post("/v1/retime", content=cold_body(), headers=headers)
        for r in (warm_first, cold_first):
            if r.status_code != 200:
                print(f"POST /v1/retime (walk) failed: {r.status_code} {r.text[:300]}")
                return
        c.post("/_bench/prime", params={"slot": "walk-warm"}, content=warm_first.content)
        c.post("/_bench/prime", params={"slot": "walk-cold"}, content=cold_first.content)
        report = warm_first.json()["report"]
    cycles = report["cycle"]["cycles_in"]
    cold_mb = len(cold_first.request.content) / 1e6
    print()
    print(f"walk ({WALK_BVH}): {walk.n_channels} channels × {walk.n_frames} frames at {fps:.0f} fps, "
          f"{cycles:.2f} cycles, path {report['path']!r} (method {report['method']}); "
          f"→ {WALK_FRAMES_OUT} frames; cold request {len(cold_first.request.content) / 1e6:.2f} MB, "
          f"answer {len(warm_first.content) / 1e6:.2f} MB; plan {analysis['plan_bytes'] / 1e6:.2f} MB "
          f"(kept: {analysis['kept']})")

    requests_made = itertools.count(1)  # next() on a count is atomic; a generator's is not

    def next_offset() -> int:
        # 0, -1, +1, -2, +2, …: every length new (for 800 requests), their mean the ceiling's size.
        k = next(requests_made)
        step = (k // 2) % 400
        return step if k % 2 else -step

    def warm_request(gzip: bool, stored_id: str | None = None) -> Callable[[httpx.Client], httpx.Response]:
        h = {k: v for k, v in headers.items() if not (gzip and k == "Accept-Encoding")}
        sid = motion_id if stored_id is None else stored_id

        def request(c: httpx.Client) -> httpx.Response:
            frames = WALK_FRAMES_OUT + next_offset()
            return c.post("/v1/retime", content=orjson.dumps({"motion_id": sid, "duration_s": frames / fps}),
                          headers=h)
        return request

    lines = {
        "ceiling-cold": lambda c: c.post("/_bench/ceiling?slot=walk-cold", content=cold_body(), headers=headers),
        "cold": lambda c: c.post("/v1/retime", content=cold_body(), headers=headers),
        "ceiling-warm": lambda c: c.post("/_bench/ceiling?slot=walk-warm", content=warm_body, headers=headers),
        "floor-warm": lambda c: c.post("/_bench/service-floor-walk", content=warm_body, headers=headers),
        "warm": warm_request(gzip=False),
        "warm-gzip": warm_request(gzip=True),
    }
    other = getattr(args, "other", None)  # --code: (its base URL, its pid)
    if other is not None:
        with httpx.Client(base_url=other[0], timeout=60.0) as c:
            theirs = c.post("/v1/motions", params={"analyse": "true", "name": WALK_BVH},
                            content=orjson.dumps(walk_json), headers=headers)
            theirs.raise_for_status()
            first = c.post("/v1/retime", content=warm_body.replace(motion_id.encode(), theirs.json()["id"].encode()),
                           headers=headers)
            if first.content != warm_first.content:
                print("  --code: its warm answer differs from ours (the lines below time other work)")
        lines["cold-code"] = (other[0], other[1],
                              lambda c: c.post("/v1/retime", content=cold_body(), headers=headers))
        lines["warm-code"] = (other[0], other[1], warm_request(gzip=False, stored_id=theirs.json()["id"]))
    figs, per, rates = _interleaved(base, lines, n, seconds, args, server_pid)
    labels = {
        "ceiling-cold": f"  ceiling, cold sizes ({cold_mb:.2f} MB in, same-size answer)",
        "cold": "POST /v1/retime walk cold (a new motion each request)",
        "ceiling-warm": "  ceiling, warm sizes (motion_id in, same-size answer)",
        "floor-warm": "  service floor, warm (stored walk by id, core precomputed)",
        "warm": "POST /v1/retime walk warm (stored, ?analyse=true)",
        "warm-gzip": "  the warm line with gzip (httpx's default; level 1)",
        "cold-code": f"  --code {args.code}: walk cold, its server",
        "warm-code": f"  --code {args.code}: walk warm, its server",
    }
    figs = {k: _named(f, labels[k]) for k, f in figs.items()}
    cold_ratio = figs["cold"].throughput / figs["ceiling-cold"].throughput
    warm_ratio = figs["warm"].throughput / figs["ceiling-warm"].throughput
    print(figs["ceiling-cold"].line())
    print(figs["cold"].line(f"{cold_ratio:.0%} of its ceiling (goal ≥ 25%) {'OK' if cold_ratio >= 0.25 else 'MISSED'}"
                            f"; by round {_round_ratios(rates, 'cold', 'ceiling-cold')}"))
    print(figs["ceiling-warm"].line())
    print(figs["floor-warm"].line(f"{figs['floor-warm'].throughput / figs['ceiling-warm'].throughput:.0%} "
                                  "of its ceiling (a zero-cost core)"))
    print(figs["warm"].line(f"{warm_ratio:.0%} of its ceiling (goal ≥ 50%) {'OK' if warm_ratio >= 0.5 else 'MISSED'}"
                            f"; by round {_round_ratios(rates, 'warm', 'ceiling-warm')}"))
    print(figs["warm-gzip"].line(f"{figs['warm-gzip'].throughput / figs['ceiling-warm'].throughput:.0%} "
                                 "of the identity ceiling"))
    for key, ceiling in (("cold-code", "ceiling-cold"), ("warm-code", "ceiling-warm")):
        if key in figs:
            ratio = figs[key].throughput / figs[ceiling].throughput
            print(figs[key].line(f"{ratio:.0%} of our ceiling; by round {_round_ratios(rates, key, ceiling)}"))
    if all(v is not None for v in per.values()):
        print("  server CPU per request (/proc): " + ", ".join(f"{k} {v:.2f} ms" for k, v in per.items())
              + f"; the core's share warm {per['warm'] - per['floor-warm']:.2f} ms")  # type: ignore[operator]
        for key in ("cold", "warm"):
            if f"{key}-code" in per:
                print(f"  {key}: server CPU per request ours / --code's {per[key] / per[key + '-code']:.3f}")  # type: ignore[operator]
    print("  " + _walk_work_figures(walk, duration_s))


def _median_ms(fn: Callable[[], Any], repeats: int) -> float:
    """The median of ``repeats`` calls of ``fn`` in ms of this thread's CPU time
    (as the server's figures are CPU time: on a shared machine the wall clock
    also counts other processes' time slices), after one warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.thread_time()
        fn()
        times.append(time.thread_time() - t0)
    return statistics.median(times) * 1000.0


def _walk_work_figures(walk: Any, duration_s: float, repeats: int = 20) -> str:
    """The walk's core work in this process, no HTTP (medians): the analysis a
    cold request pays, and a warm request's retime with the plan (and of it,
    the quality report's output side; its input side is in the plan)."""
    from motioncore.retime import _measure_input, prepare_retime
    from motioncore.retime import retime as core_retime

    def median_ms(fn: Callable[[], Any]) -> float:
        return _median_ms(fn, repeats)

    plan = prepare_retime(walk)
    full = median_ms(lambda: core_retime(walk, duration_s=duration_s))
    prepare = median_ms(lambda: prepare_retime(walk))
    report_input = median_ms(lambda: _measure_input(plan.signals.x))
    warm = median_ms(lambda: core_retime(walk, duration_s=duration_s, plan=plan))
    unmeasured = median_ms(lambda: core_retime(walk, duration_s=duration_s, plan=plan, measure=False))
    return (f"its core work here, no HTTP (medians): retime without a plan {full:.2f} ms; prepare_retime "
            f"{prepare:.2f} ms (of which the report's input side {report_input:.2f} ms); retime with the plan "
            f"{warm:.2f} ms (of which the report's output side {warm - unmeasured:.2f} ms)")


def _local_work_figures(small_body: bytes, repeats: int = 60) -> str:
    """Line 3's work in this process, no HTTP: where a request's server CPU goes.
    The same calls the endpoint makes (orjson decode + motion_from_json, the
    core retime with its report, the JSON answer), each the median of ``repeats``."""
    from motioncore import motion_from_json
    from motioncore.retime import retime as core_retime
    from service.negotiation import encode_json
    from service.operations import OperationResult

    def median_ms(fn: Callable[[], Any]) -> float:
        return _median_ms(fn, repeats)

    obj = orjson.loads(small_body)
    motion = motion_from_json(obj["motion"])
    result = core_retime(motion, duration_s=obj["duration_s"])
    out = OperationResult({"report": result.report.to_dict()}, result.motion)
    parse = median_ms(lambda: motion_from_json(orjson.loads(small_body)["motion"]))
    core = median_ms(lambda: core_retime(motion, duration_s=obj["duration_s"]))
    report = core - median_ms(lambda: core_retime(motion, duration_s=obj["duration_s"], measure=False))
    encode = median_ms(lambda: encode_json(out.to_json(numpy=True)))
    return (f"its work here, no HTTP (medians): decode + motion {parse:.2f} ms, core retime {core:.2f} ms "
            f"(of which the quality report {report:.2f} ms), JSON answer {encode:.2f} ms; "
            f"sum {parse + core + encode:.2f} ms")


def _big_lines(base: str, n_big: int, seconds: float) -> None:
    big_path = CORPUS / BIG_BVH
    if big_path.is_file():
        big = big_path.read_bytes()
        factor = 1.5

        def round_trip(c: httpx.Client) -> httpx.Response:
            return c.post("/v1/retime", files={"file": (BIG_BVH, big, "application/x-bvh")},
                          data={"factor": str(factor)}, headers={"Accept": "application/x-bvh"})

        trip = drive(f"2 MB BVH round trip ({len(big) / 1e6:.2f} MB, ×{factor}, BVH out)", base, round_trip,
                     count=n_big, seconds=seconds, concurrency=1, warmup=1,
                     ok=lambda r: r.status_code == 200 and r.headers["content-type"].startswith("application/x-bvh"))
        p50 = trip.pct(50)
        print(trip.line(f"goal p50 ≤ 250 ms {'OK' if p50 <= 250 else 'MISSED'}"))
        print(_local_round_trip(big, factor, max(3, n_big // 4)).line())
    else:
        print(f"2 MB BVH round trip: skipped ({big_path} not found)")


def _probe_healthz(base: str, count: int, seconds: float) -> tuple[list[float], int, float]:
    samples: list[float] = []
    errors = 0
    t_start = time.perf_counter()
    with httpx.Client(base_url=base, timeout=10.0) as c:
        while len(samples) < count and time.perf_counter() - t_start < seconds:
            t0 = time.perf_counter()
            r = c.get("/healthz")
            samples.append(time.perf_counter() - t0)
            errors += r.status_code != 200
            time.sleep(0.01)  # an open-ish loop: a prober, not a flood
    return samples, errors, time.perf_counter() - t_start


def _healthz_beside_hogs(base: str, count: int, seconds: float, workers: int) -> Figures:
    """Baseline of line 5: /healthz while ``workers`` plain CPU hogs run at the
    job workers' priority (nice +10) — no job system involved. On a shared
    machine this shows how much of line 5 is the scheduler, not Cadence."""
    hogs = [subprocess.Popen(["nice", "-n", "10", sys.executable, "-c", "while True: pass"])
            for _ in range(workers)]
    try:
        time.sleep(0.5)
        samples, errors, elapsed = _probe_healthz(base, count, seconds)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    return Figures(f"  baseline: GET /healthz beside {workers} CPU hogs (nice 10)", len(samples), elapsed,
                   samples, errors)


def _healthz_under_load(base: str, clip: dict[str, Any], count: int, seconds: float, workers: int) -> Figures:
    """/healthz latency while retime jobs keep every worker busy (the queue is kept topped up)."""
    long_clip = dict(clip)
    data = np.array(clip["data"])
    long_clip["data"] = np.tile(data, (1, 10)).tolist()  # 1200 frames, 10 cycles
    with httpx.Client(base_url=base, timeout=60.0) as c:
        # Stored once; jobs name it by id, so submitting stays cheap for the API
        # process and what is measured is the workers' CPU load, not big uploads.
        stored = c.post("/v1/motions", content=orjson.dumps(long_clip), headers={"Content-Type": "application/json"})
        stored.raise_for_status()
    # Each job: a batch of 100 retimes of it (the results are one stored motion,
    # content-addressed, so the store does not grow): seconds of CPU per job.
    body = orjson.dumps({"operation": "batch", "params": {
        "operation": "retime", "motion_ids": [stored.json()["id"]] * 100, "params": {"factor": 2.0}}})
    stop = threading.Event()
    running_samples: list[int] = []
    submitted = [0]

    def feeder() -> None:
        # The queue is filled before the measurement and topped up only when it
        # runs low, so submissions (cheap, but work for the API process) are rare.
        with httpx.Client(base_url=base, timeout=60.0) as c:
            while not stop.is_set():
                queued = c.get("/v1/jobs", params={"status": "queued", "limit": 1}).json()["total"]
                running = c.get("/v1/jobs", params={"status": "running", "limit": 1}).json()["total"]
                running_samples.append(running)
                if queued < workers:
                    for _ in range(4 * workers):
                        c.post("/v1/jobs", content=body, headers={"Content-Type": "application/json"})
                        submitted[0] += 1
                stop.wait(0.25)

    thread = threading.Thread(target=feeder, daemon=True)
    thread.start()
    # Let the workers pick jobs up before measuring.
    deadline = time.monotonic() + 20
    while (not running_samples or running_samples[-1] < workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    first_sample = len(running_samples)
    first_submitted = submitted[0]
    samples, errors, elapsed = _probe_healthz(base, count, seconds)
    stop.set()
    thread.join(10)
    with httpx.Client(base_url=base, timeout=10.0) as c:  # drain: cancel what is left
        for status in ("queued", "running"):
            for job in c.get("/v1/jobs", params={"status": status, "limit": 500}).json()["items"]:
                c.delete(f"/v1/jobs/{job['id']}")
    during = running_samples[first_sample:]
    busy = statistics.mean(during) if during else float("nan")
    return Figures(f"GET /healthz under job load ({busy:.1f} of {workers} workers busy, "
                   f"{submitted[0] - first_submitted} submits)", len(samples), elapsed, samples, errors)


if __name__ == "__main__":
    sys.exit(main())
