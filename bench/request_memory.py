"""The per-request memory estimate (``service.limits``) beside measured peaks.

Part 1, in this process: for a grid of operations and sizes, the estimate
beside the peak that ``tracemalloc`` saw (NumPy reports its buffers to it)
while the operation ran and its answer was encoded. The estimate should be
at or above the measure (ratio ≥ 1) without being far above it.

Part 2, against real ``uvicorn`` servers: the peak RSS (``VmHWM``) of the
server process after issue 15's request (96 channels × 20,000 frames,
``n_partials=64``, ``max_frames=20000``, ``include_series=true``), which is now
refused before any work, and after an accepted big one (the same motion with
the default ``n_partials=6``, ``max_frames=1000``). The issue measured 7.7 GB
and a 500 after 45 s for the first one before this change (not rerun here: it
would take the machine down).

    .venv/bin/python bench/request_memory.py [--skip-grid] [--skip-server]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from types import SimpleNamespace

import httpx
import numpy as np
import orjson

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from motioncore import Motion  # noqa: E402
from service.limits import MB, estimate_request_bytes  # noqa: E402
from service.operations import OPERATIONS  # noqa: E402
from tests.distributed.servers import free_port  # noqa: E402


def walk_like(n_channels: int, n_frames: int) -> Motion:
    t = np.arange(n_frames)
    rng = np.random.default_rng(0)
    data = np.array([20 * np.sin(2 * np.pi * t / 30 + c) + 5 * np.sin(4 * np.pi * t / 30 + 2 * c)
                     + rng.normal(0, 0.5, n_frames) for c in range(n_channels)])
    return Motion(data, tuple(f"J{c}.Zrotation" for c in range(n_channels)), 1 / 30)


GRID = [
    ("harmonics", 8, 2000, {"n_partials": 6, "include_series": False}),
    ("harmonics", 8, 2000, {"n_partials": 32, "include_series": False}),
    ("harmonics", 32, 2000, {"n_partials": 32, "include_series": False}),
    ("harmonics", 8, 8000, {"n_partials": 32, "include_series": False}),
    ("harmonics", 8, 8000, {"n_partials": 32, "include_series": True, "max_frames": 8000}),
    ("harmonics", 32, 4000, {"n_partials": 6, "include_series": True, "max_frames": 1000}),
    ("filter", 8, 2000, {"filter": "texture_gain", "gain": 0.5, "n_partials": 32}),
    ("retime", 32, 4000, {"factor": 8.0}),
    ("retime", 8, 1000, {"factor": 8.0, "method": "harmonic"}),
    ("retime", 8, 2000, {"factor": 8.0, "method": "harmonic"}),
    ("lct", 32, 8000, {"block_length": 30}),
    ("cycles", 32, 4000, {}),
]


def grid() -> None:
    print(f"{'operation':10s} {'C':>4s} {'F':>6s}  {'params':52s} {'estimate MB':>11s} {'measured MB':>11s} "
          f"{'ratio':>6s}")
    for op, n_channels, n_frames, params in GRID:
        motion = walk_like(n_channels, n_frames)
        model = OPERATIONS[op].params_model.model_validate(params, context={"motion_attached": True})
        estimate, _ = estimate_request_bytes(op, model, n_channels=n_channels, n_frames=n_frames, fps=motion.fps)
        tracemalloc.start()
        out = OPERATIONS[op].execute(model, store=None, progress=lambda p: True, motion=motion)
        orjson.dumps(out.to_json(numpy=True), option=orjson.OPT_SERIALIZE_NUMPY)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"{op:10s} {n_channels:4d} {n_frames:6d}  {str(params):52s} {estimate / MB:11.1f} {peak / MB:11.1f} "
              f"{estimate / peak:6.2f}")


def vm_hwm_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def server_case(name: str, body: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        port = free_port()
        proc = subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
             "--port", str(port), "--log-level", "warning"],
            cwd=ROOT, env={**os.environ, "CADENCE_DATA_DIR": d, "CADENCE_WORKERS": "0"},
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            url = f"http://127.0.0.1:{port}"
            for _ in range(300):
                try:
                    if httpx.get(url + "/healthz", timeout=1).status_code == 200:
                        break
                except httpx.TransportError:
                    time.sleep(0.1)
            idle = vm_hwm_mb(proc.pid)
            params = orjson.loads(body)
            model = OPERATIONS["harmonics"].params_model.model_validate(
                {k: v for k, v in params.items() if k != "motion"}, context={"motion_attached": True})
            estimate, _ = estimate_request_bytes("harmonics", model, n_channels=len(params["motion"]["channels"]),
                                                 n_frames=len(params["motion"]["data"][0]))
            t0 = time.perf_counter()
            r = httpx.post(url + "/v1/harmonics", content=body, headers={"Content-Type": "application/json"},
                           timeout=600)
            elapsed = time.perf_counter() - t0
            detail = (r.json().get("detail", "")[:150] if r.status_code != 200
                      else f"{len(r.content) / MB:.1f} MB answer")
            print(f"  {name:46s} {r.status_code} in {elapsed:6.2f} s; server peak RSS {idle:7.1f} MB idle -> "
                  f"{vm_hwm_mb(proc.pid):7.1f} MB (estimate {estimate / MB:.0f} MB)\n      {detail}")
        finally:
            proc.terminate()
            proc.wait(30)


def servers() -> None:
    motion = walk_like(96, 20_000)
    payload = {"fps": motion.fps, "channels": list(motion.channels), "data": np.round(motion.data, 4)}
    print("\nserver peak RSS (VmHWM), 96 channels × 20,000 frames, default budget 1024 MB:")
    for name, params in (
        ("issue 15: n_partials=64 max_frames=20000 series", {"n_partials": 64, "max_frames": 20_000,
                                                             "include_series": True}),
        ("accepted: n_partials=6 max_frames=1000 series", {"n_partials": 6, "max_frames": 1000,
                                                           "include_series": True}),
    ):
        body = orjson.dumps({"motion": payload, **params}, option=orjson.OPT_SERIALIZE_NUMPY)
        server_case(name, body)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-grid", action="store_true")
    parser.add_argument("--skip-server", action="store_true")
    args = parser.parse_args()
    if not args.skip_grid:
        grid()
    if not args.skip_server:
        servers()


if __name__ == "__main__":
    main()
