"""Service settings, read from the environment (prefix ``CADENCE_``) or given in code.

``Settings()`` reads ``CADENCE_DATA_DIR``, ``CADENCE_MAX_UPLOAD_BYTES`` and so on;
tests build ``Settings(data_dir=tmp_path, ...)`` directly and hand it to
``create_app``. The app keeps its one instance in ``app.state.settings``; routes
reach it through ``service.dependencies.get_settings`` (never a module global).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

__all__ = ["Settings"]


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="CADENCE_", extra="ignore")

    # -- where and how to serve -------------------------------------------------
    data_dir: Path = Field(Path("data"), description="Folder of the SQLite store (created if missing).")
    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    log_level: str = "info"

    # -- limits (past them the answer is 413 or 422, never a 500) --------------
    max_upload_bytes: int = Field(64 * 1024 * 1024, gt=0, description="Largest request body, bytes.")
    max_frames: int = Field(200_000, gt=0, description="Most frames in an input or a result motion.")
    max_channels: int = Field(2_048, gt=0, description="Most channels in a motion.")
    max_stored_motions: int = Field(10_000, gt=0, description="Most motions the store keeps.")
    # The defaults are the core's own range (motioncore.retime.FACTOR_RANGE);
    # a narrower range may be set, a wider one is refused at startup.
    min_factor: float = Field(0.25, gt=0, description="Smallest retime factor (output/input length).")
    max_factor: float = Field(8.0, gt=0, description="Largest retime factor.")
    retention_s: float = Field(7 * 24 * 3600.0, gt=0, description="Finished jobs are purged after this.")

    # One by default: NumPy on motion-sized arrays is mostly GIL-bound, and two
    # compute threads in one process hand the GIL to each other at every NumPy
    # call that releases it. Measured (bench/service.py --only small, 3 runs
    # each): server CPU per small retime 5.2-8.5 ms with two threads, 5.5-6.8 ms
    # with one, and a better ratio to the ceiling in every pair. Long operations
    # belong in jobs (Prefer: respond-async); more cores, more API processes.
    sync_concurrency: int = Field(
        1, ge=0, description="Synchronous operations computed at once in the API process (0: one per CPU); "
        "more requests wait their turn, so CPU work cannot crowd out the event loop. One by default: "
        "the work is mostly GIL-bound, and a second thread mostly adds GIL hand-offs.")

    # -- what one request may demand, and how long it may take (service/limits.py)
    max_request_memory_mb: int = Field(
        1024, gt=0, description="Memory one operation may need (estimated from its size before any work), "
        "MB; past it the answer is 422 naming the parameter to lower. The default suits a 2-4 GB machine.")
    body_timeout_s: float = Field(
        60.0, gt=0, description="Time a client has to send a whole request body, s; past it 408.")
    max_concurrent_requests: int = Field(
        256, ge=0, description="Requests served at once; past it 503 + Retry-After (0: no cap). "
        "/healthz is never counted nor refused.")

    # -- jobs ------------------------------------------------------------------
    workers: int = Field(2, ge=0, description="Job worker count (0: jobs queue but never run).")
    max_queued_jobs: int = Field(1_000, gt=0, description="Queued jobs past which submit answers 429.")
    queue_backend: Literal["inprocess", "celery"] = "inprocess"
    broker_url: str = "redis://127.0.0.1:6379/0"
    job_poll_s: float = Field(0.5, gt=0, description="Idle worker poll interval, s.")
    job_lease_s: float = Field(30.0, gt=0, description="A running job's lease (scale-out workers heartbeat it), s.")
    job_max_attempts: int = Field(3, ge=1, description="Claims after which a job whose worker keeps dying is interrupted.")
    broker_visibility_timeout_s: float = Field(3600.0, gt=0, description="Broker redelivery of unacked tasks, s.")
    retry_after_s: int = Field(5, ge=1, description="Retry-After of a 429 (queue full) before any job finished, s.")
    job_stop_timeout_s: float = Field(
        10.0, ge=0, description="At shut-down, how long running jobs may finish before their workers are ended, s.")
    job_worker_mode: Literal["process", "thread"] = Field(
        "process", description="In-process queue workers: spawned processes, or threads of the API (tests).")

    # -- storage ---------------------------------------------------------------
    store_backend: Literal["sqlite", "postgres"] = "sqlite"
    database_url: str = ""
    database_pool_size: int = Field(8, ge=1, description="PostgreSQL connections per process.")
    store_reserve_mb: float = Field(
        8.0, ge=0, description="Disk the SQLite store holds in reserve (a '-reserve' file) so that deletes "
        "still work on a full disk, MB (0: none).")

    # -- warm retimes (service/analysis_cache.py) --------------------------------
    # A plan is about twice its motion's data: 0.8 MB for a 524-frame, 96-channel
    # walk (cmu_12_01_walk), 4.3 MB for 2,752 frames.
    analysis_cache_mb: float = Field(
        128.0, ge=0, description="Memory for the per-motion analysis plans the API process keeps between "
        "retimes (least recently used evicted first; 0: off). A plan is about twice its motion's data.")

    # -- HTTP conventions (service/http_conventions.py) --------------------------
    # A list setting reads "a,b,c" (or a JSON list) from the environment.
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="Origins a browser page may call the API from (CORS), e.g. "
        "'https://tools.example.com'; '*' for any. Empty (the default): no CORS headers.")
    api_keys: Annotated[list[str], NoDecode] = Field(
        default_factory=list, repr=False, description="Keys that open /v1/* (Authorization: Bearer <key>). "
        "Empty (the default): no key needed; /healthz, /readyz, the page and /docs are always open.")
    gzip_min_bytes: int = Field(4096, ge=0, description="Answers at least this long are gzipped for clients "
                                "that accept it.")
    # Measured (bench/service.py --only small, httpx asks for gzip): on loopback the
    # 0.35 MB retime answer costs the ceiling 2.0 -> 4.2 ms of server CPU and the
    # retime line 85 -> 45 req/s; over a network the bytes halve. 0 for a game
    # server next to its Cadence.
    gzip_level: int = Field(1, ge=0, le=9, description="zlib level of those answers (0: no compression). "
                            "1 by default: about half the size of a motion's JSON for a tenth of level 9's CPU.")
    max_wait_s: float = Field(60.0, ge=0, description="Longest hold of GET /v1/jobs/{id} with Prefer: wait=N.")

    @field_validator("cors_origins", "api_keys", mode="before")
    @classmethod
    def _split_list(cls, value: Any) -> Any:
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                import json

                return json.loads(text)
            return [item.strip() for item in text.split(",") if item.strip()]
        return value

    @field_validator("cors_origins")
    @classmethod
    def _check_origins(cls, origins: list[str]) -> list[str]:
        # A browser's Origin header is scheme://host[:port] and nothing more, so
        # anything else would never match: refused at startup, not ignored.
        from urllib.parse import urlsplit

        for origin in origins:
            if origin == "*":
                continue
            try:
                parts = urlsplit(origin)
                parts.port  # noqa: B018  (raises on a port that is not a number)
            except ValueError:
                parts = None
            if parts is None or parts.scheme not in ("http", "https") or not parts.hostname:
                raise ValueError(f"{origin!r} is not an origin: give scheme://host[:port], "
                                 "e.g. https://tools.example.com, or *")
            if parts.path or parts.query or parts.fragment or parts.username is not None:
                raise ValueError(f"{origin!r} is not an origin: a browser sends scheme://host[:port] only, "
                                 f"so give {parts.scheme}://{parts.netloc.rpartition('@')[2]}")
        return origins

    @model_validator(mode="after")
    def _check_ranges(self) -> "Settings":
        if self.min_factor > self.max_factor:
            raise ValueError(f"min_factor {self.min_factor} > max_factor {self.max_factor}")
        # The server's factor range must lie inside the core's: a wider one was
        # accepted by the service and then refused by retime (issue 13/15).
        from motioncore.retime import FACTOR_RANGE

        lo, hi = FACTOR_RANGE
        if not lo <= self.min_factor <= self.max_factor <= hi:
            raise ValueError(f"CADENCE_MIN_FACTOR/CADENCE_MAX_FACTOR [{self.min_factor:g}, {self.max_factor:g}] "
                             f"must lie within the retime core's factor range [{lo:g}, {hi:g}]")
        if self.store_backend == "postgres" and not self.database_url:
            raise ValueError("store_backend 'postgres' needs database_url (CADENCE_DATABASE_URL)")
        return self

    @property
    def sqlite_path(self) -> Path:
        return Path(self.data_dir) / "cadence.sqlite3"
