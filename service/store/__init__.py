"""Stores: the ``Store`` contract (``base``) and the factory that opens one.

``open_store(settings)`` gives the SQLite store in ``settings.data_dir`` by
default, or the PostgreSQL store when ``settings.store_backend == "postgres"``
(imported only then, so psycopg is needed only for scale-out).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .base import JOB_STATUSES, TERMINAL_STATUSES, JobRecord, Store, StoredMotion

if TYPE_CHECKING:
    from service.settings import Settings

__all__ = ["open_store", "create_store", "Store", "StoredMotion", "JobRecord", "JOB_STATUSES", "TERMINAL_STATUSES"]


def open_store(settings: "Settings") -> Store:
    if settings.store_backend == "postgres":
        from .postgres import PostgresStore

        return PostgresStore(
            settings.database_url,
            lease_s=settings.job_lease_s,
            pool_size=settings.database_pool_size,
        )
    from .sqlite import SQLiteStore

    return SQLiteStore(settings.sqlite_path, reserve_bytes=int(settings.store_reserve_mb * 1024 * 1024))


# The name the job workers use (docs/notes/api.md); the same factory.
create_store = open_store
