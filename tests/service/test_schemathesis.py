"""Property-based fuzzing of the whole API from its own OpenAPI schema.

Schemathesis generates requests (JSON bodies, multipart uploads with random
"files", odd query values and headers) for every operation. The properties:
no answer is a 5xx, and every error is RFC 9457 problem+json. Bounded: a few
examples per operation, so the run stays well under a minute.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile

import pytest
import schemathesis
from hypothesis import HealthCheck, settings

from service.app import create_app
from service.settings import Settings

# schemathesis.pytest.from_fixture does not work with pytest 9 (it reads a
# private node attribute), so the schema is loaded when the module is
# collected; schemathesis runs the app's lifespan on first use.


@schemathesis.serializer("application/x-bvh")
def _bvh_body(ctx, value):
    # Raw BVH bodies (POST /v1/motions): random text, sent as UTF-8 bytes.
    return {"data": value if isinstance(value, bytes) else str(value).encode("utf-8")}


_DATA_DIR = tempfile.mkdtemp(prefix="cadence-fuzz-")
atexit.register(shutil.rmtree, _DATA_DIR, ignore_errors=True)
# workers=0: fuzzed job submissions queue and never run, so no CPU is spent on
# them, and the 429 path (small max_queued_jobs) is exercised too.
_APP = create_app(Settings(data_dir=_DATA_DIR, workers=0, max_queued_jobs=5,
                           max_upload_bytes=256 * 1024, max_frames=5_000))
schema = schemathesis.openapi.from_asgi("/openapi.json", _APP)


@pytest.mark.slow
@schema.parametrize()
@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
def test_no_server_errors_and_errors_are_problems(case):
    response = case.call()
    assert response.status_code < 500, (case.method, case.path, response.status_code, response.text[:500])
    if response.status_code >= 400:
        content_type = response.headers.get("content-type", [""])
        content_type = content_type[0] if isinstance(content_type, list) else content_type
        assert content_type.startswith("application/problem+json"), (case.method, case.path, content_type)
