"""Comment + docstring lines over code lines, per module (issue 13's figure).

    .venv/bin/python scripts/prose_ratio.py motioncore/*.py

A line counts once: docstring lines (module, class, function), comment lines,
and code lines (any other token; a line holding code and a comment is code
and comment). The last column is the module docstring's length in lines.
"""

from __future__ import annotations

import ast
import io
import sys
import tokenize
from pathlib import Path

_LAYOUT = {tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENDMARKER, tokenize.COMMENT}


def count(path: str) -> tuple[int, int, int]:
    """(prose lines, code lines, module docstring lines) of one Python file."""
    source = Path(path).read_text()
    docs: set[int] = set()
    module_doc = 0
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
                    and isinstance(first.value.value, str):
                docs.update(range(first.lineno, (first.end_lineno or first.lineno) + 1))
                if isinstance(node, ast.Module):
                    module_doc = (first.end_lineno or first.lineno) - first.lineno + 1
    comments: set[int] = set()
    code: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments.add(tok.start[0])
        elif tok.type not in _LAYOUT:
            code.update(line for line in range(tok.start[0], tok.end[0] + 1) if line not in docs)
    return len(docs | comments), len(code), module_doc


def main(paths: list[str]) -> int:
    print(f"{'module':36s} {'prose':>6s} {'code':>6s} {'ratio':>6s} {'module doc':>10s}")
    for path in paths:
        prose, code, module_doc = count(path)
        print(f"{path:36s} {prose:6d} {code:6d} {prose / max(code, 1):6.2f} {module_doc:10d}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
