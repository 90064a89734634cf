"""Shared fixtures: the real corpus (skipped when absent) and small fixtures."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"
# The corpus lives beside the project (../shared/corpus); CADENCE_CORPUS overrides.
CORPUS = Path(os.environ.get("CADENCE_CORPUS", ROOT.parent / "shared" / "corpus"))


def corpus_available() -> bool:
    return (CORPUS / "MANIFEST.tsv").is_file()


def corpus_manifest() -> list[dict[str, str]]:
    """The corpus manifest rows ([] when the corpus is absent)."""
    if not corpus_available():
        return []
    with open(CORPUS / "MANIFEST.tsv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f, delimiter="\t"))


def corpus_files() -> list[Path]:
    return [CORPUS / row["local_file"] for row in corpus_manifest()]


def read_corpus_motion(name: str):
    """The corpus file ``name`` (with or without ``.bvh``) as a Motion, parser
    warnings silenced; skips the test when the file is absent."""
    import warnings

    from motioncore import read_bvh

    path = CORPUS / (name if name.endswith(".bvh") else f"{name}.bvh")
    if not path.is_file():
        pytest.skip(f"{path.name} is not in the corpus")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_bvh(path)


@pytest.fixture(scope="session")
def corpus_dir() -> Path:
    if not corpus_available():
        pytest.skip(f"corpus not found at {CORPUS}")
    return CORPUS


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    return FIXTURES
