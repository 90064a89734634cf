"""Issue 15 §4's probes, rerun against a real ``uvicorn --factory`` server.

For each storage fault — the SQLite files deleted, the file overwritten with
garbage, the data dir made read-only, the disk full — it starts a server on a
fresh data dir, stores a few motions, causes the fault, then prints what the
API answered to uploads, a job, DELETE and /readyz, whether the process lived,
and (after a restart on the same dir) whether any acknowledged write was lost.

Needs root and ``mount -t tmpfs`` (the read-only and disk-full probes mount a
small tmpfs); a probe the machine does not allow says so and is skipped.

    .venv/bin/python bench/storage_faults.py            # every probe
    .venv/bin/python bench/storage_faults.py --only full
    # the same probes on another checkout's service (e.g. the code before the fix):
    git archive <commit> | tar -x -C /tmp/before && .venv/bin/python bench/storage_faults.py --code /tmp/before
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CODE: dict[str, str] = {}  # PYTHONPATH for the servers (--code)

from motioncore import format_bvh  # noqa: E402
from tests.distributed.servers import free_port  # noqa: E402
from tests.service.conftest import walk_motion  # noqa: E402


def bvh(i: int, n_frames: int = 120) -> bytes:
    return format_bvh(walk_motion(n_frames + i)).encode()


class Server:
    def __init__(self, data_dir: Path, prefix: tuple[str, ...] = (), **env: str) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = open(data_dir.parent / f"server-{self.port}.log", "wb")
        self.proc = subprocess.Popen(
            [*prefix, sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
             "--port", str(self.port), "--log-level", "warning"],
            cwd=CODE.get("PYTHONPATH", ROOT),
            env={**os.environ, "CADENCE_DATA_DIR": str(data_dir), "CADENCE_WORKERS": "1", **CODE, **env},
            stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if httpx.get(self.url + "/healthz", timeout=1).status_code == 200:
                    return
            except httpx.TransportError:
                time.sleep(0.1)
        raise RuntimeError("server did not start")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> str:
        if self.alive():
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return f"exit {self.proc.returncode}"


def upload(server: Server, i: int, n_frames: int = 120) -> tuple[int | str, str | None]:
    try:
        r = httpx.post(server.url + "/v1/motions", files={"file": (f"w{i}.bvh", bvh(i, n_frames))}, timeout=30)
    except httpx.TransportError as exc:
        return f"no answer ({type(exc).__name__})", None
    return r.status_code, (r.json().get("id") if r.status_code in (200, 201) else r.headers.get("content-type"))


def job(server: Server, motion_id: str) -> str:
    r = httpx.post(server.url + "/v1/retime", headers={"Prefer": "respond-async"},
                   json={"motion_id": motion_id, "factor": 1.5}, timeout=30)
    if r.status_code != 202:
        return f"submit {r.status_code} {r.headers.get('content-type', '').split(';')[0]}"
    location = r.headers["location"]
    for _ in range(100):
        body = httpx.get(server.url + location, timeout=10)
        if body.status_code != 200:
            return f"202, then poll {body.status_code}"
        status = body.json()["status"]
        if status not in ("queued", "running"):
            return f"202, then {status}" + (f" ({body.json()['error'].get('status')})"
                                            if body.json().get("error") else "")
        time.sleep(0.1)
    return f"202, still {status} after 10 s"


def readyz(server: Server) -> int:
    try:
        return httpx.get(server.url + "/readyz", timeout=10).status_code
    except httpx.TransportError as exc:
        return f"no answer ({type(exc).__name__})"  # type: ignore[return-value]


def _status_and_type(server: Server) -> str:
    try:
        r = httpx.post(server.url + "/v1/motions", files={"file": ("x.bvh", bvh(99))}, timeout=30)
    except httpx.TransportError as exc:
        return f"no answer ({type(exc).__name__})"
    return f"{r.status_code} {r.headers.get('content-type')}"


def _job_safe(server: Server, motion_id: str) -> str:
    try:
        return job(server, motion_id)
    except httpx.TransportError as exc:
        return f"no answer ({type(exc).__name__})"


def probe(name: str, data_dir: Path, fault, *, after=None, env: dict[str, str] | None = None,
          restart: bool = True, prefix: tuple[str, ...] = ()) -> None:
    server = Server(data_dir, prefix, **(env or {}))
    acked = [upload(server, i)[1] for i in range(3)]
    fault(data_dir)
    answers = [upload(server, 10 + i) for i in range(3)]
    after_fault = [mid for status, mid in answers if status == 201]
    acked += after_fault
    free_before = _free(data_dir)
    try:
        deleted = httpx.delete(f"{server.url}/v1/motions/{acked[0]}", timeout=30).status_code
    except httpx.TransportError as exc:
        deleted = f"no answer ({type(exc).__name__})"
    free_after = _free(data_dir)
    report = {
        "uploads after the fault": [s for s, _ in answers],
        "one more upload: status, content-type": _status_and_type(server) if server.alive() else "-",
        "DELETE": deleted,
        "free bytes before / after the DELETE": f"{free_before} / {free_after}",
        "upload after the DELETE": upload(server, 50)[0],
        "job": _job_safe(server, acked[1]) if server.alive() else "-",
        "readyz": readyz(server),
        "alive": server.alive(),
    }
    if after is not None:
        after(data_dir)
    report["stop"] = server.stop()
    if deleted == 204:
        acked = acked[1:]
    report["uploads acknowledged after the fault"] = len(after_fault)
    if restart:
        try:
            restarted = Server(data_dir)
        except RuntimeError:
            report["of those, lost after a restart"] = "the server does not start again"
        else:
            lost = [m for m in after_fault
                    if httpx.get(f"{restarted.url}/v1/motions/{m}", timeout=10).status_code != 200]
            restarted.stop()
            report["of those, lost after a restart"] = len(lost)
    else:
        report["of those, lost after a restart"] = "n/a: the file is garbage (restore a backup)"
    print(f"\n== {name}")
    for key, value in report.items():
        print(f"  {key:40s} {value}")


def _free(data_dir: Path) -> int:
    fs = os.statvfs(data_dir)
    return fs.f_bavail * fs.f_frsize


def _umount(path: str) -> None:
    for _ in range(50):  # a worker process may take a second to follow its API out
        if subprocess.run(["umount", path], capture_output=True).returncode == 0:
            return
        time.sleep(0.2)


def can_mount() -> bool:
    if os.geteuid() != 0:
        return False
    with tempfile.TemporaryDirectory() as d:
        ok = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", d], capture_output=True).returncode == 0
        if ok:
            subprocess.run(["umount", d])
        return ok


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=["deleted", "garbage", "readonly", "chmod", "full"])
    parser.add_argument("--code", type=Path, help="run the servers on this checkout's service/ instead")
    args = parser.parse_args()
    if args.code:
        CODE["PYTHONPATH"] = str(args.code.resolve())
        print(f"servers run the code in {args.code}")
    mountable = can_mount()

    def run(name: str) -> bool:
        return args.only in (None, name)

    if run("deleted"):
        with tempfile.TemporaryDirectory() as d:
            def delete(data: Path) -> None:
                for f in data.glob("cadence.sqlite3*"):
                    f.unlink()
            probe("SQLite files deleted while running", Path(d) / "data", delete)

    if run("garbage"):
        with tempfile.TemporaryDirectory() as d:
            def garbage(data: Path) -> None:
                with open(data / "cadence.sqlite3", "r+b") as f:
                    size = max(f.seek(0, 2), 4096)
                    f.seek(0)
                    f.write(os.urandom(size))

            probe("store file overwritten with garbage", Path(d) / "data", garbage, restart=False)

    if run("readonly"):
        if not mountable:
            print("\n== data dir read-only: skipped (needs root and mount)")
        else:
            with tempfile.TemporaryDirectory() as d:
                data = Path(d) / "data"
                data.mkdir()
                probe("data dir read-only (read-only bind mount over it)", data,
                      lambda p: subprocess.run(["mount", "--bind", "-o", "ro", str(p), str(p)], check=True),
                      after=lambda p: _umount(str(p)))

    if run("chmod"):
        # As root, permissions bind nobody: the server runs without the capabilities that override them.
        no_override = ("setpriv", "--inh-caps=-dac_override,-dac_read_search,-fowner",
                       "--bounding-set=-dac_override,-dac_read_search,-fowner")
        if os.geteuid() != 0 or subprocess.run([*no_override, "true"], capture_output=True).returncode != 0:
            print("\n== data dir made read-only by chmod: skipped (needs root and setpriv)")
        else:
            with tempfile.TemporaryDirectory() as d:
                data = Path(d) / "data"
                data.mkdir()

                def chmod(p: Path) -> None:
                    for f in p.iterdir():
                        f.chmod(0o444)
                    p.chmod(0o555)

                def unchmod(p: Path) -> None:
                    p.chmod(0o755)
                    for f in p.iterdir():
                        f.chmod(0o644)

                probe("data dir made read-only by chmod (server without CAP_DAC_OVERRIDE)", data, chmod,
                      after=unchmod, prefix=no_override)

    if run("full"):
        if not mountable:
            print("\n== disk full: skipped (needs root and mount -t tmpfs)")
        else:
            with tempfile.TemporaryDirectory() as d:
                subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24m", "tmpfs", d], check=True)
                try:
                    data = Path(d) / "data"
                    data.mkdir()

                    def fill(p: Path) -> None:
                        subprocess.run(["dd", "if=/dev/zero", f"of={p.parent}/filler", "bs=64k"],
                                       capture_output=True)

                    probe("disk full (tmpfs filled by another file)", data, fill)
                finally:
                    _umount(d)


if __name__ == "__main__":
    main()
