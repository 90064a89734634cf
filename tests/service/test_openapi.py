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


def _retime_contract(schema, media):
    """A validator for a /v1/retime body as the contract states it (``media``:
    "json", the RetimeParams component; "form", the multipart form)."""
    import jsonschema_rs  # schemathesis's own validator (the test extra)

    if media == "json":
        root = {"$ref": "#/components/schemas/RetimeParams", "components": schema["components"]}
    else:
        root = schema["paths"]["/v1/retime"]["post"]["requestBody"]["content"]["multipart/form-data"]["schema"]
    return jsonschema_rs.Draft202012Validator(root)


def test_the_contract_states_the_servers_factor_range_for_each_mode_and_frame_limits(tmp_path):
    from service.app import create_app
    from service.settings import Settings

    for settings in (Settings(data_dir=tmp_path), Settings(data_dir=tmp_path, min_factor=0.5, max_factor=4.0,
                                                           max_frames=5_000)):
        schema = create_app(settings).openapi()
        json_props = schema["components"]["schemas"]["RetimeParams"]["properties"]
        assert json_props["frames"]["anyOf"][0]["maximum"] == settings.max_frames
        lo, hi = settings.min_factor, settings.max_factor
        contract = _retime_contract(schema, "json")
        for loop, factor, stated in ((False, lo, True), (False, hi, True), (False, lo * 0.99, False),
                                     (False, hi * 1.01, False), (True, lo * 0.5, True), (True, hi, True),
                                     (True, hi * 1.01, False), (True, 0.0, False)):
            assert contract.is_valid({"factor": factor, "loop": loop}) == stated, (factor, loop, lo)
        # loop left out is an open retime (its default is false)
        assert not contract.is_valid({"factor": lo * 0.99}) and contract.is_valid({"factor": lo})
        # The multipart form states the loop's range, and the open one in words
        # (schemathesis cannot fuzz a form with a file under a conditional).
        form = _retime_contract(schema, "form")
        for loop, factor, stated in ((True, lo * 0.5, True), (True, hi, True), (True, hi * 1.01, False),
                                     (False, 0.0, False)):
            assert form.is_valid({"file": "HIERARCHY", "factor": factor, "loop": loop}) == stated, (factor, loop)
        form_factor = schema["paths"]["/v1/retime"]["post"]["requestBody"]["content"]["multipart/form-data"][
            "schema"]["properties"]["factor"]
        assert f"open retime takes [{lo:g}, {hi:g}]" in form_factor["description"]


def test_the_server_takes_exactly_the_factors_the_contract_states(client):
    from tests.service.conftest import walk_motion
    from motioncore import motion_to_json

    schema = client.get("/openapi.json").json()
    contract = _retime_contract(schema, "json")
    factor = schema["components"]["schemas"]["RetimeParams"]["properties"]["factor"]["anyOf"][0]
    low, high = schema["components"]["schemas"]["RetimeParams"]["else"]["properties"]["factor"]["minimum"], \
        factor["maximum"]
    open_motion = motion_to_json(walk_motion(60))
    for value, ok in ((low, True), (high, True), (low * 0.99, False), (high * 1.01, False)):
        assert contract.is_valid({"factor": value, "method": "resample"}) == ok, value
        r = client.post("/v1/retime", json={"motion": open_motion, "factor": value, "method": "resample"})
        assert (r.status_code == 200) == ok, (value, r.status_code, r.text[:200])
    # A loop of 2 of a 20-cycle walk's strides: under the open minimum, stated and taken.
    long_walk = walk_motion(600)
    loop = {"factor": 60 / 600, "loop": True}
    assert loop["factor"] < low and contract.is_valid(loop)
    r = client.post("/v1/retime", json={"motion": motion_to_json(long_walk), **loop})
    assert r.status_code == 200, r.text[:300]
    assert len(r.json()["motion"]["data"][0]) == 60
    assert not contract.is_valid({"factor": high * 1.01, "loop": True})
    r = client.post("/v1/retime", json={"motion": motion_to_json(long_walk), "factor": high * 1.01, "loop": True})
    assert r.status_code == 422, r.text[:300]


def test_every_202_declares_location_and_the_version_is_the_packages():
    from importlib.metadata import version

    import service
    from service.client import __version__ as client_version

    schema = build_schema()
    assert schema["info"]["version"] == version("cadence") == service.__version__ == client_version
    accepted = [(path, method) for path, ops in schema["paths"].items() for method, op in ops.items()
                if "202" in op["responses"]]
    assert len(accepted) >= 7  # the six operations, POST /v1/jobs, DELETE /v1/jobs/{id}
    for path, method in accepted:
        assert "Location" in schema["paths"][path][method]["responses"]["202"]["headers"], (method, path)


def test_the_bearer_key_is_declared_optional_on_v1_only():
    schema = build_schema()
    assert schema["components"]["securitySchemes"]["apiKey"] == {**schema["components"]["securitySchemes"]["apiKey"],
                                                                 "type": "http", "scheme": "bearer"}
    for path, ops in schema["paths"].items():
        for op in ops.values():
            if path.startswith("/v1/"):
                assert op["security"] == [{}, {"apiKey": []}] and "401" in op["responses"]
            else:
                assert "security" not in op


def _swagger_prefill(form_schema):
    """What Swagger UI's "Try it out" sends for a form as prefilled: each field's
    example (else its default), empty fields left out (as Swagger does)."""
    values = {}
    for name, prop in form_schema["properties"].items():
        if prop.get("format") == "binary":
            continue
        assert "anyOf" not in prop and prop.get("type") != "object", (name, prop)  # Swagger fills 0 / additionalProp1
        value = prop.get("example", prop.get("default", ""))
        if value != "":
            values[name] = str(value).lower() if isinstance(value, bool) else str(value)
    return values


def test_a_default_try_of_every_multipart_operation_is_not_a_422(client):
    from motioncore import format_bvh
    from tests.service.conftest import walk_motion

    schema = client.get("/openapi.json").json()
    bvh = format_bvh(walk_motion(120)).encode()
    for path in ("/v1/cycles", "/v1/lct", "/v1/harmonics", "/v1/retime", "/v1/filter"):
        form = schema["paths"][path]["post"]["requestBody"]["content"]["multipart/form-data"]["schema"]
        sent = _swagger_prefill(form)
        r = client.post(path, files={"file": ("walk.bvh", bvh, "application/x-bvh")}, data=sent)
        assert r.status_code == 200, (path, sent, r.text[:300])
    retime_form = schema["paths"]["/v1/retime"]["post"]["requestBody"]["content"]["multipart/form-data"]["schema"]
    assert set(_swagger_prefill(retime_form)) & {"factor", "frames", "duration_s"} == {"factor"}
