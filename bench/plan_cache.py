"""What the analysis cache's true accounting costs a warm request, and what
skipping ``Motion``'s re-validation inside a retime could gain (issue 14), on
the CMU walk (cmu_12_01_walk: 524 frames x 96 channels; its T-pose frame 0
sends it down the clip-ends path), in one process, A and B interleaved:

1. the core, thread CPU per call: a warm retime (its plan, a new length each
   call); the re-measure of its plan (``plan_nbytes``, what the cache now does
   when a request ends); and the same warm retime with ``Motion``'s
   finite-value check patched out (an upper bound of what a private,
   unchecked constructor for internal callers could save);
2. the service, process CPU per request (TestClient, the stored walk by id,
   ``?analyse=true``, a new duration each request): the cache as it is,
   against its re-measure patched out.

    .venv/bin/python bench/plan_cache.py [--rounds 5] [--calls 20]
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import sys
import time
from pathlib import Path
from typing import Callable

# Run as a script, bench/ leads sys.path, and bench/service.py is not the service.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from motioncore import format_bvh, read_bvh  # noqa: E402
from motioncore.retime import prepare_retime, retime  # noqa: E402
from service.analysis_cache import AnalysisCache, plan_nbytes  # noqa: E402

motion_module = importlib.import_module("motioncore.motion")
CORPUS = Path(__file__).resolve().parents[1].parent / "shared" / "corpus"
WALK = CORPUS / "cmu_12_01_walk.bvh"


def _cpu_per_call(fn: Callable[[int], object], calls: int, clock: Callable[[], float]) -> float:
    start = clock()
    for i in range(calls):
        fn(i)
    return (clock() - start) / calls * 1e3


def _durations(walk, calls: int) -> list[float]:
    # A different output length every call (no answer repeats), around x1.15.
    return [walk.duration_s * (1.1 + 0.1 * i / calls) for i in range(calls)]


def core_lines(walk, rounds: int, calls: int) -> None:
    plan = prepare_retime(walk)
    durations = _durations(walk, calls)
    real_check = motion_module.check_finite_frames
    counted = []

    def counting(*args, **kwargs):
        counted.append((args, kwargs))
        return real_check(*args, **kwargs)

    motion_module.check_finite_frames = counting
    retime(walk, duration_s=durations[0], plan=plan)
    motion_module.check_finite_frames = real_check
    checks_per_retime = len(counted)
    # The checked arrays' sizes, timed alone (an A/B of 0.4 ms in 15 is noise on a loaded machine).
    checked = [(args[0], kwargs) for args, kwargs in counted]

    def warm(i: int) -> object:
        return retime(walk, duration_s=durations[i], plan=plan)

    def unchecked(i: int) -> object:
        motion_module.check_finite_frames = lambda *a, **k: None
        try:
            return warm(i)
        finally:
            motion_module.check_finite_frames = real_check

    def checks(i: int) -> None:
        for data, kwargs in checked:
            real_check(data, **kwargs)

    rows: dict[str, list[float]] = {"warm": [], "remeasure": [], "unchecked": [], "checks": []}
    warm(0)
    for _ in range(rounds):
        rows["warm"].append(_cpu_per_call(warm, calls, time.thread_time))
        rows["remeasure"].append(_cpu_per_call(lambda i: plan_nbytes(plan), calls, time.thread_time))
        rows["unchecked"].append(_cpu_per_call(unchecked, calls, time.thread_time))
        rows["checks"].append(_cpu_per_call(checks, calls, time.thread_time))
    w, r, u, c = (statistics.median(rows[k]) for k in ("warm", "remeasure", "unchecked", "checks"))
    print(f"core, thread CPU per call, median of {rounds} rounds x {calls} calls "
          f"({walk.n_frames} frames x {walk.n_channels} channels, plan {plan_nbytes(plan)} bytes"
          f"{', clip-ends path' if plan.ends is not None else ''}):")
    print(f"  warm retime with its plan          {w:8.3f} ms")
    print(f"  re-measure of the plan (plan_nbytes) {r:6.3f} ms  = {100 * r / w:.1f}% of a warm retime")
    print(f"  warm retime, Motion check patched out {u:5.3f} ms  = {100 * (u - w) / w:+.1f}% "
          f"({checks_per_retime} finite checks per warm retime)")
    print(f"  those {checks_per_retime} checks timed alone       {c:6.3f} ms  = {100 * c / w:.1f}% of a warm retime "
          f"(min over rounds: {min(rows['checks']):.3f} of {min(rows['warm']):.3f} ms)")


def service_lines(walk, rounds: int, calls: int) -> None:
    from fastapi.testclient import TestClient

    from service.app import create_app
    from service.settings import Settings

    durations = _durations(walk, calls)
    headers = {"Accept-Encoding": "identity", "Accept": "application/json"}
    real = AnalysisCache.remeasure
    rows: dict[str, list[float]] = {"as is": [], "no re-measure": []}
    with TestClient(create_app(Settings())) as client:
        r = client.post("/v1/motions?analyse=true", content=format_bvh(walk).encode(),
                        headers={"Content-Type": "application/x-bvh"})
        motion_id = r.json()["id"]

        def request(i: int) -> None:
            got = client.post("/v1/retime", json={"motion_id": motion_id, "duration_s": durations[i]},
                              headers=headers)
            assert got.status_code == 200, got.text[:200]

        request(0)
        for _ in range(rounds):
            rows["as is"].append(_cpu_per_call(request, calls, time.process_time))
            AnalysisCache.remeasure = lambda self, used: None  # type: ignore[method-assign]
            try:
                rows["no re-measure"].append(_cpu_per_call(request, calls, time.process_time))
            finally:
                AnalysisCache.remeasure = real  # type: ignore[method-assign]
        stats = client.app.state.analysis_cache.stats()
    a, b = statistics.median(rows["as is"]), statistics.median(rows["no re-measure"])
    print(f"service, process CPU per warm request by id, median of {rounds} rounds x {calls} requests:")
    print(f"  cache as is (re-measured)  {a:8.3f} ms")
    print(f"  re-measure patched out     {b:8.3f} ms   as is: {100 * (a - b) / b:+.1f}%")
    print(f"  cache: {stats.plans} plan(s), {stats.nbytes} bytes, {stats.hits} hits, {stats.regrown} regrown")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--calls", type=int, default=20)
    parser.add_argument("--only", choices=["core", "service"])
    args = parser.parse_args()
    if not WALK.is_file():
        raise SystemExit(f"{WALK} not found")
    walk = read_bvh(WALK)
    if args.only != "service":
        core_lines(walk, args.rounds, args.calls)
    if args.only != "core":
        service_lines(walk, args.rounds, args.calls)


if __name__ == "__main__":
    main()
