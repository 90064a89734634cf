"""Throw-away redis-server and PostgreSQL on free loopback ports, in temp dirs.

Shared by ``tests/distributed`` (the multi-process test), the Celery/PostgreSQL
parameter of ``tests/service`` and ``bench/scale.py``, so each starts its own
servers the same way and never touches a system-wide one.

* redis: ``redis-server --port N --bind 127.0.0.1 --save '' --appendonly no``
  (nothing persisted: the test's queue dies with it).
* PostgreSQL: Debian's ``/usr/lib/postgresql/<v>/bin/initdb`` + ``pg_ctl``. The
  server refuses to run as root, so as root it runs as the ``postgres`` user
  (``runuser``) in a temp dir it owns; trust auth on 127.0.0.1 only, and
  ``fsync=off`` — a test database has nothing worth an fsync.

``missing_binaries()`` says why the servers cannot start here (None when they
can), so callers skip cleanly instead of failing.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

__all__ = [
    "RedisServer",
    "PostgresServer",
    "missing_binaries",
    "free_port",
    "start_redis",
    "start_postgres",
    "start_process",
    "stop_process",
    "kill_process_group",
    "wait_http",
    "scale_env",
    "start_api",
    "start_worker",
    "wait_worker_ready",
]

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now (the kernel picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _pg_bindir() -> Path | None:
    found = sorted(
        glob.glob("/usr/lib/postgresql/*/bin/initdb"),
        key=lambda p: int(Path(p).parent.parent.name) if Path(p).parent.parent.name.isdigit() else 0,
    )
    if found:
        return Path(found[-1]).parent
    initdb = shutil.which("initdb")
    return Path(initdb).parent if initdb else None


def _pg_user() -> str | None:
    """Who runs PostgreSQL: ourselves, or ``postgres`` when we are root (None: nobody can)."""
    if os.geteuid() != 0:
        return pwd.getpwuid(os.geteuid()).pw_name
    try:
        pwd.getpwnam("postgres")
    except KeyError:
        return None
    return "postgres" if shutil.which("runuser") else None


def missing_binaries() -> str | None:
    """Why redis + PostgreSQL cannot be started here, or None when they can."""
    if shutil.which("redis-server") is None:
        return "redis-server not installed (apt-get install redis-server)"
    if _pg_bindir() is None or not (_pg_bindir() / "pg_ctl").exists():  # type: ignore[operator]
        return "PostgreSQL server binaries not found (apt-get install postgresql)"
    if _pg_user() is None:
        return "running as root without a 'postgres' user (or runuser) to run PostgreSQL as"
    try:
        import celery  # noqa: F401
        import psycopg  # noqa: F401
        import psycopg_pool  # noqa: F401
        import redis  # noqa: F401
    except ImportError as exc:
        return f"the scale extra is not installed ({exc}); pip install -e '.[scale]'"
    return None


def _wait(predicate, *, timeout_s: float, what: str, log: Path | None = None) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    tail = log.read_text(errors="replace")[-2000:] if log is not None and log.exists() else ""
    raise RuntimeError(f"{what} did not come up within {timeout_s:.0f} s\n{tail}")


@dataclass
class RedisServer:
    port: int
    workdir: Path
    process: subprocess.Popen

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def flush(self) -> None:
        import redis

        client = redis.Redis(host="127.0.0.1", port=self.port)
        try:
            client.flushall()
        finally:
            client.close()

    def stop(self) -> None:
        stop_process(self.process, timeout_s=5)
        shutil.rmtree(self.workdir, ignore_errors=True)


def start_redis(*, timeout_s: float = 15.0) -> RedisServer:
    import redis

    workdir = Path(tempfile.mkdtemp(prefix="cadence-redis-"))
    port = free_port()
    log = workdir / "redis.log"
    process = subprocess.Popen(
        ["redis-server", "--port", str(port), "--bind", "127.0.0.1", "--save", "", "--appendonly", "no",
         "--dir", str(workdir), "--logfile", str(log)],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        start_new_session=True,
    )

    def ready() -> bool:
        if process.poll() is not None:
            raise RuntimeError(f"redis-server exited with {process.returncode}: {log.read_text(errors='replace')}")
        try:
            return bool(redis.Redis(host="127.0.0.1", port=port, socket_connect_timeout=0.2).ping())
        except redis.RedisError:
            return False

    try:
        _wait(ready, timeout_s=timeout_s, what="redis-server", log=log)
    except BaseException:
        stop_process(process)
        shutil.rmtree(workdir, ignore_errors=True)
        raise
    return RedisServer(port, workdir, process)


@dataclass
class PostgresServer:
    port: int
    workdir: Path
    user: str
    database: str = "cadence"
    _bindir: Path = field(default_factory=lambda: _pg_bindir() or Path("/usr/bin"))

    @property
    def url(self) -> str:
        return f"postgresql://{self.user}@127.0.0.1:{self.port}/{self.database}"

    @property
    def admin_url(self) -> str:
        return f"postgresql://{self.user}@127.0.0.1:{self.port}/postgres"

    def create_database(self, name: str) -> str:
        """A fresh empty database on this server; its URL."""
        import psycopg

        with psycopg.connect(self.admin_url, autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return f"postgresql://{self.user}@127.0.0.1:{self.port}/{name}"

    def truncate(self) -> None:
        """Empty the store's tables (between tests), keeping the schema."""
        import psycopg

        with psycopg.connect(self.url, autocommit=True) as conn:
            exists = conn.execute("SELECT to_regclass('jobs') IS NOT NULL").fetchone()[0]
            if exists:
                conn.execute("TRUNCATE results, jobs, motions CASCADE")  # and motion_holds

    def stop(self) -> None:
        _as_user(self.user, [str(self._bindir / "pg_ctl"), "-D", str(self.workdir / "data"),
                             "-m", "immediate", "-w", "stop"], check=False)
        shutil.rmtree(self.workdir, ignore_errors=True)


