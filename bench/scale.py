"""Throughput of a batch of retime jobs: Celery workers (1 and 2) beside the in-process queue.

Every configuration runs the same jobs, end to end through HTTP, on this machine:

* ``inprocess ×W``: ``uvicorn service.app`` with the embedded default (SQLite in
  a temp data dir, the in-process queue with W worker processes) — the baseline;
* ``celery ×W``: the same app with ``queue_backend=celery`` and
  ``store_backend=postgres``, plus W ``cadence worker --concurrency 1``
  processes, on a redis-server and a PostgreSQL this script starts on free
  loopback ports and removes afterwards (``tests/distributed/servers.py``, the
  same helper as the distributed test).

Per configuration: start it, run warm-up jobs (imports, first-call costs),
then submit ``--jobs`` single jobs at once and time from the first submit until
the last one is ``succeeded`` (polled through the API). ``--rounds`` rounds
interleave the configurations; each keeps its best round. Prints jobs/s and the
ratios: celery ×2 / celery ×1 (scaling), and celery / in-process at the same
worker count (the price of the broker and the shared database).

    .venv/bin/python bench/scale.py                 # 64 jobs of 2400 frames
    .venv/bin/python bench/scale.py --jobs 64 --frames 600

The operation is ``retime`` (factor 1.5); while it is not registered, ``harmonics``
(said in the output).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # bench/ is run as a script; the helpers live in tests/
    sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402

from tests.distributed import servers  # noqa: E402
from tests.distributed.workload import synthetic_walk  # noqa: E402

SUBMIT_S: list[float] = []  # seconds the last run_jobs spent submitting (printed)


def pick_operation(client: httpx.Client) -> tuple[str, dict[str, Any]]:
    names = client.get("/v1/jobs/operations").json()
    if "retime" in names:
        return "retime", {"factor": 1.5, "method": "auto"}
    return "harmonics", {}


def run_jobs(client: httpx.Client, motion_ids: list[str], operation: str, params: dict[str, Any],
             *, timeout_s: float, expected_total: int) -> float:
    """Submit one job per motion id at once; seconds until ``expected_total``
    jobs (these and earlier ones) have succeeded."""
    def submit(mid: str) -> str:
        response = client.post("/v1/jobs", json={"operation": operation, "params": {**params, "motion_id": mid}})
        response.raise_for_status()
        return response.json()["id"]

    started = time.perf_counter()
    # Several submitters at once (as several clients would): one sequential
    # client would make submission, not the workers, the bottleneck.
    with ThreadPoolExecutor(max_workers=8) as pool:
        list(pool.map(submit, motion_ids))
    SUBMIT_S.append(time.perf_counter() - started)
    # One cheap list query per poll (not one GET per job), so polling costs the
    # API little CPU; the store counts every replica's jobs alike.
    deadline = time.monotonic() + timeout_s
    while True:
        done = {status: client.get("/v1/jobs", params={"status": status, "limit": 1}).json()["total"]
                for status in ("succeeded", "failed", "interrupted")}
        if done["failed"] or done["interrupted"]:
            raise RuntimeError(f"jobs ended badly: {done}")
        if done["succeeded"] >= expected_total:
            break
        if time.monotonic() > deadline:
            raise RuntimeError(f"{expected_total - done['succeeded']} job(s) not finished after {timeout_s} s")
        time.sleep(0.05)
    return time.perf_counter() - started


def measure(url: str, files: list[bytes], *, warmup: int, timeout_s: float) -> tuple[str, float]:
    with httpx.Client(base_url=url, timeout=60) as client:
        ids = []
        for i, payload in enumerate(files):
            response = client.post("/v1/motions", files={"file": (f"walk{i}.bvh", payload)})
            response.raise_for_status()
            ids.append(response.json()["id"])
        operation, params = pick_operation(client)
        run_jobs(client, ids[:warmup], operation, params, timeout_s=timeout_s, expected_total=warmup)
        return operation, run_jobs(client, ids, operation, params, timeout_s=timeout_s,
                                   expected_total=warmup + len(ids))


def with_inprocess(n_workers: int, logs: Path, body: Callable[[str], Any]) -> Any:
    data_dir = Path(tempfile.mkdtemp(prefix="cadence-bench-data-"))
    env = {"CADENCE_DATA_DIR": str(data_dir), "CADENCE_WORKERS": str(n_workers), "CADENCE_QUEUE_BACKEND": "inprocess",
           "CADENCE_STORE_BACKEND": "sqlite", "CADENCE_MAX_QUEUED_JOBS": "100000"}
    api, url = servers.start_api(env, log=logs / f"inprocess{n_workers}.log")
    try:
        return body(url)
    finally:
        servers.stop_process(api)
        shutil.rmtree(data_dir, ignore_errors=True)


def with_celery(n_workers: int, redis: servers.RedisServer, postgres: servers.PostgresServer, logs: Path,
                body: Callable[[str], Any]) -> Any:
    postgres.truncate()
    env = {**servers.scale_env(redis, postgres, lease_s=30.0, visibility_timeout_s=3600.0),
           "CADENCE_MAX_QUEUED_JOBS": "100000"}
    procs = []
    try:
        workers = []
        for i in range(n_workers):
            log = logs / f"celery{n_workers}-worker{i}.log"
            proc = servers.start_worker(env, log=log)
            procs.append(proc)
            workers.append((proc, log))
        api, url = servers.start_api(env, log=logs / f"celery{n_workers}-api.log")
        procs.append(api)
        for proc, log in workers:
            servers.wait_worker_ready(log, process=proc)
        return body(url)
    finally:
        for proc in procs:
            servers.stop_process(proc)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jobs", type=int, default=64, help="jobs per configuration")
    parser.add_argument("--frames", type=int, default=2400, help="frames per motion")
    parser.add_argument("--warmup", type=int, default=2, help="warm-up jobs per configuration")
    parser.add_argument("--timeout", type=float, default=600.0, help="s per configuration")
    parser.add_argument("--rounds", type=int, default=2, help="rounds; each configuration keeps its best")
    args = parser.parse_args(argv)

    reason = servers.missing_binaries()
    if reason:
        print(f"bench/scale.py: cannot run the Celery configurations: {reason}", file=sys.stderr)
        return 2
    # Distinct motions (content-addressed: equal files would share one id).
    files = [synthetic_walk(args.frames, 30.0 + (i % 7) * 2.5, seed=i) for i in range(args.jobs)]
    logs = Path(tempfile.mkdtemp(prefix="cadence-bench-scale-"))
    redis, postgres = servers.start_redis(), servers.start_postgres()
    rows: dict[str, float] = {}
    submit_s: dict[str, float] = {}
    operation = "?"

    def body(url: str) -> float:
        nonlocal operation
        operation, seconds = measure(url, files, warmup=args.warmup, timeout_s=args.timeout)
        return seconds

    try:
        # Rounds interleave the configurations, and each keeps its best round:
        # on a shared machine the load changes from one minute to the next.
        for _ in range(args.rounds):
            for n in (1, 2):
                for name, run in ((f"inprocess x{n}", lambda: with_inprocess(n, logs, body)),
                                  (f"celery x{n}", lambda: with_celery(n, redis, postgres, logs, body))):
                    seconds = run()
                    if seconds < rows.get(name, float("inf")):
                        rows[name], submit_s[name] = seconds, SUBMIT_S[-1]
    finally:
        postgres.stop()
        redis.stop()

    n_cpus = len(os.sched_getaffinity(0))
    load = os.getloadavg()[0]
    print(f"# {args.jobs} {operation} jobs of {args.frames} frames x 18 channels, through HTTP; best of "
          f"{args.rounds} round(s); {n_cpus} CPU(s), load average {load:.1f}; logs in {logs}")
    print(f"{'configuration':<16} {'seconds':>8} {'jobs/s':>8} {'(submitting)':>13}")
    rate = {name: args.jobs / seconds for name, seconds in rows.items()}
    for name, seconds in rows.items():
        print(f"{name:<16} {seconds:8.2f} {rate[name]:8.2f} {submit_s[name]:12.2f}s")
    print(f"ratio celery x2 / celery x1       = {rate['celery x2'] / rate['celery x1']:.2f}")
    print(f"ratio inprocess x2 / inprocess x1 = {rate['inprocess x2'] / rate['inprocess x1']:.2f}")
    print(f"ratio celery x1 / inprocess x1    = {rate['celery x1'] / rate['inprocess x1']:.2f}")
    print(f"ratio celery x2 / inprocess x2    = {rate['celery x2'] / rate['inprocess x2']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
