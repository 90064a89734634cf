"""``cadence worker``: a Celery worker that runs Cadence jobs from the shared store.

Settings come from the same pydantic ``Settings`` as the API (environment
``CADENCE_*``): ``CADENCE_BROKER_URL`` (Redis), ``CADENCE_STORE_BACKEND=postgres``
and ``CADENCE_DATABASE_URL``. Start as many workers, on as many machines, as
you like; each runs ``service.jobs.runner.run_job`` for the job ids it takes
from the broker, and a lease reaper that re-queues the jobs of workers that died.

Pool: one process running one job at a time (``--concurrency 1``, the default
on a 1–2 core machine) uses Celery's ``solo`` pool — the worker process *is* the
job process, nothing to fork. More uses ``prefork`` children; each opens its own
store connections after the fork.

``python -m service.worker --concurrency 2`` does the same as ``cadence worker``.

``app`` (module attribute) exists only for Celery's own command line, e.g.
``celery -A service.worker inspect active`` or ``... purge``: ``celery -A``
needs a module attribute and cannot call a factory. It is built lazily on first
access (PEP 562 ``__getattr__``), so importing this module does no work and
holds no singleton.
"""

from __future__ import annotations

import argparse
import logging
import os
import socket
from typing import TYPE_CHECKING, Any, Sequence

if TYPE_CHECKING:
    from service.settings import Settings

__all__ = ["main", "worker_argv"]

log = logging.getLogger("cadence.worker")


def _default_concurrency() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def worker_argv(
    *,
    concurrency: int,
    loglevel: str = "info",
    pool: str | None = None,
    hostname: str | None = None,
    extra: Sequence[str] = (),
) -> list[str]:
    """The ``celery worker`` arguments ``main`` runs with."""
    from service.jobs.celery_backend import QUEUE_NAME

    pool = pool or ("solo" if concurrency == 1 else "prefork")
    return [
        "worker",
        f"--loglevel={loglevel.upper()}",
        f"--concurrency={concurrency}",
        f"--pool={pool}",
        f"--queues={QUEUE_NAME}",
        f"--hostname={hostname or f'cadence-{os.getpid()}@{socket.gethostname()}'}",
        # No gossip/mingle/worker events: workers share nothing but the broker and
        # the store, and mingle alone costs a second at every start.
        "--without-gossip",
        "--without-mingle",
        "--without-heartbeat",
        *extra,
    ]


def main(
    concurrency: int | None = None,
    loglevel: str = "info",
    argv: Sequence[str] | None = None,
    *,
    pool: str | None = None,
    hostname: str | None = None,
    settings: Settings | None = None,
) -> None:
    """Run a Celery worker in this process until it is stopped (SIGTERM: warm shutdown).

    ``argv`` are extra ``celery worker`` options (e.g. ``["--pool=prefork"]``);
    given after ours, they win.
    """
    from celery import signals

    from service.jobs.celery_backend import LeaseReaper, _sender, create_celery_app, lease_s_of

    if settings is None:
        from service.settings import Settings

        settings = Settings()
    if settings.store_backend != "postgres":
        log.warning("cadence worker on store_backend=%r: workers on other machines cannot share it; "
                    "scale-out needs store_backend=postgres", settings.store_backend)
    logging.basicConfig(level=loglevel.upper(), format="%(asctime)s %(process)d %(name)s %(levelname)s %(message)s")
    app = create_celery_app(settings)
    lease_s = lease_s_of(settings)
    reaper = LeaseReaper(
        app.cadence_stores.get,  # type: ignore[attr-defined]
        _sender(app),
        interval_s=lease_s / 2.0,
        max_attempts=settings.job_max_attempts,
        retention_s=settings.retention_s,
    )

    def on_ready(**_: Any) -> None:  # in the main worker process, once it consumes
        reaper.start()

    def on_shutdown(**_: Any) -> None:
        reaper.stop()
        app.cadence_stores.close()  # type: ignore[attr-defined]

    # weak=False: the closures live only here; a weak reference would drop them at once.
    signals.worker_ready.connect(on_ready, weak=False)
    signals.worker_shutdown.connect(on_shutdown, weak=False)
    n = int(concurrency) if concurrency else _default_concurrency()
    app.worker_main(worker_argv(concurrency=n, loglevel=loglevel, pool=pool, hostname=hostname,
                                extra=list(argv or ())))


def __getattr__(name: str) -> Any:
    if name == "app":
        from service.jobs.celery_backend import create_celery_app
        from service.settings import Settings

        return create_celery_app(Settings())
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _cli(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m service.worker", description=__doc__.split("\n\n")[0])
    parser.add_argument("--concurrency", "-c", type=int, default=None, help="job processes (default: CPU count)")
    parser.add_argument("--loglevel", "-l", default="info")
    parser.add_argument("--pool", choices=["solo", "prefork", "threads"], default=None)
    parser.add_argument("--hostname", "-n", default=None)
    args, rest = parser.parse_known_args(argv)
    main(args.concurrency, args.loglevel, rest, pool=args.pool, hostname=args.hostname)


if __name__ == "__main__":
    _cli()
