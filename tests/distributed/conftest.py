"""Fixtures for the distributed tests: one redis-server and one PostgreSQL per session.

Everything is skipped (with the reason) when the server binaries or the scale
extra are missing; ``scripts/test`` installs them on CI.
"""

from __future__ import annotations

from typing import Iterator

import pytest

from tests.distributed import servers


@pytest.fixture(scope="session")
def redis_server() -> Iterator[servers.RedisServer]:
    reason = servers.missing_binaries()
    if reason:
        pytest.skip(reason)
    server = servers.start_redis()
    yield server
    server.stop()


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[servers.PostgresServer]:
    reason = servers.missing_binaries()
    if reason:
        pytest.skip(reason)
    server = servers.start_postgres()
    yield server
    server.stop()
