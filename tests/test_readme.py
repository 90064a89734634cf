"""The README against the tree: its layout names every module, its API table every operation, every setting has its
environment variable named, and every `cadence` command line uses options that exist.

A new module, setting or CLI option fails here until the README says what it is.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import typer.main

from service.cli import app
from service.settings import Settings

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _section(title: str) -> str:
    """The text of the README's `## title` section, up to the next `## `."""
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, flags=re.M | re.S)
    assert match, f"README has no '## {title}' section"
    return match.group(1)


LAYOUT = _section("Layout")


def _modules(package: str) -> list[str]:
    """Paths under `package` (relative to the repo) of its modules and subpackages' modules."""
    return sorted(str(p.relative_to(ROOT)) for p in (ROOT / package).rglob("*.py") if p.name != "__init__.py")


@pytest.mark.parametrize("module", _modules("motioncore") + _modules("service"))
def test_layout_names_every_module(module):
    name = Path(module).name
    assert re.search(rf"(?<![\w.]){re.escape(name)}\b", LAYOUT), (
        f"README's Layout section does not name {module}: add a line saying what it is")


@pytest.mark.parametrize("entry", sorted(p.name for folder in ("docs", "scripts")
                                         for p in (ROOT / folder).iterdir() if not p.name.startswith(".")))
def test_layout_names_docs_and_scripts(entry):
    assert entry in LAYOUT, f"README's Layout section does not name docs/ or scripts/ entry {entry!r}"


@pytest.mark.parametrize("field", sorted(Settings.model_fields))
def test_every_setting_is_named(field):
    variable = f"CADENCE_{field.upper()}"
    assert re.search(rf"\b{variable}\b", README), f"README does not name the setting {variable}"


def _cadence_lines() -> list[str]:
    """Every `cadence …` command in the README's sh blocks (comments dropped)."""
    lines = []
    for block in re.findall(r"^```sh\n(.*?)^```", README, flags=re.M | re.S):
        for line in block.splitlines():
            code = line.split(" #", 1)[0]
            if re.search(r"(^|[\s/])cadence\s", code):
                lines.append(code.strip())
    return lines


def test_readme_shows_cadence_commands():
    assert len(_cadence_lines()) >= 10


@pytest.mark.parametrize("line", _cadence_lines())
def test_cadence_lines_use_real_options(line):
    group = typer.main.get_command(app)
    words = shlex.split(line.split("|")[-1].split(">")[0].replace("&", ""))
    at = next(i for i, w in enumerate(words) if w.endswith("cadence"))
    rest = words[at + 1:]
    if rest[0].startswith("--"):
        known = {opt for param in group.params for opt in param.opts} | {"--help"}
    else:
        assert rest[0] in group.commands, f"{line!r}: no command {rest[0]!r}"
        known = {opt for param in group.commands[rest[0]].params for opt in param.opts} | {"--help"}
    used = {w for w in rest if w.startswith("-") and w != "-"}
    assert used <= known, f"{line!r}: unknown option(s) {sorted(used - known)}"


def _operation_ids() -> list[str]:
    import json

    contract = json.loads((ROOT / "openapi" / "openapi.json").read_text(encoding="utf-8"))
    return sorted(op["operationId"] for ops in contract["paths"].values() for op in ops.values()
                  if isinstance(op, dict) and "operationId" in op)


@pytest.mark.parametrize("operation_id", _operation_ids())
def test_api_table_names_every_operation(operation_id):
    table = _section("The API")
    assert re.search(rf"\|[^|\n]*\b{operation_id}\b[^|\n]*\|", table), (
        f"README's API table has no row for operationId {operation_id} (openapi/openapi.json)")
