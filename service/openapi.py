"""Write the committed OpenAPI contract: ``python -m service.openapi [path]``.

The document is the app's own ``app.openapi()`` (default settings; the schema
does not depend on them), written with sorted keys and a final newline so the
diff of a change is readable. ``tests/service/test_openapi.py`` fails when the
committed file and the app disagree: regenerate with this module.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_PATH", "build_schema", "render", "main"]

DEFAULT_PATH = Path(__file__).resolve().parent.parent / "openapi" / "openapi.json"


def build_schema() -> dict[str, Any]:
    from .app import create_app
    from .settings import Settings

    # No lifespan runs: building the schema opens no store and starts no worker.
    return create_app(Settings(data_dir=Path("."), workers=0)).openapi()


def render(schema: dict[str, Any]) -> str:
    return json.dumps(schema, indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else DEFAULT_PATH
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(build_schema()), encoding="utf-8")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
