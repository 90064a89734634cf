"""The README's installs (``scripts/serve``, ``scripts/test``) are editable
installs a user's type checker can follow from outside the checkout
(h-user11 defect 2): setuptools' default editable mode is an import hook
(``__editable___*_finder.py``), which mypy does not run, so ``mypy my_script.py``
in another folder said "Cannot find implementation or library stub for module
named service.client". ``editable_mode=compat`` writes a plain path ``.pth``
instead. (Checked by hand in a fresh venv: see the commit; a pip install in a
test would take minutes.)"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _pip_install_line(script: str) -> str:
    text = (ROOT / "scripts" / script).read_text().replace("\\\n", " ")
    (line,) = [ln for ln in text.splitlines() if "-m pip install" in ln and not ln.lstrip().startswith("#")]
    return " ".join(line.split())


@pytest.mark.parametrize("script", ["serve", "test"])
def test_the_scripts_install_editable_as_a_path_entry(script: str) -> None:
    line = _pip_install_line(script)
    assert " -e " in line and "--config-settings editable_mode=compat" in line
