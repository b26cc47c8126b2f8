"""A fingerprint of Python sources that ignores comments, docstrings and formatting.

Used for the model version of stored runs and for the numba cache folder: editing the
documentation of the model must not orphan a study's stored runs, editing its code must.
"""

from __future__ import annotations

import ast
import hashlib
from collections.abc import Iterable
from pathlib import Path


def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                if isinstance(body[0].value.value, str):
                    node.body = body[1:] or [ast.Pass()]
    return tree


def code_fingerprint(paths: Iterable[Path]) -> str:
    """sha256 (16 hex digits) of the code of ``paths``: names and syntax trees, no docs."""
    digest = hashlib.sha256()
    for path in sorted(Path(p) for p in paths):
        digest.update(path.name.encode())
        if path.is_file():
            tree = _strip_docstrings(ast.parse(path.read_text(encoding="utf-8")))
            digest.update(ast.dump(tree, include_attributes=False).encode())
    return digest.hexdigest()[:16]


def compiled_source_hash() -> str:
    """sha256 (16 hex digits) of the bytes of every ``engine/physics`` and ``engine/solver``
    source: the compiled code's identity (numba cache folder, model version). Reads files
    only, so a caller that needs the version does not load numba."""
    engine = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(
        p for folder in ("physics", "solver") for p in (engine / folder).glob("*.py")
    ):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]
