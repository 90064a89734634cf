"""The client's types hold under ``mypy --strict``: the module itself, and what a
caller gets back from each overload (issue 14: typed results, Literal methods)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mypy", reason="mypy is in the test extra: pip install -e '.[test]'")

ROOT = Path(__file__).resolve().parents[2]

USAGE = '''
from service.client import CadenceClient

c = CadenceClient()
reveal_type(c.retime(motion_id="x", factor=2.0))
reveal_type(c.retime(motion_id="x", factor=2.0, accept="bvh"))
reveal_type(c.retime(motion_id="x", factor=2.0, respond_async=True))
reveal_type(c.get_motion("x", accept="bvh"))
reveal_type(c.wait_for_job("j")["status"])
reveal_type(c.list_jobs()["items"][0]["progress"])
reveal_type(c.get_job_result("j", operation="retime"))
reveal_type(c.get_job_result("j", operation="batch")["items"][0]["ok"])
reveal_type(c.get_job_result("j", operation="filter", accept="bvh"))
reveal_type(c.get_job_result("j"))
c.retime(motion_id="x", factor=2.0, method="fastest")
c.upload_motion("walk.bvh")["nope"]
c.list_jobs(status="done")
c.get_job_result("j", operation="cycles", accept="bvh")
'''


def test_client_is_strictly_typed_and_its_overloads_say_what_comes_back(tmp_path: Path) -> None:
    usage = tmp_path / "usage.py"
    usage.write_text(USAGE)
    run = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--follow-imports=silent", "--no-error-summary",
                          "--cache-dir", str(tmp_path / "cache"), "service/client.py", str(usage)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    lines = run.stdout.splitlines()
    client_errors = [line for line in lines if line.startswith("service/client.py")]
    assert not client_errors, "\n".join(client_errors)
    revealed = [line.split("Revealed type is ", 1)[1] for line in lines if "Revealed type is" in line]
    assert revealed[0].startswith('"TypedDict(service.client.RetimeResult')
    assert revealed[1] == revealed[3] == '"str"'
    assert revealed[2].startswith('"TypedDict(service.client.Job')
    assert "Literal['succeeded']" in revealed[4]
    assert revealed[5] in ('"float"', '"builtins.float"')
    # A job's result, typed by what the job ran (the union JobResult without it).
    assert revealed[6].startswith('"TypedDict(service.client.RetimeResult')
    assert revealed[7] in ('"bool"', '"builtins.bool"') and revealed[8] == '"str"'
    assert all(f"service.client.{name}" in revealed[9] for name in
               ("CyclesResult", "LctResult", "HarmonicsResult", "RetimeResult", "MotionResult", "BatchResult"))
    errors = [line for line in lines if ": error:" in line]
    assert len(errors) == 4, "\n".join(lines)
    assert "retime" in errors[0] and "nope" in errors[1] and "list_jobs" in errors[2]
    assert "get_job_result" in errors[3]  # a cycles result has no BVH form


def test_a_users_mypy_checks_the_client_without_reading_the_core(tmp_path: Path) -> None:
    """Without ``--follow-imports=silent`` (a user's default), mypy reads what the
    client imports: it must not be the core (no ``py.typed``, 79 errors in 22
    files before; h-user11 defect 2). A ``motioncore.Motion`` still type-checks
    as a ``motion=`` argument, by its shape."""
    usage = tmp_path / "usage.py"
    usage.write_text("from service.client import CadenceClient\n"
                     "reveal_type(CadenceClient().upload_motion('walk.bvh')['id'])\n")
    run = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-error-summary",
                          "--cache-dir", str(tmp_path / "cache"), str(usage)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    lines = run.stdout.splitlines()
    assert [line for line in lines if not line.startswith(str(usage))] == [], "\n".join(lines)
    assert 'Revealed type is "builtins.str"' in run.stdout or 'Revealed type is "str"' in run.stdout

    usage.write_text("from motioncore import Motion\nfrom service.client import CadenceClient\n"
                     "def f(m: Motion) -> None:\n    CadenceClient().retime(motion=m, factor=2.0)\n")
    run = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--follow-imports=silent", "--no-error-summary",
                          "--cache-dir", str(tmp_path / "cache"), str(usage)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert run.stdout.strip() == "", run.stdout
    assert run.returncode == 0, run.stderr  # mypy itself ran (a crash prints to stderr only)
