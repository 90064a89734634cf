"""Loading a script of bench/ as a module, for the bench tests."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

BENCH = Path(__file__).resolve().parents[2] / "bench"
# bench/ neighbours a script imports by their bare names, dropped after it loads
NEIGHBOURS = ("retime_quality_pose", "retime_quality", "pose_ptrack_reference")


def load_bench(script: str, as_name: str | None = None) -> ModuleType:
    """bench/<script>.py loaded from its file, with bench/ on sys.path only while
    it imports its neighbours (bench/service.py would shadow the service package
    after)."""
    spec = importlib.util.spec_from_file_location(as_name or script, BENCH / f"{script}.py")
    module = importlib.util.module_from_spec(spec)
    added = str(BENCH) not in sys.path
    if added:
        sys.path.insert(0, str(BENCH))
    try:
        spec.loader.exec_module(module)
    finally:
        if added:
            sys.path.remove(str(BENCH))
        for name in NEIGHBOURS:
            sys.modules.pop(name, None)
    return module
