"""Pydantic models of the API's bodies (they make the OpenAPI contract).

The motion's JSON form is motioncore's (``motioncore/motion_json.py``):
channel-major ``data`` [n_channels][n_frames]. Endpoints validate motions with
``motion_from_json`` (clearer messages, NumPy speed); ``MotionJSON`` is here so
the schema documents the form and job params can carry it.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = [
    "Health",
    "Ready",
    "JointJSON",
    "SkeletonJSON",
    "MotionJSON",
    "SkeletonSummary",
    "MotionSummary",
    "MotionList",
    "JobAccepted",
    "EXAMPLE_MOTION",
    "motion_upload_body",
    "operation_body",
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
    frame_time: float | None = Field(None, gt=0, description="Seconds per frame; wins over fps when given.")
    channels: list[str] = Field(min_length=1, description='Channel names, "<Joint>.<Xrotation|...>".')
    data: list[list[float]] = Field(min_length=1, description="n_channels rows of n_frames values.")
    skeleton: SkeletonJSON | None = Field(None, description="Lets the motion go back to BVH.")


class SkeletonSummary(BaseModel):
    n_joints: int
    n_end_sites: int
    roots: list[str]
    joints: list[str]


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


def operation_body(params_model: type[BaseModel]) -> dict[str, Any]:
    """OpenAPI requestBody of an operation: its params as JSON (with ``motion`` or
    ``motion_id``), or as a multipart form with a ``file`` part."""
    schema = params_model.model_json_schema(ref_template="#/components/schemas/{model}")
    props = {k: v for k, v in schema.get("properties", {}).items() if k not in ("motion", "motion_id")}
    form_props = {"file": {"type": "string", "format": "binary", "description": "A BVH file, or the JSON form."},
                  **props}
    return {
        "required": True,
        "content": {
            "application/json": {"schema": _ref(params_model)},
            "multipart/form-data": {"schema": {"type": "object", "properties": form_props, "required": ["file"]}},
        },
    }
