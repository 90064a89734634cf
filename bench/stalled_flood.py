"""Issue 15 §3's flood: 1,100 stalled uploads against a server whose file limit is 1,024.

Each connection sends the headers of a 100 kB upload and 10 bytes of it, then
stalls. While they hang on, /healthz is asked every 50 ms; the script prints
its answers and latency, and what the stalled connections were answered.
Two servers run in the same script, each under ``ulimit -n 1024``:

* baseline: the guards off (``CADENCE_MAX_CONCURRENT_REQUESTS=0``, a body
  timeout of a day): what the service did before;
* guarded: the defaults (256 requests at once; a body gets 60 s, shortened
  here with ``--body-timeout`` so the run ends sooner).

    .venv/bin/python bench/stalled_flood.py [--connections 1100] [--seconds 6]
    # the baseline on the code before the fix instead of the guards switched off:
    git archive <commit> | tar -x -C /tmp/before && .venv/bin/python bench/stalled_flood.py --code /tmp/before
"""

from __future__ import annotations

import argparse
import os
import resource
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.distributed.servers import free_port  # noqa: E402


def start(data_dir: str, env: dict[str, str], code: Path | None = None) -> tuple[subprocess.Popen, int]:
    port = free_port()

    def limit_files() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (1024, 1024))

    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
         "--port", str(port), "--log-level", "critical", "--backlog", "4096"],
        cwd=code or ROOT, env={**os.environ, "CADENCE_DATA_DIR": data_dir, "CADENCE_WORKERS": "0", **env,
                               **({"PYTHONPATH": str(code)} if code else {})},
        preexec_fn=limit_files, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(300):
        try:
            if httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1).status_code == 200:
                return proc, port
        except httpx.TransportError:
            time.sleep(0.1)
    raise RuntimeError("server did not start")


def flood(port: int, n_connections: int, seconds: float) -> dict[str, object]:
    sockets: list[socket.socket] = []
    refused_connect = 0
    for _ in range(n_connections):
        try:
            s = socket.create_connection(("127.0.0.1", port), timeout=5)
            s.sendall(b"POST /v1/motions HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-bvh\r\n"
                      b"Content-Length: 100000\r\n\r\nHIERARCHY\n")
            s.setblocking(False)
            sockets.append(s)
        except OSError:
            refused_connect += 1
    latencies, failures = [], 0
    end = time.monotonic() + seconds
    with httpx.Client(timeout=2.0) as client:
        while time.monotonic() < end:
            t0 = time.perf_counter()
            try:
                ok = client.get(f"http://127.0.0.1:{port}/healthz", headers={"Connection": "close"}).status_code == 200
            except httpx.TransportError:
                ok = False
            if ok:
                latencies.append((time.perf_counter() - t0) * 1000)
            else:
                failures += 1
            time.sleep(0.05)
    statuses: dict[str, int] = {}
    for s in sockets:
        try:
            head = s.recv(64)
        except BlockingIOError:
            head = b""
        except OSError:
            head = b"reset"
        if head.startswith(b"HTTP/1.1 "):
            key = head.split(b" ")[1].decode()
        else:
            key = "no answer yet" if not head else "closed"
        statuses[key] = statuses.get(key, 0) + 1
        s.close()
    latencies.sort()
    return {
        "healthz answered": f"{len(latencies)} of {len(latencies) + failures}",
        "healthz p50 / p99 ms": (f"{statistics.median(latencies):.1f} / "
                                 f"{latencies[int(0.99 * (len(latencies) - 1))]:.1f}" if latencies else "-"),
        "stalled connections answered": dict(sorted(statuses.items())),
        "connects refused": refused_connect,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connections", type=int, default=1100)
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--body-timeout", type=float, default=4.0)
    parser.add_argument("--code", type=Path, help="run the baseline on this checkout's service/")
    args = parser.parse_args()
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, max(soft, 4 * args.connections)), hard))
    baseline = f"baseline (the code in {args.code})" if args.code else "baseline (guards off)"
    for name, env, code in ((baseline, {"CADENCE_MAX_CONCURRENT_REQUESTS": "0", "CADENCE_BODY_TIMEOUT_S": "86400"},
                             args.code.resolve() if args.code else None),
                            ("guarded (defaults)", {"CADENCE_BODY_TIMEOUT_S": str(args.body_timeout)}, None)):
        with tempfile.TemporaryDirectory() as d:
            proc, port = start(d, env, code)
            try:
                result = flood(port, args.connections, args.seconds)
            finally:
                proc.terminate()
                proc.wait(20)
        print(f"\n== {name}: {args.connections} stalled uploads, server ulimit -n 1024, {args.seconds:g} s")
        for key, value in result.items():
            print(f"  {key:32s} {value}")


if __name__ == "__main__":
    main()
