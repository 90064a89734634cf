"""Fixtures for the distributed tests: one redis-server and one PostgreSQL per session.

Everything is skipped (with the reason) when the server binaries or the scale
extra are missing; ``scripts/test`` installs them on CI.
"""

from __future__ import annotations

from typing import Callable, Iterator, TypeVar

import pytest

from tests.distributed import servers

_Server = TypeVar("_Server", servers.RedisServer, servers.PostgresServer)


def _session_server(start: Callable[[], _Server]) -> Iterator[_Server]:
    """A server started once for the session, or a skip naming what is missing."""
    reason = servers.missing_binaries()
    if reason:
        pytest.skip(reason)
    server = start()
    yield server
    server.stop()


@pytest.fixture(scope="session")
def redis_server() -> Iterator[servers.RedisServer]:
    yield from _session_server(servers.start_redis)


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[servers.PostgresServer]:
    yield from _session_server(servers.start_postgres)
