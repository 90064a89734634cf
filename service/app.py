"""The app factory: ``create_app(settings=None) -> FastAPI``.

Run it with ``uvicorn --factory service.app:create_app`` (settings from the
``CADENCE_*`` environment) or build it in tests with
``create_app(Settings(data_dir=tmp_path))`` inside ``with TestClient(app)``.
There is no module-level app: everything the app holds (settings, store, job
queue) lives in ``app.state``, opened in the lifespan and closed after it.
"""

from __future__ import annotations

import logging
import os
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any, AsyncIterator

import anyio
import anyio.to_thread  # noqa: F401  (the limiter's users)
from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic import BaseModel
from pydantic.json_schema import models_json_schema
from starlette.concurrency import run_in_threadpool

from .analysis_cache import AnalysisCache, AnalysisCacheMiddleware
from .docs_ui import install_docs
from .errors import install_error_handlers
from .http_conventions import PageFiles, install_http_conventions, network_exposure_warning
from .jobs import create_queue
from .limits import BodyTimeoutMiddleware, ConcurrencyLimitMiddleware, raise_fd_limit
from .motion_input import BodyLimitMiddleware
from .routers import health, jobs, motions
from .routers import operations as operation_routes
from .schemas import MotionJSON, document_server
from .settings import Settings
from .store import open_store
from .version import __version__

__all__ = ["create_app", "API_VERSION"]

# The contract's info.version is the package's: one number to read, in
# pyproject.toml, for the code, the wheel and the API it serves.
API_VERSION = __version__
STATIC_DIR = Path(__file__).resolve().parent / "static"
log = logging.getLogger("cadence.api")


def _add_model_schemas(app: FastAPI, models: list[type[BaseModel]], settings: Settings) -> None:
    """Put models whose bodies the routes read by hand (so FastAPI never sees
    them) into ``components.schemas``, where the routes' ``$ref``s point; then
    state this server's own limits and conventions in the document
    (``service.openapi.document_server``)."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = get_openapi(title=app.title, version=app.version, description=app.description,
                             routes=app.routes, tags=app.openapi_tags)
        _, defs = models_json_schema([(m, "validation") for m in models],
                                     ref_template="#/components/schemas/{model}")
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        for name, definition in defs.get("$defs", {}).items():
            components.setdefault(name, definition)
        document_server(schema, settings)
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings if settings is not None else Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        warning = network_exposure_warning(settings.host, settings)
        if warning:
            log.warning("cadence: %s", warning)
        raise_fd_limit(settings.max_concurrent_requests)
        store = await run_in_threadpool(open_store, settings)
        app.state.compute_limiter = anyio.CapacityLimiter(settings.sync_concurrency or os.cpu_count() or 1)
        queue = None
        try:
            queue = create_queue(settings, store)
            await run_in_threadpool(queue.start)
            app.state.store = store
            app.state.queue = queue
            yield
        finally:
            app.state.queue = None
            app.state.store = None
            if queue is not None:
                await run_in_threadpool(queue.stop)
            await run_in_threadpool(store.close)

    app = FastAPI(
        title="Cadence",
        version=API_VERSION,
        description=(
            "Change how long a motion lasts without changing what the motion is: BVH/JSON motion "
            "analysis (cycles, LCT, harmonics), retiming and filters. Errors are RFC 9457 "
            "application/problem+json."
        ),
        lifespan=lifespan,
        # /docs is served from local files (service.docs_ui): the default loads a CDN.
        docs_url=None,
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.store = None
    app.state.queue = None
    # Per app, never per module: two apps in one process keep their own plans.
    app.state.analysis_cache = AnalysisCache(int(settings.analysis_cache_mb * 1024 * 1024))
    install_error_handlers(app)
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_upload_bytes)
    app.add_middleware(BodyTimeoutMiddleware, timeout_s=settings.body_timeout_s)
    # HEAD, gzip, API keys and CORS, outside the body limit (service.http_conventions).
    install_http_conventions(app, settings)
    app.add_middleware(AnalysisCacheMiddleware, cache=app.state.analysis_cache)
    # Outermost: a request past the cap is answered before anything reads it.
    app.add_middleware(ConcurrencyLimitMiddleware, max_requests=settings.max_concurrent_requests)

    app.include_router(health.router)
    app.include_router(motions.router)
    app.include_router(operation_routes.router)
    app.include_router(jobs.router)

    _add_model_schemas(app, [MotionJSON, jobs.JobSubmit, *operation_routes.body_models()], settings)
    install_docs(app)

    # The web page (package data), after every API route so it never shadows one;
    # it also answers what no route took: 405 with the path's Allow, or 404.
    app.mount("/", PageFiles(router=app.router, directory=STATIC_DIR, html=True), name="web")
    return app
