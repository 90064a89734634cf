"""The typed client's ``compress`` setting on loopback: warm retimes through
``CadenceClient`` with its default (httpx asks for ``gzip, deflate``) beside
``CadenceClient(..., compress=False)`` (``Accept-Encoding: identity``), the
game-server case of issue 14.

    .venv/bin/python bench/client_encoding.py            # 3 rounds of 20 retimes each way
    .venv/bin/python bench/client_encoding.py --n 5      # a smoke run

A ``cadence serve`` subprocess on a free loopback port (its own data folder,
no job workers); the CMU walk (``../shared/corpus/cmu_12_01_walk.bvh``, 524
frames x 96 channels; the 360-frame browser fixture without the corpus) is
stored once with ``?analyse=true``, then retimed by id to a different length
every request, so no answer repeats and both clients see the same lengths.
The two clients alternate round by round on the same server, so their ratio
holds on a noisy machine. Each request's time is the whole call: request,
server, transfer and (with gzip) the client's inflate and JSON decode.
"""

from __future__ import annotations

import argparse
import os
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

from service.client import CadenceClient  # noqa: E402

CORPUS_WALK = ROOT.parent / "shared" / "corpus" / "cmu_12_01_walk.bvh"
FIXTURE_WALK = ROOT / "tests" / "browser" / "fixtures" / "cmu_walk_short.bvh"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _serve(data_dir: Path) -> tuple[subprocess.Popen[bytes], str]:
    port = _free_port()
    exe = Path(sys.executable).with_name("cadence")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "service.cli"]
    proc = subprocess.Popen([*cmd, "serve", "--port", str(port), "--data-dir", str(data_dir), "--workers", "0"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "CADENCE_LOG_LEVEL": "warning"})
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        if proc.poll() is not None:
            raise SystemExit(f"cadence serve exited with {proc.returncode}")
        try:
            if httpx.get(f"{url}/healthz", timeout=1).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            proc.terminate()
            raise SystemExit("cadence serve did not answer /healthz in 60 s")
        time.sleep(0.2)


def _round(client: CadenceClient, motion_id: str, frames: list[int]) -> list[float]:
    times = []
    for n in frames:
        t = time.perf_counter()
        answer = client.retime(motion_id=motion_id, frames=n)
        times.append(time.perf_counter() - t)
        assert len(answer["motion"]["data"][0]) == n
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=20, help="retimes per round and client")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    walk = CORPUS_WALK if CORPUS_WALK.exists() else FIXTURE_WALK
    with tempfile.TemporaryDirectory() as tmp:
        proc, url = _serve(Path(tmp) / "data")
        try:
            with httpx.Client(base_url=url, timeout=120) as http:
                stored = http.post("/v1/motions?analyse=true", files={"file": (walk.name, walk.read_bytes())})
                stored.raise_for_status()
                motion_id, n_in = stored.json()["id"], stored.json()["n_frames"]
            clients = {"default (gzip, deflate)": CadenceClient(url, timeout_s=120),
                       "compress=False (identity)": CadenceClient(url, timeout_s=120, compress=False)}
            encodings = {}
            for label, client in clients.items():  # one warm-up each; check what each one gets
                r = client._http.post("/v1/retime", json={"motion_id": motion_id, "frames": n_in + 1})
                encodings[label] = (r.headers.get("content-encoding", "identity"), r.num_bytes_downloaded)
            times: dict[str, list[float]] = {label: [] for label in clients}
            lengths = iter(range(n_in + 2, n_in + 2 + 2 * args.n * args.rounds))
            for _ in range(args.rounds):
                for label, client in clients.items():
                    times[label] += _round(client, motion_id, [next(lengths) for _ in range(args.n)])
            for client in clients.values():
                client.close()
        finally:
            proc.terminate()
            proc.wait(timeout=30)
    print(f"{walk.name}: {n_in} frames, stored with ?analyse=true; {args.rounds} rounds x {args.n} warm "
          f"retimes per client, a new length each")
    base = statistics.median(times["default (gzip, deflate)"])
    for label, ts in times.items():
        enc, size = encodings[label]
        p50 = statistics.median(ts)
        print(f"  {label:<28} Content-Encoding {enc:<9} {size / 1e3:7.1f} kB on the wire  p50 {1e3 * p50:6.1f} ms  "
              f"mean {1e3 * statistics.fmean(ts):6.1f} ms  ({p50 / base:.2f}x the default's p50)")


if __name__ == "__main__":
    main()
