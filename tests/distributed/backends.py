"""Run the REST service tests on the scale-out backends too (Celery + PostgreSQL).

``tests/service/conftest.py`` imports ``backend_settings``, ``scale_cluster``
and ``parametrize_backends`` from here. Which backends run is chosen by the
environment, so the default run stays the embedded one:

* ``CADENCE_TEST_BACKENDS=embedded`` (default): SQLite + in-process queue only;
* ``CADENCE_TEST_BACKENDS=embedded,celery``: every service test twice, the
  second time with ``queue_backend="celery"`` and ``store_backend="postgres"``
  against a session redis-server + PostgreSQL + one ``cadence worker``
  (skipped, with the reason, when the binaries are missing);
* ``CADENCE_TEST_BACKENDS=auto``: ``celery`` too whenever the binaries exist.

Tests marked ``embedded_only`` (they need the in-process queue itself, e.g.
``workers=0`` to keep jobs queued) are skipped on ``celery``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

import pytest

from tests.distributed import servers

__all__ = ["selected_backends", "parametrize_backends", "backend_settings", "scale_cluster", "ScaleCluster"]

KNOWN = ("embedded", "celery")


def selected_backends() -> list[str]:
    raw = os.environ.get("CADENCE_TEST_BACKENDS", "embedded").strip().lower()
    if raw == "auto":
        return ["embedded"] + ([] if servers.missing_binaries() else ["celery"])
    names = [n.strip() for n in raw.split(",") if n.strip()]
    unknown = [n for n in names if n not in KNOWN]
    if unknown or not names:
        raise pytest.UsageError(f"CADENCE_TEST_BACKENDS={raw!r}: expected 'auto' or a list of {KNOWN}")
    return names


def parametrize_backends(metafunc: pytest.Metafunc) -> None:
    """Parametrise ``backend_settings`` when more than one backend is selected
    (with one, test ids stay as they are)."""
    if "backend_settings" not in metafunc.fixturenames:
        return
    names = selected_backends()
    if names != ["embedded"]:
        metafunc.parametrize("backend_settings", names, indirect=True, ids=names)


class ScaleCluster:
    """redis-server + PostgreSQL + one Celery worker process, for a whole session."""

    def __init__(self) -> None:
        self.logs = Path(tempfile.mkdtemp(prefix="cadence-scale-tests-"))
        self.redis = servers.start_redis()
        self.postgres: servers.PostgresServer | None = None
        self.worker: Any = None
        try:
            self.postgres = servers.start_postgres()
            self.env = servers.scale_env(self.redis, self.postgres, lease_s=3.0, visibility_timeout_s=60.0)
            self.worker_log = self.logs / "worker.log"
            self.worker = servers.start_worker(self.env, log=self.worker_log)
            servers.wait_worker_ready(self.worker_log, process=self.worker)
        except BaseException:
            self.close()
            raise

    def settings(self) -> dict[str, Any]:
        assert self.postgres is not None
        return {
            "queue_backend": "celery",
            "broker_url": self.redis.url,
            "store_backend": "postgres",
            "database_url": self.postgres.url,
            "job_lease_s": 3.0,
            "broker_visibility_timeout_s": 60.0,
        }

    def reset(self) -> None:
        """Empty the store between tests (the broker keeps its bindings; a stale
        message finds no job row and does nothing)."""
        if self.worker is not None and self.worker.poll() is not None:
            tail = self.worker_log.read_text(errors="replace")[-3000:]
            raise RuntimeError(f"the test Celery worker died (exit {self.worker.returncode})\n{tail}")
        assert self.postgres is not None
        self.postgres.truncate()

    def close(self) -> None:
        if self.worker is not None:
            servers.stop_process(self.worker, timeout_s=10)
        if self.postgres is not None:
            self.postgres.stop()
        self.redis.stop()


@pytest.fixture(scope="session")
def scale_cluster() -> Iterator[ScaleCluster]:
    reason = servers.missing_binaries()
    if reason:
        pytest.skip(f"celery backend: {reason}")
    cluster = ScaleCluster()
    yield cluster
    cluster.close()


@pytest.fixture
def backend_settings(request: pytest.FixtureRequest) -> dict[str, Any]:
    """Settings overrides selecting the backends: {} (embedded) or Celery + PostgreSQL."""
    name = getattr(request, "param", "embedded")
    if name == "embedded":
        return {}
    if request.node.get_closest_marker("embedded_only"):
        pytest.skip("needs the embedded backends (in-process queue, SQLite)")
    cluster: ScaleCluster = request.getfixturevalue("scale_cluster")
    cluster.reset()
    return cluster.settings()
