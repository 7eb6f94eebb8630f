"""Keep numba's on-disk cache of the core's kernels in step with their sources.

numba checks a cached kernel against the time stamp of the file that defines it, and of that file
only. A kernel that calls one from another file (``_certify`` in blahut_arimoto.py calls the Newton
polish in newton_polish.py) is compiled together with its callee, so after an edit of the callee's
file alone the cache went on serving the old callee: a ``git pull`` or a rebuild could run
yesterday's polish with today's sources. Here the cache is tied to all the core's sources at once:
when their digest changes, every cached kernel beside them is dropped, and the next call compiles
afresh (about 25 s; set-up does it once after a build).

This guards numba's default location (``__pycache__`` beside the sources). Where that is not
writable, numba caches elsewhere, and deleting the cache there by hand does the same."""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

STAMP_NAME = "kernel-sources.sha256"


def code_of(source: str) -> str:
    """The syntax tree of a module without its docstrings (comments never reach it): what runs."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree)


def sources_digest(directory: Path, code_only: bool = False, data: str | None = None) -> str:
    """SHA-256 of the names and contents of the ``*.py`` files in ``directory``, in name order;
    with ``code_only``, of their code alone (``code_of``); ``data`` adds the files that glob
    pattern names, byte for byte."""
    digest = hashlib.sha256()
    for source in sorted(directory.glob("*.py")):
        content = code_of(source.read_text()).encode() if code_only else source.read_bytes()
        digest.update(source.name.encode() + b"\0" + content + b"\0")
    for path in sorted(directory.glob(data)) if data else []:
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def clear_stale_kernels(directory: Path) -> int:
    """Delete numba's cached kernels (``*.nbi``, ``*.nbc``) in ``directory/__pycache__`` unless
    they were made from the sources now in ``directory``; return how many files went. A cache that
    cannot be written is left alone (numba does not use it either)."""
    cache = directory / "__pycache__"
    stamp = cache / STAMP_NAME
    digest = sources_digest(directory)
    try:
        if stamp.read_text() == digest:
            return 0
    except OSError:
        pass
    removed = 0
    try:
        for cached in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
            cached.unlink(missing_ok=True)
            removed += 1
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass
    return removed
