"""Pydantic models of the API's bodies (they make the OpenAPI contract).

The motion's JSON form is motioncore's (``motioncore/motion_json.py``):
channel-major ``data`` [n_channels][n_frames]. Endpoints validate motions with
``motion_from_json`` (clearer messages, NumPy speed); ``MotionJSON`` is here so
the schema documents the form and job params can carry it.
"""

from __future__ import annotations

from typing import Any, Literal

import orjson
from pydantic import BaseModel, ConfigDict, Field

from .settings import Settings

__all__ = [
    "Health",
    "Ready",
    "JointJSON",
    "SkeletonJSON",
    "MotionJSON",
    "SkeletonSummary",
    "MotionAnalysis",
    "MotionSummary",
    "MotionList",
    "JobAccepted",
    "EXAMPLE_MOTION",
    "motion_upload_body",
    "operation_body",
    "document_server",
    "BEARER_SCHEME",
]


class Health(BaseModel):
    status: Literal["ok"]


class Ready(BaseModel):
    status: Literal["ready"]
    store: str
    queue: str | None


class JointJSON(BaseModel):
    model_config = ConfigDict(extra="allow")
    name: str
    parent: str | None = None
    offset: list[float] = Field(min_length=3, max_length=3)
    channels: list[str]
    end_site: list[float] | None = None


class SkeletonJSON(BaseModel):
    model_config = ConfigDict(extra="allow")
    joints: list[JointJSON]


def _example_motion() -> dict[str, Any]:
    """Two rotation channels, two 16-frame cycles: small, valid, cyclic."""
    import math

    n, period = 32, 16
    return {
        "fps": 30.0,
        "channels": ["Hips.Zrotation", "Hips.Xrotation"],
        "data": [[round(20 * math.sin(2 * math.pi * t / period), 3) for t in range(n)],
                 [round(10 * math.cos(2 * math.pi * t / period), 3) for t in range(n)]],
    }


EXAMPLE_MOTION = _example_motion()


class MotionJSON(BaseModel):
    """A motion: ``data[i][t]`` is channel ``channels[i]`` at frame ``t``."""

    model_config = ConfigDict(extra="allow", json_schema_extra={"examples": [EXAMPLE_MOTION]})
    fps: float = Field(gt=0, description="Frames per second.")
    frame_time: float | None = Field(None, gt=0, description="Seconds per frame, exact (fps is rounded); "
                                     "when both are given they must agree (relative 1e-4), else 422.")
    channels: list[str] = Field(min_length=1, description='Channel names, "<Joint>.<Xrotation|...>".')
    data: list[list[float]] = Field(min_length=1, description="n_channels rows of n_frames values.")
    skeleton: SkeletonJSON | None = Field(None, description="Lets the motion go back to BVH.")


class SkeletonSummary(BaseModel):
    n_joints: int
    n_end_sites: int
    roots: list[str]
    joints: list[str]


class MotionAnalysis(BaseModel):
    """What ``POST /v1/motions?analyse=true`` built (``service.analysis_cache``)."""

    method: str = Field(description="The retime method the plan serves ('auto', no groups).")
    kept: bool = Field(description="Kept for later retimes of this motion (any length, stored or inline).")
    plan_bytes: int | None = Field(description="The plan's arrays, bytes (None: not built).")
    reason: str | None = Field(None, description="Why the plan was not kept.")


class MotionSummary(BaseModel):
    id: str = Field(description="Content-addressed id (hash of the canonical motion).")
    n_channels: int
    n_frames: int
    fps: float
    frame_time: float
    duration_s: float
    channels: list[str]
    skeleton: SkeletonSummary | None
    name: str | None = Field(
        None, description="What the motion is listed by: the uploaded file's name, or the upload's "
                          "'name' parameter; kept from the first upload of the same motion (the id "
                          "hashes the motion, not its name). None when neither was given.")
    warnings: list[str] = Field(
        default_factory=list,
        description="On upload only: what the parser warned about (e.g. a BVH 'Frames:' count "
                    "that disagrees with the rows; the rows win). Not stored.")
    holder: str | None = Field(
        None, description="On upload only: the holder this upload holds the motion for (its 'holder' "
                          "parameter, or a name of its own); give it to POST /v1/motions/{id}/release.")
    analysis: MotionAnalysis | None = Field(
        None, description="On upload with ?analyse=true only: the retime analysis built and kept.")


