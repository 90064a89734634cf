"""Request-scoped access to the app's settings, store and job queue.

All three live in ``request.app.state`` (set by the lifespan in
``service.app``), so two apps in one process (tests) never share them.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from .analysis_cache import AnalysisCache
from .errors import ProblemException
from .jobs.base import JobQueue
from .settings import Settings
from .store.base import Store

__all__ = ["get_settings", "get_store", "get_queue", "get_analysis_cache", "SettingsDep", "StoreDep", "QueueDep",
           "AnalysisCacheDep"]


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_store(request: Request) -> Store:
    store = getattr(request.app.state, "store", None)
    if store is None:  # only outside the lifespan (an app used without `with TestClient(...)`)
        raise ProblemException(503, "Store not open", "The service is starting or stopping; retry shortly.")
    return store


def get_queue(request: Request) -> JobQueue:
    queue = getattr(request.app.state, "queue", None)
    if queue is None:
        raise ProblemException(
            503, "Job queue unavailable", "This server runs no job queue; call the operation without Prefer: respond-async."
        )
    return queue


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[Store, Depends(get_store)]
QueueDep = Annotated[JobQueue, Depends(get_queue)]


def get_analysis_cache(request: Request) -> AnalysisCache:
    """The app's analysis plan cache (``service.analysis_cache``), made by the factory."""
    return request.app.state.analysis_cache


AnalysisCacheDep = Annotated[AnalysisCache, Depends(get_analysis_cache)]
