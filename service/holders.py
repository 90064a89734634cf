"""Holder names the API gives, as ``Store.release_motion`` reads them.

Imports nothing: the ``cadence batch --url`` path (service/cli.py), which must
not load the core, spells the rule with the same function as the server's
runner (service/jobs/runner.py).
"""

from __future__ import annotations

__all__ = ["job_holder"]


def job_holder(job_id: str) -> str:
    """The holder a batch job holds its stored outputs for (``Store.release_motion``):
    ``job:<job id>``, the same for every run of the job, so a re-run (its lease
    expired) adds no hold. The batch result does not name it: the same work
    gives the same result."""
    return f"job:{job_id}"
