"""The committed contract (openapi/openapi.json) is the app's generated schema."""

from __future__ import annotations

import json

from service.openapi import DEFAULT_PATH, build_schema, render


def test_committed_openapi_matches_the_app():
    assert DEFAULT_PATH.is_file(), "openapi/openapi.json is missing: run python -m service.openapi"
    committed = json.loads(DEFAULT_PATH.read_text(encoding="utf-8"))
    generated = json.loads(render(build_schema()))
    assert committed == generated, "openapi/openapi.json is stale: run python -m service.openapi"


def test_every_operation_has_a_stable_id_and_v1_paths():
    schema = build_schema()
    ids = []
    for path, methods in schema["paths"].items():
        assert path.startswith("/v1/") or path in ("/healthz", "/readyz"), path
        for method, operation in methods.items():
            assert "operationId" in operation, (method, path)
            ids.append(operation["operationId"])
    assert len(ids) == len(set(ids))
    assert {"uploadMotion", "listMotions", "getMotion", "deleteMotion", "cycles", "lct", "lctInverse",
            "harmonics", "healthz", "readyz"} <= set(ids)


def test_operation_bodies_document_json_and_multipart():
    schema = build_schema()
    body = schema["paths"]["/v1/cycles"]["post"]["requestBody"]["content"]
    assert set(body) == {"application/json", "multipart/form-data"}
    ref = body["application/json"]["schema"]["$ref"].rsplit("/", 1)[1]
    assert ref in schema["components"]["schemas"]
    assert "file" in body["multipart/form-data"]["schema"]["properties"]


def test_docs_page_is_served_from_local_files(tmp_path):
    from fastapi.testclient import TestClient

    from service.app import create_app
    from service.settings import Settings

    with TestClient(create_app(Settings(data_dir=tmp_path))) as client:
        page = client.get("/docs")
        assert page.status_code == 200
        assert "text/html" in page.headers["content-type"]
        assert "cdn." not in page.text and "https://" not in page.text.split("<body>")[0]
        for asset in ("swagger-ui-bundle.js", "swagger-ui.css"):
            assert f"/docs/assets/{asset}" in page.text
            got = client.get(f"/docs/assets/{asset}")
            assert got.status_code == 200 and len(got.content) > 10_000
        assert client.get("/redoc").status_code == 404  # ReDoc needs a CDN: off