class MotionList(BaseModel):
    items: list[MotionSummary]
    total: int
    limit: int
    offset: int


class JobAccepted(BaseModel):
    """The 202 answer to ``Prefer: respond-async``; poll ``Location``."""

    model_config = ConfigDict(extra="allow")
    id: str
    operation: str
    status: str
    progress: float = 0.0


def _ref(model: type[BaseModel]) -> dict[str, str]:
    return {"$ref": f"#/components/schemas/{model.__name__}"}


def motion_upload_body() -> dict[str, Any]:
    """OpenAPI requestBody of POST /v1/motions (read by hand: three media types)."""
    return {
        "required": True,
        "content": {
            "application/json": {"schema": _ref(MotionJSON)},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {"file": {"type": "string", "format": "binary",
                                            "description": "A BVH file, or the JSON form."}},
                    "required": ["file"],
                }
            },
            "application/x-bvh": {"schema": {"type": "string"}},
        },
    }


_FILE_PART = {"type": "string", "format": "binary", "description": "A BVH file, or the JSON form."}


def _form_property(prop: dict[str, Any], example: Any) -> dict[str, Any]:
    """One multipart form field: the JSON property as a form can send it.

    A form has no null: an optional field is a field left empty (the server
    ignores empty fields), so the ``anyOf [X, null]`` becomes X. Objects and
    arrays travel as JSON text (no contentMediaType: Swagger UI would draw a file input). ``example`` is what Swagger UI's "Try it out"
    prefills: the model's own example value, the default when there is one,
    else empty (so a default try sends only what the model's example sends;
    Swagger would otherwise fill every number with 0 and every object with
    ``additionalProp1``).
    """
    value = _value_schema(prop)
    field = {k: v for k, v in value.items() if k not in ("title",)}
    if "description" in prop:
        field["description"] = prop["description"]
    if "default" in prop and prop["default"] is not None:
        field["default"] = prop["default"]
    if field.get("type") in ("object", "array") or "$ref" in field or "additionalProperties" in field:
        shape = "object" if field.get("type") != "array" else "array"
        field = {"type": "string",
                 "description": f"{prop.get('description', '')} (a JSON {shape}, as text)".strip()}
        example = None if example is None else orjson.dumps(example).decode()
    if example is not None:
        field["example"] = example
    elif "default" not in field:
        field["example"] = ""
    return field


def operation_body(params_model: type[BaseModel], *, takes_motion: bool = True) -> dict[str, Any]:
    """OpenAPI requestBody of an operation: its params as JSON (with ``motion`` or
    ``motion_id``), or as a multipart form with a ``file`` part (required for an
    operation on a motion; an operation without one, ``lct_inverse``, has none)."""
    schema = params_model.model_json_schema(ref_template="#/components/schemas/{model}")
    examples = schema.get("examples") or [{}]
    example = {k: v for k, v in examples[0].items() if k not in ("motion", "motion_id")}
    props = {k: v for k, v in schema.get("properties", {}).items() if k not in ("motion", "motion_id")}
    form_props = {k: _form_property(v, example.get(k)) for k, v in props.items()}
    form: dict[str, Any] = {"type": "object", "properties": form_props}
    if takes_motion:
        form["properties"] = {"file": _FILE_PART, **form_props}
        form["required"] = ["file"]
    else:
        form["required"] = [k for k in schema.get("required", ()) if k in form_props]
    return {
        "required": True,
        "content": {
            "application/json": {"schema": _ref(params_model)},
            "multipart/form-data": {"schema": form},
        },
    }


# -- what the server states about itself in its OpenAPI document ---------------------

BEARER_SCHEME = "apiKey"
_PROBLEM = {"application/problem+json": {"schema": {"type": "object"}}}


