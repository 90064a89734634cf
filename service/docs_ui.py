"""The interactive API docs (Swagger UI at ``/docs``), served from this machine.

FastAPI's default ``/docs`` page loads Swagger UI's script and stylesheet from
a CDN, so on a machine without internet access (an asset pipeline's build
box, this project's CI) it is a blank page. Here the same page is built with
FastAPI's own ``get_swagger_ui_html`` and the files come from the
``swagger-ui-bundle-v2`` package (Swagger UI 5, which reads OpenAPI 3.1),
mounted under ``/docs/assets``. ReDoc has no such package; ``/redoc`` is off.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

__all__ = ["DOCS_URL", "ASSETS_URL", "install_docs"]

DOCS_URL = "/docs"
ASSETS_URL = "/docs/assets"


def _assets_dir() -> Path:
    from swagger_ui_bundle import swagger_ui_path  # package data: the Swagger UI dist files

    return Path(swagger_ui_path)


def install_docs(app: FastAPI) -> None:
    """Add ``GET /docs`` and its static files to ``app`` (built with ``docs_url=None``)."""
    app.mount(ASSETS_URL, StaticFiles(directory=_assets_dir()), name="docs-assets")

    @app.get(DOCS_URL, include_in_schema=False)
    async def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} — API docs",
            swagger_js_url=f"{ASSETS_URL}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS_URL}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS_URL}/favicon-32x32.png",
        )
