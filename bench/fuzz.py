"""The longer fuzz runs and the hostile-upload probe of issue 15, beside their baselines.

Run:  .venv/bin/python bench/fuzz.py [--healthz] [--gil] [--bvh N] [--schemathesis N] [--seed S]
      (no option: all four with their defaults)

- ``--healthz``: a real ``uvicorn --factory service.app:create_app`` process;
  ``/healthz`` latency (p50/p99/max) first idle (the baseline, same run), then
  while 4 clients upload the issue's hostile 30 KB file (a digit run ending
  in a letter) in a loop, and the uploads' answer time. Goal: p99 < 50 ms,
  each upload answered in < 0.5 s. ``--kind`` picks other hostile bodies
  (``digits8M``: an 8 MB digit run; ``lines8M``: 8 MB of valid rows then a bad
  token).
- ``--gil``: the longest stall of a thread that wakes every millisecond while
  another thread parses each hostile body (and a valid 8 MB file) with
  ``parse_bvh``, beside the stall while ``np.loadtxt`` reads the same MOTION
  block in one call (the baseline: one C call holding the GIL throughout).
- ``--bvh N``: N mutated BVH texts (``tests/motioncore/test_bvh_fuzz.py``'s
  mutations, including long digit runs, huge and tiny values, extreme frame
  times) with a random seed: each a BVHParseError or a valid Motion in range.
- ``--schemathesis N``: ``tests/service/test_schemathesis.py`` (every check)
  with N examples per operation and a random seed, instead of CI's 12 fixed.
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

HEAD = ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
        " End Site\n {\n OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n")
BODIES = {
    "digits30k": lambda: (HEAD + "0 0 " + "9" * 30000 + "x\n").encode(),
    "digits8M": lambda: (HEAD + "0 0 " + "9" * 8_000_000 + "x\n").encode(),
    "lines8M": lambda: (HEAD + "0.123456 1.234567 2.345678\n" * 300_000 + "0 0 x\n").encode(),
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _quantiles(latencies: list[float]) -> str:
    ordered = sorted(latencies)
    at = lambda q: ordered[min(len(ordered) - 1, int(q * (len(ordered) - 1)))] * 1e3  # noqa: E731
    return f"n={len(ordered)} p50 {at(0.5):.1f} ms, p99 {at(0.99):.1f} ms, max {ordered[-1] * 1e3:.1f} ms"


def _poll_healthz(base: str, seconds: float) -> list[float]:
    latencies = []
    with httpx.Client(timeout=30) as c:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            start = time.perf_counter()
            assert c.get(f"{base}/healthz").status_code == 200
            latencies.append(time.perf_counter() - start)
            time.sleep(0.005)
    return latencies


def healthz_probe(kind: str, seconds: float, n_clients: int) -> None:
    body = BODIES[kind]()
    port = _free_port()
    with tempfile.TemporaryDirectory() as data_dir:
        env = {**os.environ, "CADENCE_DATA_DIR": data_dir, "CADENCE_WORKERS": "0"}
        server = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
             "--port", str(port), "--log-level", "warning"], cwd=ROOT, env=env)
        base = f"http://127.0.0.1:{port}"
        try:
            for _ in range(300):
                try:
                    if httpx.get(f"{base}/healthz", timeout=1).status_code == 200:
                        break
                except httpx.TransportError:
                    time.sleep(0.1)
            idle = _poll_healthz(base, min(seconds, 3.0))
            stop = threading.Event()
            answers: list[tuple[int, float, int]] = []

            def upload() -> None:
                with httpx.Client(timeout=120) as c:
                    while not stop.is_set():
                        start = time.perf_counter()
                        r = c.post(f"{base}/v1/motions", files={"file": ("r.bvh", body)})
                        answers.append((r.status_code, time.perf_counter() - start, len(r.content)))

            threads = [threading.Thread(target=upload) for _ in range(n_clients)]
            for t in threads:
                t.start()
            time.sleep(0.2)
            busy = _poll_healthz(base, seconds)
            stop.set()
            for t in threads:
                t.join()
        finally:
            server.terminate()
            server.wait(30)
    times = [t for _, t, _ in answers]
    print(f"== /healthz with {n_clients} clients uploading {kind} ({len(body) / 1e3:.0f} kB) for {seconds:g} s")
    print(f"  baseline  idle server:      {_quantiles(idle)}")
    print(f"  ours      during uploads:   {_quantiles(busy)}   (goal p99 < 50 ms)")
    print(f"  uploads   {len(answers)} answered, statuses {sorted({s for s, _, _ in answers})}, "
          f"answer median {statistics.median(times) * 1e3:.1f} ms, max {max(times) * 1e3:.1f} ms "
          f"(goal < 500 ms), body {answers[0][2]} bytes")


def _stall_ms(work) -> tuple[float, float]:
    """(work's seconds, the longest gap of a 1 ms sleeper thread meanwhile, ms)."""
    done = threading.Event()
    gaps: list[float] = []

    def sleeper() -> None:
        while not done.is_set():
            start = time.perf_counter()
            time.sleep(0.001)
            gaps.append(time.perf_counter() - start)

    thread = threading.Thread(target=sleeper)
    thread.start()
    time.sleep(0.02)
    start = time.perf_counter()
    work()
    took = time.perf_counter() - start
    done.set()
    thread.join()
    return took, max(gaps) * 1e3


def gil_probe() -> None:
    import io

    import numpy as np

    from motioncore import BVHParseError, parse_bvh

    bodies = {**{k: f() for k, f in BODIES.items()},
              "valid8M": (HEAD + "0.123456 1.234567 2.345678\n" * 300_000).encode()}
    print("== GIL: longest stall of a 1 ms sleeper thread while another thread parses")
    for name, body in bodies.items():
        def ours() -> None:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # the bodies' Frames: 1 disagrees with their rows
                    parse_bvh(body)
            except BVHParseError:
                pass

        block = body[body.index(b"Frame Time:"):].split(b"\n", 1)[1]

        def floor() -> None:
            try:
                np.loadtxt(io.BytesIO(block), comments=None, ndmin=2)
            except ValueError:
                pass

        took, stall = _stall_ms(ours)
        took_base, stall_base = _stall_ms(floor)
        print(f"  {name:10s} parse_bvh {took * 1e3:7.1f} ms, stall {stall:5.1f} ms   |   baseline np.loadtxt "
              f"(one call) {took_base * 1e3:7.1f} ms, stall {stall_base:6.1f} ms")


def bvh_fuzz(n_cases: int, seed: int) -> None:
    from tests.motioncore.test_bvh_fuzz import _bases, run_cases

    start = time.perf_counter()
    outcomes, slowest = run_cases(_bases(ROOT / "tests" / "fixtures"), n_cases, seed)
    print(f"== BVH fuzz: {n_cases} mutated texts, seed {seed}: {outcomes}, slowest {slowest * 1e3:.1f} ms, "
          f"total {time.perf_counter() - start:.1f} s (every case a BVHParseError or a Motion in range)")


def schemathesis_run(n_examples: int) -> int:
    env = {**os.environ, "CADENCE_FUZZ_EXAMPLES": str(n_examples), "CADENCE_FUZZ_RANDOM": "1"}
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "tests/service/test_schemathesis.py"], cwd=ROOT, env=env)
    print(f"== schemathesis, every check, {n_examples} examples per operation, random seed: "
          f"exit {done.returncode} in {time.perf_counter() - start:.0f} s")
    return done.returncode


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--healthz", action="store_true")
    parser.add_argument("--kind", default="digits30k", choices=sorted(BODIES))
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--clients", type=int, default=4)
    parser.add_argument("--gil", action="store_true")
    parser.add_argument("--bvh", type=int, default=None, metavar="N")
    parser.add_argument("--schemathesis", type=int, default=None, metavar="N")
    parser.add_argument("--seed", type=int, default=None)
    args = parser.parse_args()
    everything = not (args.healthz or args.gil or args.bvh or args.schemathesis)
    rc = 0
    if args.healthz or everything:
        healthz_probe(args.kind, args.seconds, args.clients)
    if args.gil or everything:
        gil_probe()
    if args.bvh or everything:
        bvh_fuzz(args.bvh or 50_000, args.seed if args.seed is not None else random.randrange(2**31))
    if args.schemathesis or everything:
        rc = schemathesis_run(args.schemathesis or 100)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
