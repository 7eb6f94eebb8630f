"""Shared test set-up: the helpers beside the tests (the reference implementation, two_hosts) and
the scripts' modules (bootstrap, cpu_load) are importable as modules; tests that start processes
carry the ``process`` marker, and no other test may start one."""

import subprocess
import sys
from pathlib import Path

import pytest

from hypothesis import settings as hypothesis_settings

HERE = Path(__file__).resolve().parent
# Property-based tests: `ci` (the suite's budget, derandomised so that a run is repeatable) unless
# pytest is given --hypothesis-profile long, which searches far longer (about 3 min:
# `python3 scripts/run_tests.py test/test_properties_*.py --hypothesis-profile long`).
hypothesis_settings.register_profile(
    "ci", max_examples=150, deadline=None, derandomize=True, database=None
)
hypothesis_settings.register_profile("long", max_examples=3000, deadline=None, database=None)
hypothesis_settings.load_profile("ci")
#: Programs that libraries run to look for a shared library (ctypes.util.find_library): not
#: processes a test starts.
LIBRARY_PROBES = {"ldconfig", "gcc", "cc", "ld", "objdump"}
sys.path[:0] = [str(HERE), str(HERE.parent / "scripts")]


def pytest_configure(config):
    config.addinivalue_line(
        "markers",
        "process: starts processes (nodes, a launch, a run script, a cluster); "
        "scripts/run_tests.py --quick leaves these tests out",
    )
    config.addinivalue_line(
        "markers", "slow: a long comparison with the reference; --quick leaves it out"
    )
    config.addinivalue_line(
        "markers",
        "default_context: holds rclpy's default context in the test process, which a process"
        " can hold only once at a time: kept with its file's tests, one after another",
    )


def pytest_collection_modifyitems(config, items):
    # Under pytest-xdist (--dist loadgroup) a file's tests that share a module-scoped fixture (a
    # graph, a reproduction) or rclpy's default context stay on one worker, one after another, so
    # that the fixture starts once and the context is held once; every other test, each graph on
    # its own domain, spreads over every worker.
    for item in items:
        if item.get_closest_marker("process") and (
            _uses_module_fixture(item) or item.get_closest_marker("default_context")
        ):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


def _uses_module_fixture(item) -> bool:
    definitions = getattr(item, "_fixtureinfo", None)
    if definitions is None:
        return False
    return any(
        fixture.scope == "module"
        for fixtures in definitions.name2fixturedefs.values()
        for fixture in fixtures
    )


@pytest.fixture(autouse=True)
def _processes_only_where_marked(request, monkeypatch):
    """A test without the ``process`` marker that starts a process fails, naming the marker, so
    that --quick stays the set of tests that start none."""
    if request.node.get_closest_marker("process") is not None:
        return

    start = subprocess.Popen.__init__

    def refuse(popen, command, *args, **kwargs):
        first = command[0] if isinstance(command, (list, tuple)) else str(command).split()[0]
        program = Path(str(first))
        if program.name in LIBRARY_PROBES:
            return start(popen, command, *args, **kwargs)
        raise AssertionError(
            f"{request.node.nodeid} starts a process: mark it @pytest.mark.process"
        )

    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)


@pytest.fixture
def ros_context():
    """A private rclpy Context on a ROS_DOMAIN_ID of its own, shut down and released after the
    test."""
    import rclpy

    from eg_ros.run.domains import claim_domain_id

    domain, lock = claim_domain_id(None)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
        lock.close()