def _as_user(user: str, argv: Sequence[str], *, check: bool = True) -> subprocess.CompletedProcess:
    if os.geteuid() == 0 and user != "root":
        argv = ["runuser", "-u", user, "--", *argv]
    return subprocess.run(argv, check=check, stdin=subprocess.DEVNULL, capture_output=True, text=True)


def start_postgres(*, database: str = "cadence", timeout_s: float = 60.0) -> PostgresServer:
    import psycopg

    bindir, user = _pg_bindir(), _pg_user()
    if bindir is None or user is None:
        raise RuntimeError(missing_binaries() or "PostgreSQL unavailable")
    # Not pytest's tmp_path: that is 0700 root, which the postgres user cannot enter.
    workdir = Path(tempfile.mkdtemp(prefix="cadence-pg-"))
    os.chmod(workdir, 0o755)
    if os.geteuid() == 0:
        pw = pwd.getpwnam(user)
        os.chown(workdir, pw.pw_uid, pw.pw_gid)
    port = free_port()
    data, log = workdir / "data", workdir / "postgres.log"
    try:
        _as_user(user, [str(bindir / "initdb"), "-D", str(data), "-U", user, "--auth=trust",
                        "--encoding=UTF8", "--no-sync", "--locale=C"])
        opts = (f"-p {port} -k {workdir} -c listen_addresses=127.0.0.1 -c fsync=off "
                "-c synchronous_commit=off -c full_page_writes=off -c max_connections=200")
        _as_user(user, [str(bindir / "pg_ctl"), "-D", str(data), "-l", str(log), "-o", opts,
                        "-w", "-t", str(int(timeout_s)), "start"])
        server = PostgresServer(port, workdir, user, database, bindir)
        with psycopg.connect(server.admin_url, autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{database}"')
    except subprocess.CalledProcessError as exc:
        tail = log.read_text(errors="replace")[-2000:] if log.exists() else ""
        _as_user(user, [str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "stop"], check=False)
        shutil.rmtree(workdir, ignore_errors=True)
        raise RuntimeError(f"PostgreSQL failed to start: {exc.stderr or exc.stdout}\n{tail}") from exc
    return server


# -- child processes (uvicorn, cadence worker) ---------------------------------


def start_process(
    argv: Sequence[str],
    *,
    env: Mapping[str, str] | None = None,
    log: Path | None = None,
) -> subprocess.Popen:
    """Start ``argv`` in its own session (so its whole group can be killed), cwd = repo root."""
    out = open(log, "ab") if log is not None else subprocess.DEVNULL
    try:
        return subprocess.Popen(
            list(argv), cwd=ROOT, env={**os.environ, **(env or {})},
            stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    finally:
        if log is not None:
            out.close()  # type: ignore[union-attr]


def kill_process_group(process: subprocess.Popen, sig: int = signal.SIGKILL) -> None:
    """Send ``sig`` to the process and every child it started (a prefork pool too)."""
    try:
        os.killpg(process.pid, sig)
    except ProcessLookupError:
        pass


def stop_process(process: subprocess.Popen, *, timeout_s: float = 10.0) -> None:
    """SIGTERM the group, wait, then SIGKILL what is left."""
    if process.poll() is None:
        kill_process_group(process, signal.SIGTERM)
        try:
            process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pass
    kill_process_group(process, signal.SIGKILL)
    try:
        process.wait(timeout=5)
    except subprocess.TimeoutExpired:
        pass


def terminate(process: subprocess.Popen, *, timeout_s: float = 15.0) -> None:
    """SIGTERM one process (not its group), wait up to ``timeout_s``, then SIGKILL it."""
    process.terminate()
    try:
        process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def wait_http(url: str, *, timeout_s: float = 30.0, process: subprocess.Popen | None = None,
              log: Path | None = None) -> None:
    """Wait until ``GET url`` answers 200 (raises with the log's tail when it never does)."""
    import httpx

    def ready() -> bool:
        if process is not None and process.poll() is not None:
            tail = log.read_text(errors="replace")[-3000:] if log is not None and log.exists() else ""
            raise RuntimeError(f"{' '.join(map(str, process.args))} exited with {process.returncode}\n{tail}")
        try:
            return httpx.get(url, timeout=1.0).status_code == 200
        except httpx.HTTPError:
            return False

    _wait(ready, timeout_s=timeout_s, what=url, log=log)


def python() -> str:
    return sys.executable


# -- a scale-out cluster: API replicas and Celery workers as real processes -----


def scale_env(redis: RedisServer, postgres: PostgresServer, *, lease_s: float = 2.0,
              visibility_timeout_s: float = 30.0, **extra: str) -> dict[str, str]:
    """``CADENCE_*`` environment selecting Celery on ``redis`` and the store on ``postgres``.

    A short lease makes a killed worker's job come back within seconds.
    """
    return {
        "CADENCE_QUEUE_BACKEND": "celery",
        "CADENCE_BROKER_URL": redis.url,
        "CADENCE_STORE_BACKEND": "postgres",
        "CADENCE_DATABASE_URL": postgres.url,
        "CADENCE_JOB_LEASE_S": str(lease_s),
        "CADENCE_BROKER_VISIBILITY_TIMEOUT_S": str(visibility_timeout_s),
        "PYTHONUNBUFFERED": "1",
        **extra,
    }


def start_api(env: Mapping[str, str], *, log: Path, port: int | None = None,
              timeout_s: float = 60.0) -> tuple[subprocess.Popen, str]:
    """One API replica (uvicorn on 127.0.0.1); returns the process and its base URL once /healthz answers."""
    port = port or free_port()
    process = start_process(
        [python(), "-m", "uvicorn", "--factory", "service.app:create_app", "--host", "127.0.0.1",
         "--port", str(port), "--log-level", "warning", "--no-access-log"],
        env=env, log=log,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        wait_http(f"{url}/healthz", timeout_s=timeout_s, process=process, log=log)
    except BaseException:
        stop_process(process)
        raise
    return process, url


def start_worker(env: Mapping[str, str], *, log: Path, concurrency: int = 1,
                 loglevel: str = "info") -> subprocess.Popen:
    """One ``cadence worker`` process (the console script's code, ``python -m service.cli worker``),
    in its own process group."""
    return start_process(
        [python(), "-m", "service.cli", "worker", "--concurrency", str(concurrency), "--loglevel", loglevel],
        env=env, log=log,
    )


def wait_worker_ready(log: Path, *, timeout_s: float = 60.0, process: subprocess.Popen | None = None) -> None:
    """Wait for Celery's "ready." line in the worker's log."""

    def ready() -> bool:
        if process is not None and process.poll() is not None:
            raise RuntimeError(f"worker exited with {process.returncode}\n{log.read_text(errors='replace')[-3000:]}")
        return log.exists() and " ready." in log.read_text(errors="replace")

    _wait(ready, timeout_s=timeout_s, what=f"celery worker ({log})", log=log)
