"""Keyword arguments read off an object's attributes (a params model, the Settings)."""

from __future__ import annotations

from typing import Any

__all__ = ["attributes"]


def attributes(obj: object, *names: str, **renamed: str) -> dict[str, Any]:
    """``{name: obj.<name>}`` for each of ``names``, and ``{keyword: obj.<attribute>}``
    for each ``keyword="attribute"`` of ``renamed``: an object's fields handed on
    as a function's keyword arguments, each name written once."""
    return {**{name: getattr(obj, name) for name in names},
            **{keyword: getattr(obj, name) for keyword, name in renamed.items()}}
