"""Cadence's HTTP service, its client and its command line (``cadence``)."""

from .version import __version__

__all__ = ["__version__"]
