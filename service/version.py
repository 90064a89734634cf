"""The package's version, from its installed metadata (pyproject.toml's ``version``)."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

__all__ = ["__version__"]

try:
    __version__ = version("cadence")
except PackageNotFoundError:  # a source tree used without `pip install -e .`
    __version__ = "0.0.0+unknown"
