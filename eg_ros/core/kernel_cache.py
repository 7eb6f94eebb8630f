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

import hashlib
from pathlib import Path

STAMP_NAME = "kernel-sources.sha256"


def sources_digest(directory: Path) -> str:
    """SHA-256 of the names and contents of the ``*.py`` files in ``directory``, in name order."""
    digest = hashlib.sha256()
    for source in sorted(directory.glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes() + b"\0")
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
