"""Property-based fuzzing of the whole API from its own OpenAPI schema.

Schemathesis generates requests (JSON bodies, multipart uploads with random
"files", odd query values and headers) for every operation and runs EVERY
check it has (``case.call_and_validate()``: no 5xx, status codes the schema
documents, response bodies and headers that conform to it, documented
content types, schema-invalid data refused, schema-valid data accepted, ...),
minus those named in ``EXCLUDED_CHECKS`` and ``BODY_SEMANTICS_CHECKS`` with
their reasons; plus ours:
every error is RFC 9457 problem+json.

CI runs a fixed seed (``derandomize``) and a bounded example budget per
operation (``CADENCE_FUZZ_EXAMPLES``, 12 by default); ``bench/fuzz.py`` runs
the same test longer with random seeds, and a BVH fuzz with the inputs that
found issue 15.
"""

from __future__ import annotations

import atexit
import os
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

#: Examples per operation (CI: the default; bench/fuzz.py sets more).
MAX_EXAMPLES = int(os.environ.get("CADENCE_FUZZ_EXAMPLES", "12"))
#: False (bench/fuzz.py): hypothesis draws a new random seed each run.
DERANDOMIZE = os.environ.get("CADENCE_FUZZ_RANDOM", "") == ""

# Left out, with its reason: ST205 reads Allow per documented path, but a
# request path can match two routes: /v1/jobs/operations is GET's own route and
# also /v1/jobs/{id}, whose DELETE routes it (to a 404 for that id), so the
# server's "Allow: GET, HEAD, DELETE" is what it really routes. ST204 (405 for
# an undeclared method) runs.
EXCLUDED_CHECKS = [
    schemathesis.checks.allow_header_conformance,
]


# Schema-valid data must be accepted (ST202) everywhere but in POST bodies: a
# multipart "file" is any bytes to the schema, but must be BVH or the JSON
# form, and a motion must hold 16 frames for harmonics, a cycle for lct...:
# rules no JSON Schema can say, answered 422 by design. GET/DELETE parameters
# are fully described by the schema, so the check runs there.
BODY_SEMANTICS_CHECKS = [schemathesis.checks.positive_data_acceptance]


def _is_problem(response) -> bool:
    content_type = response.headers.get("content-type", [""])
    content_type = content_type[0] if isinstance(content_type, list) else content_type
    return content_type.startswith("application/problem+json")


@pytest.mark.slow
@schema.parametrize()
@settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=DERANDOMIZE,
          suppress_health_check=list(HealthCheck))
def test_every_check_and_errors_are_problems(case):
    excluded = EXCLUDED_CHECKS + (BODY_SEMANTICS_CHECKS if case.method.upper() == "POST" else [])
    response = case.call_and_validate(excluded_checks=excluded)
    if response.status_code >= 400:
        assert _is_problem(response), (case.method, case.path, response.status_code, response.headers)
