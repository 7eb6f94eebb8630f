"""numba's cache follows every source of the core, not only the file a kernel is defined in."""

import subprocess
import sys
from pathlib import Path

import pytest

from eg_ros.core import kernel_cache
from eg_ros.core.kernel_cache import STAMP_NAME, clear_stale_kernels, sources_digest

CORE = Path(kernel_cache.__file__).parent


def _package(tmp_path: Path) -> Path:
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    for name in ("a.f-1.py311.nbi", "a.f-1.py311.1.nbc", "b.g-3.py311.nbi", "a.cpython-311.pyc"):
        (cache / name).write_text("cached")
    return tmp_path


def test_kernels_from_other_sources_are_dropped_and_the_rest_kept(tmp_path):
    package = _package(tmp_path)
    assert clear_stale_kernels(package) == 3  # no stamp yet: nothing proves the cache current
    left = sorted(p.name for p in (package / "__pycache__").iterdir())
    assert left == ["a.cpython-311.pyc", STAMP_NAME]
    (package / "__pycache__" / "a.f-1.py311.nbi").write_text("compiled from these sources")
    assert clear_stale_kernels(package) == 0  # same sources: the new cache stays
    (package / "b.py").write_text("y = 3\n")  # the callee's file alone changes
    assert clear_stale_kernels(package) == 1
    assert not (package / "__pycache__" / "a.f-1.py311.nbi").exists()


def test_the_digest_covers_every_source_name_and_content(tmp_path):
    package = _package(tmp_path)
    before = sources_digest(package)
    (package / "b.py").rename(package / "c.py")
    renamed = sources_digest(package)
    (package / "c.py").write_text("y = 2 \n")
    assert len({before, renamed, sources_digest(package)}) == 3


@pytest.mark.process
def test_importing_the_core_leaves_its_cache_stamped_with_its_sources():
    subprocess.run(
        [sys.executable, "-c", "import eg_ros.core"], check=True, cwd=CORE.parent.parent
    )
    assert (CORE / "__pycache__" / STAMP_NAME).read_text() == sources_digest(CORE)


def test_the_code_only_digest_ignores_docstrings_and_comments_but_not_code_or_data(tmp_path):
    package = _package(tmp_path)
    (package / "maps").mkdir()
    (package / "maps" / "room.txt").write_text("###\n#.#\n###\n")
    before = sources_digest(package, code_only=True, data="maps/*.txt")
    (package / "a.py").write_text('"""A documented module."""\n\nx = 1  # the same code\n')
    assert sources_digest(package, code_only=True, data="maps/*.txt") == before
    (package / "a.py").write_text("x = 2\n")
    assert sources_digest(package, code_only=True, data="maps/*.txt") != before
    (package / "a.py").write_text("x = 1\n")
    (package / "maps" / "room.txt").write_text("###\n#L#\n###\n")
    assert sources_digest(package, code_only=True, data="maps/*.txt") != before
