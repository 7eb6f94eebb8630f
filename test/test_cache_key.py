"""A cached run is keyed by everything that decides it, and by nothing that does not."""

from __future__ import annotations


def test_the_cache_key_covers_the_code_beside_the_core_that_decides_a_run(tmp_path):
    import shutil
    from pathlib import Path

    import eg_ros
    from eg_ros.reproduction.runner import RUN_CODE, core_version_at

    package = Path(eg_ros.__file__).parent
    copy = tmp_path / "eg_ros"
    shutil.copytree(package / "core", copy / "core", ignore=shutil.ignore_patterns("__pycache__"))
    for name in RUN_CODE:
        target = (copy / "core" / name).resolve()
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy((package / "core" / name).resolve(), target)
    before = core_version_at(copy / "core")
    learning = copy / "measures" / "learning.py"
    learning.write_text(learning.read_text() + "\n# A comment changes no run.\n")
    assert core_version_at(copy / "core") == before
    learning.write_text(learning.read_text() + "\nEMPOWERMENT_HORIZON = 3\n")
    assert core_version_at(copy / "core") != before
