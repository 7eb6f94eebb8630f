"""ROS package conventions: package.xml declares what the code imports, the code passes
ament_flake8 and ament_pep257 (where pep257 fits our docstrings), and holds no dead code."""

from __future__ import annotations

import ast
import graphlib
import re
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ["eg_ros", "scripts", "bench", "test", "launch", "setup.py"]
#: Python libraries that are not ROS packages, by import name: their rosdep keys.
PYTHON_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "numba": "python3-numba",
    "matplotlib": "python3-matplotlib",
    "yaml": "python3-yaml",
    "tqdm": "python3-tqdm",
    "rosbags": "python3-rosbags",
    "PIL": "python3-pil",
    "dask": "python3-dask",
    "distributed": "python3-distributed",
    "pytest": "python3-pytest",
    "vulture": "python3-vulture",
    "hypothesis": "python3-hypothesis",
    # rosdep's pip keys (no Debian package of either)
    "gymnasium": "python3-gymnasium-pip",
    "minigrid": "python3-minigrid-pip",
    "setuptools": "python3-setuptools",
}
#: ROS packages the launch file imports: on no registry reached here (scripts/launch_packages.py
#: builds them into build/launch, outside the ament index this test reads), in every ROS 2
#: installation.
LAUNCH_PACKAGES = {"launch", "launch_ros"}
#: Our own modules, the test helpers beside the tests, the scripts' modules and the benchmarks' map
#: generator.
LOCAL = {
    "eg_ros",
    "bootstrap",
    "cpu_load",
    "launch_packages",
    "reproduce_paper",
    "reference_impl",
    "two_hosts",
    "hostile",
    "test_graph",
    "conftest",
    "office_map",
    "benchmark_graph",
    "check_decisions",
}
#: pydocstyle checks that do not fit our docstrings: one-line summaries that may wrap (D205, D400,
#: D415), noun-phrase summaries (D401), identifiers as first words (D403), and the closing quotes
#: on the last line of text (D209, D213); plus the section layout of numpy's convention (D406,
#: D407, D413).
PEP257_IGNORED = ["D205", "D209", "D213", "D400", "D401", "D403", "D406", "D407", "D413", "D415"]


def python_files() -> list[Path]:
    files = []
    for source in SOURCES:
        path = ROOT / source
        files += sorted(path.rglob("*.py")) if path.is_dir() else [path]
    return files


def imported_modules(files: list[Path]) -> set[str]:
    modules = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                modules |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                modules.add(node.module.split(".")[0])
    return modules - set(sys.stdlib_module_names) - LOCAL


def declared(kinds: tuple[str, ...]) -> set[str]:
    tree = ElementTree.parse(ROOT / "package.xml")
    return {element.text.strip() for kind in kinds for element in tree.getroot().iter(kind)}


def test_package_xml_declares_every_package_the_code_imports():
    from ament_index_python.packages import get_packages_with_prefixes

    ros_packages = set(get_packages_with_prefixes())
    run_time = imported_modules(
        [p for p in python_files() if p.parts[len(ROOT.parts)] in ("eg_ros", "launch")]
    )
    everything = imported_modules(python_files())
    for module in sorted(everything):
        key = module if module in ros_packages | LAUNCH_PACKAGES else PYTHON_KEYS.get(module)
        assert (
            key is not None
        ), f"{module} is neither a ROS package nor in PYTHON_KEYS: add its rosdep key"
        kinds = (
            ("exec_depend", "depend")
            if module in run_time
            else ("exec_depend", "depend", "test_depend", "buildtool_depend")
        )
        assert key in declared(kinds), f"package.xml does not declare {key} ({module} is imported)"


def test_the_code_passes_ament_flake8(tmp_path):
    main = pytest.importorskip(
        "ament_flake8.main", reason="ament_flake8 is installed by scripts/bootstrap.py"
    )
    # ament_flake8's own settings, in one process: flake8 forks its workers otherwise, and a fork
    # of a pytest worker that holds a ROS 2 context (another test's) can crash in its DDS threads.
    settings = (Path(main.__file__).parent / "configuration" / "ament_flake8.ini").read_text()
    config = tmp_path / "flake8.ini"
    config.write_text(settings.rstrip() + "\njobs = 1\n")
    report = main.main_with_errors(
        argv=["--config", str(config), *[str(ROOT / source) for source in SOURCES]]
    )
    assert (
        report[0] == 0
    ), f"{len(report[1])} flake8 errors: run python -m ament_flake8.main {' '.join(SOURCES)}"


