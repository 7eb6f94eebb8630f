"""numba loads on the first call of a kernel: the nodes that run none start without it."""

import importlib
import subprocess
import sys
import tempfile

import numpy as np
import pytest

from eg_ros.core.lazy_jit import LazyKernel, load_numba, njit


def _loaded_after(code: str) -> set[str]:
    """The heavy libraries a fresh interpreter has imported after running ``code``."""
    heavy = "('numba', 'scipy.special')"
    probe = f"{code}\nimport sys\nprint(' '.join(m for m in {heavy} if m in sys.modules))"
    # Run outside the checkout, as a node runs: the installed package, whose kernels set-up has
    # compiled (the checkout's own may not be yet).
    finished = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
        cwd=tempfile.gettempdir(),
    )
    return set(finished.stdout.split())


@pytest.mark.process
def test_the_explorers_and_models_imports_load_neither_numba_nor_scipy():
    # What the explorer node and the model node import from the core.
    loaded = _loaded_after(
        "from eg_ros.core.criteria import GainSettings, compute_gains, gain_servers\n"
        "from eg_ros.core.explorer import ExplorerConfig, learn, plan_from_gains\n"
        "from eg_ros.core.channel import check_channel_fits\n"
        "from eg_ros.core.models import forward_model"
    )
    assert loaded == set()


@pytest.mark.process
def test_a_gains_request_loads_numba_and_ig_loads_scipy():
    run = (
        "from eg_ros.core import Explorer, ExplorerConfig\n"
        "from eg_ros.core.world import GridWorld\n"
        "Explorer(GridWorld.from_preset('open_room', seed=1), ExplorerConfig(criterion='{}'))"
        ".run(2)"
    )
    assert _loaded_after(run.format("eg")) == {"numba"}
    assert _loaded_after(run.format("ig")) == {"scipy.special"}


@njit(cache=False)
def _double(x):
    return 2.0 * x


@njit(cache=False)
def _quadruple(x):
    # A kernel calling another: compiled against the callee's dispatcher.
    return _double(_double(x))


def test_kernels_compile_on_first_call_and_replace_their_stand_ins_in_eg_ros_modules():
    module = importlib.import_module("eg_ros.core.blahut_arimoto")
    assert isinstance(_quadruple, LazyKernel)
    assert _quadruple(np.float64(1.5)) == 6.0
    # This test module is not eg_ros's: its names keep the stand-ins, which call the dispatchers.
    assert isinstance(_quadruple, LazyKernel) and _quadruple.dispatcher is not None
    assert len(_quadruple.signatures) == 1
    assert _quadruple.py_func(1.0) == 4.0
    load_numba()  # again: it also binds the kernels of modules imported since the first call
    assert not isinstance(module._iterate, LazyKernel)
