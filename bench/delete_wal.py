"""What a DELETE writes to SQLite's WAL, with the build's secure_delete (ON) and with FAST.

A delete on a full disk can only succeed if its WAL frames fit in what is
left (the store's reserve). With ``secure_delete = ON`` (this build's default)
every freed page is overwritten with zeros, so deleting a 1 MB motion writes
about 1 MB of WAL; with ``FAST`` (what the store sets) the freed pages go on
the freelist untouched. Prints the WAL bytes one delete wrote, per payload size.

    .venv/bin/python bench/delete_wal.py
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.store.base import StoredMotion  # noqa: E402
from service.store.sqlite import SQLiteStore  # noqa: E402


def wal_bytes_of_one_delete(payload_bytes: int, secure_delete: str) -> int:
    with tempfile.TemporaryDirectory() as d:
        store = SQLiteStore(Path(d) / "s.sqlite3", reserve_bytes=0)
        store._conn.execute(f"PRAGMA secure_delete = {secure_delete}")
        for i in range(4):
            store.put_motion(StoredMotion(f"m{i}", os.urandom(payload_bytes), {"id": f"m{i}"}, float(i)), holder="bench")
        store._conn.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()
        assert store.wal_path.stat().st_size == 0
        store.delete_motion("m1")
        size = store.wal_path.stat().st_size
        store.close()
        return size


def main() -> None:
    print(f"{'payload':>10s} {'WAL, secure_delete=ON':>22s} {'WAL, FAST (the store)':>22s}")
    for payload in (10_000, 100_000, 1_000_000, 10_000_000):
        on, fast = wal_bytes_of_one_delete(payload, "ON"), wal_bytes_of_one_delete(payload, "FAST")
        print(f"{payload:10d} {on:22d} {fast:22d}")


if __name__ == "__main__":
    main()