def test_the_docstrings_pass_ament_pep257_where_it_fits(capsys):
    main = pytest.importorskip(
        "ament_pep257.main", reason="ament_pep257 is installed by scripts/bootstrap.py"
    )
    ignore = [
        "D100",
        "D101",
        "D102",
        "D103",
        "D104",
        "D105",
        "D106",
        "D107",
        "D203",
        "D212",
        "D404",
        *PEP257_IGNORED,
    ]
    code = main.main(["--ignore", *ignore, "--", *[str(ROOT / s) for s in SOURCES]])
    assert code == 0, capsys.readouterr().out[-3000:]


def test_there_is_no_dead_code():
    vulture = pytest.importorskip("vulture", reason="vulture is installed by scripts/bootstrap.py")
    finder = vulture.Vulture()
    finder.scavenge(
        [str(ROOT / source) for source in SOURCES] + [str(ROOT / "test" / "vulture_whitelist.py")]
    )
    unused = [
        f"{item.filename}:{item.first_lineno}: {item.message}"
        for item in finder.get_unused_code(min_confidence=60)
        if "vulture_whitelist" not in str(item.filename)
    ]
    assert not unused, "\n".join(unused)


def test_every_direct_dependency_is_pinned_once_and_the_lock_agrees():
    sys.path.insert(0, str(ROOT / "scripts"))
    import bootstrap

    def canonical(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name).lower()

    direct = bootstrap.pinned(ROOT / "requirements.txt")
    locked = {canonical(n): v for n, v in bootstrap.pinned(ROOT / "requirements.lock").items()}
    assert "numpy" in direct and "ros-rclpy" in direct
    disagree = {n: (v, locked.get(canonical(n))) for n, v in direct.items()
                if locked.get(canonical(n)) != v}
    assert disagree == {}, "requirements.txt and requirements.lock pin these differently"
    # The set-up reads the pins from requirements.txt instead of writing its own.
    assert not re.search(r"\"[A-Za-z][\w.-]*==\d", (ROOT / "scripts" / "bootstrap.py").read_text())
    python_only = set(bootstrap.python_only())
    assert {f"numpy=={direct['numpy']}", f"pytest=={direct['pytest']}"} <= python_only
    assert not any(pin.startswith("ros-") for pin in python_only)


def imports_of(path: Path) -> set[str]:
    """Every module name a file imports, at its top or inside functions, and for ``from m import
    n`` also m.n (which may be a module)."""
    imported = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            # A relative import names a module of the importing file's package.
            package = path.relative_to(ROOT).parent.parts
            base = ".".join(package[: len(package) - node.level + 1] if node.level else ())
            module = ".".join(filter(None, (base, node.module)))
            imported.add(module)
            imported |= {f"{module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.Import):
            imported |= {alias.name for alias in node.names}
    return imported


def test_no_module_of_the_runtime_package_imports_itself_back():
    """No import circle in eg_ros, counting imports inside functions: the modules form layers."""
    modules = {}
    for path in (ROOT / "eg_ros").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {
        name: (imports_of(path) & modules.keys()) - {name} for name, path in modules.items()
    }
    assert "eg_ros.core.criteria" in graph["eg_ros.nodes.model_node"]
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as error:
        pytest.fail(f"import circle: {' -> '.join(error.args[1])}")


def test_every_module_of_the_runtime_package_serves_the_runtime():
    """A module of eg_ros that only tests or benchmarks import belongs beside them."""
    runtime = [p for p in python_files() if p.parts[len(ROOT.parts)] in ("eg_ros", "launch")]
    runtime += [p for p in (ROOT / "scripts").glob("*.py") if p.name != "run_tests.py"]
    imported = set().union(*(imports_of(path) for path in runtime))
    # The nodes' console scripts (setup.py's entry points) start the node modules.
    setup = ast.parse((ROOT / "setup.py").read_text())
    nodes = next(
        ast.literal_eval(n.value)
        for n in setup.body
        if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "NODES"
    )
    imported |= {f"eg_ros.nodes.{node}_node" for node in nodes}
    # The core's public API (``from eg_ros.core import name``, as the README shows).
    import eg_ros.core

    imported |= {f"eg_ros.core.{module}" for module in eg_ros.core._HOMES}
    # Modules run with `python -m`: a __main__ module, or one with a __main__ guard.
    imported |= {
        ".".join(p.relative_to(ROOT).with_suffix("").parts)
        for p in (ROOT / "eg_ros").rglob("*.py")
        if p.name == "__main__.py" or 'if __name__ == "__main__":' in p.read_text()
    }
    modules = {
        ".".join(p.relative_to(ROOT).with_suffix("").parts)
        for p in (ROOT / "eg_ros").rglob("*.py")
        if p.name != "__init__.py"
    }
    assert "eg_ros.core.criteria" in modules and "eg_ros.nodes.model_node" in imported
    assert sorted(modules - imported) == []