def _value_schema(prop: dict[str, Any]) -> dict[str, Any]:
    """The non-null branch of an ``anyOf: [X, null]`` property (or the property itself)."""
    for branch in prop.get("anyOf", ()):
        if branch.get("type") != "null":
            return branch
    return prop


def _set_range(prop: dict[str, Any] | None, minimum: float | None, maximum: float) -> None:
    if prop is None:
        return
    value = _value_schema(prop)
    if minimum is not None:
        value.pop("exclusiveMinimum", None)
        value["minimum"] = minimum
    value["maximum"] = maximum


def _state_factor_ranges(form: dict[str, Any], settings: Settings, *, conditional: bool) -> None:
    """The factors the server takes, per mode (``service.operations._check_retime``):
    a loop any factor > 0 up to ``max_factor`` (its cycles' pace is checked on the
    motion, which no schema can say); an open retime ``[min_factor, max_factor]``.
    JSON Schema only narrows, so ``factor`` states the loop's range and, with
    ``conditional``, an ``if``/``else`` narrows it when ``loop`` is not ``true``.
    The multipart form says the open range in words only: schemathesis (4.32)
    cannot generate a form with a binary part under a conditional."""
    factor = form.get("properties", {}).get("factor")
    if factor is None:
        return
    _set_range(factor, None, settings.max_factor)
    _value_schema(factor).pop("minimum", None)
    _value_schema(factor)["exclusiveMinimum"] = 0
    factor["description"] = (
        f"Output length / input length. An open retime takes [{settings.min_factor:g}, {settings.max_factor:g}] "
        f"(CADENCE_MIN_FACTOR/CADENCE_MAX_FACTOR); a loop, built of whole cycles, takes any factor up to "
        f"{settings.max_factor:g} whose cycles keep 0.8-1.25x the input's pace, else a 422 names the lengths "
        f"that fit.")
    if conditional:
        form["if"] = {"properties": {"loop": {"const": True}}, "required": ["loop"]}
        form["else"] = {"properties": {"factor": {"minimum": settings.min_factor}}}


def document_server(schema: dict[str, Any], settings: Settings) -> dict[str, Any]:
    """State ``settings``' limits and the service's conventions in ``schema`` (in place).

    The params models validate wide bounds (a sanity check); the limits this
    server enforces (``CADENCE_MIN_FACTOR``/``CADENCE_MAX_FACTOR`` for an open
    retime, ``CADENCE_MAX_FRAMES``: 422 past them) are settings, so the
    document takes them from ``settings``. Every 202 declares its
    ``Location``, and every ``/v1`` operation the optional bearer key.
    """
    retime_forms = [schema.get("components", {}).get("schemas", {}).get("RetimeParams", {})]
    body = schema.get("paths", {}).get("/v1/retime", {}).get("post", {}).get("requestBody", {})
    retime_forms += [media.get("schema", {}) for media in body.get("content", {}).values() if "$ref" not in
                     media.get("schema", {})]
    for form in retime_forms:
        _state_factor_ranges(form, settings, conditional="file" not in form.get("properties", {}))
        _set_range(form.get("properties", {}).get("frames"), None, settings.max_frames)

    schema.setdefault("components", {}).setdefault("securitySchemes", {})[BEARER_SCHEME] = {
        "type": "http", "scheme": "bearer",
        "description": "Only when the server sets CADENCE_API_KEYS: then every /v1 call needs "
                       "`Authorization: Bearer <key>` (401 without). /healthz, /readyz, the page and "
                       "/docs stay open."}
    for path, operations in schema.get("paths", {}).items():
        for operation in operations.values():
            responses = operation.setdefault("responses", {})
            if "202" in responses:
                headers = responses["202"].setdefault("headers", {})
                headers.setdefault("Location", {"description": "The job to poll: /v1/jobs/{id}.",
                                                "schema": {"type": "string"}})
            if path.startswith("/v1/"):
                # Anonymous ({}) or a bearer key: the key is optional in this contract.
                operation["security"] = [{}, {BEARER_SCHEME: []}]
                responses.setdefault("401", {"description": "An API key is needed (CADENCE_API_KEYS is "
                                                            "set) and none, or a wrong one, was sent",
                                             "content": _PROBLEM})
    return schema
