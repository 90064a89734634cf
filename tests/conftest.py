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


@pytest.fixture(scope="session")
def corpus_dir() -> Path:
    if not corpus_available():
        pytest.skip(f"corpus not found at {CORPUS}")
    return CORPUS


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    return FIXTURES
