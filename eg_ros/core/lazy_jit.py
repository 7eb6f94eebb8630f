"""numba's ``njit``, with numba imported on the first call of a kernel.

Importing numba costs about 0.7 s of a process's start. The explorer node, the model node serving
IG, PE or novelty, and the orchestrator of a graph run import the core but never run a kernel, so
they should not pay it. On the first call of any kernel, every kernel defined so far gets its numba
dispatcher, and the dispatchers replace the stand-ins in the modules' names: a kernel that calls
another is then compiled against the callee's dispatcher, as with a plain ``@njit``."""

from __future__ import annotations

import functools
import sys
from typing import Any, Callable

_KERNELS: list[LazyKernel] = []


class LazyKernel:
    """A function to be compiled by ``numba.njit(**options)``; calling it (or reading a
    dispatcher's attribute such as ``signatures``) compiles it, or loads it from numba's cache."""

    def __init__(self, function: Callable, options: dict[str, Any]):
        functools.update_wrapper(self, function)
        self.py_func = function
        self.options = options
        self.dispatcher: Callable | None = None
        _KERNELS.append(self)

    def __call__(self, *args):
        if self.dispatcher is None:
            load_numba()
        return self.dispatcher(*args)

    def __getattr__(self, name: str):
        # Only what the stand-in lacks arrives here: a dispatcher's attributes (signatures, ...).
        # Dunders (copy, pickle) and a half-built stand-in must not load numba.
        if name.startswith("__") or "dispatcher" not in self.__dict__:
            raise AttributeError(name)
        if self.dispatcher is None:
            load_numba()
        return getattr(self.dispatcher, name)


def njit(**options) -> Callable[[Callable], LazyKernel]:
    """numba's decorator with its ``options`` (``cache=True``), deferred to the first call."""
    return lambda function: LazyKernel(function, options)


def load_numba() -> None:
    """Give every kernel defined so far its dispatcher, and put the dispatchers in place of the
    stand-ins in the names of eg_ros's modules."""
    from numba import njit as numba_njit

    for kernel in _KERNELS:
        if kernel.dispatcher is None:
            kernel.dispatcher = numba_njit(**kernel.options)(kernel.py_func)
    for name, module in list(sys.modules.items()):
        if name == "eg_ros" or name.startswith("eg_ros."):
            namespace = vars(module)
            for key, value in list(namespace.items()):
                if isinstance(value, LazyKernel):
                    namespace[key] = value.dispatcher
