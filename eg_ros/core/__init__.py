"""The science of "Exploration via Empowerment Gain" in numpy/scipy, with no ROS import.

Worlds (:mod:`.gridmap`, :mod:`.world`), the Dirichlet forward model (:mod:`.dirichlet`), T-step
channels (:mod:`.channel`), Blahut-Arimoto (:mod:`.blahut_arimoto`), empowerment
(:mod:`.empowerment`), the criteria (:mod:`.criteria`), the exploration loop of Algorithm 1
(:mod:`.explorer`) and a team of explorers over one model (:mod:`.team`). Values in nats."""

import sys as _sys
from importlib import import_module as _import_module
from pathlib import Path as _Path
from types import ModuleType as _ModuleType

from eg_ros.settings import CRITERIA, GAIN_MODES, OBJECTIVES

from .kernel_cache import clear_stale_kernels as _clear_stale_kernels

# Before any kernel is loaded: numba's cache would otherwise keep a kernel whose callee's file
# changed.
_clear_stale_kernels(_Path(__file__).parent)

#: Where each name of the package lives. They are imported on first use, so that a process that
#: needs only the world (the gridworld node) does not load numba and scipy.
_HOMES = {
    "blahut_arimoto": ("CapacityResult", "blahut_arimoto", "to_units"),
    "channel": ("ChannelTooLargeError", "compose_channels"),
    "criteria": ("GainResult", "GainSettings", "choose", "compute_gains"),
    "decomposition": ("GainDecomposition", "decompose_gain"),
    "dirichlet": ("DirichletModel", "dirichlet_kl"),
    "empowerment": ("empowerment", "empowerment_landscape"),
    "explorer": ("ExplorationResult", "Explorer", "ExplorerConfig", "explore"),
    "gridmap": ("GridMap", "MapError", "parse_map"),
    "map_loader": ("builtin_map_names", "load_map"),
    "team": ("Team", "TeamResult", "explore_team"),
    "world": (
        "ACTIONS", "NOISE_PRESETS", "WORLD_PRESETS", "GridWorld", "Transition", "action_sequences"
    ),
}
_HOME_OF = {name: module for module, names in _HOMES.items() for name in names}


class _Package(_ModuleType):
    """This package, whose names load their module when first read. Looked up before the
    package's own attributes: ``empowerment`` and ``blahut_arimoto`` name a function and the
    module that holds it, and importing the module sets the package's attribute to the module."""

    def __getattribute__(self, name: str):
        home = _HOME_OF.get(name)
        if home is None:
            return super().__getattribute__(name)
        return getattr(_import_module(f"{__name__}.{home}"), name)


_sys.modules[__name__].__class__ = _Package

__all__ = [
    "ACTIONS",
    "CRITERIA",
    "GAIN_MODES",
    "NOISE_PRESETS",
    "OBJECTIVES",
    "WORLD_PRESETS",
    "CapacityResult",
    "ChannelTooLargeError",
    "DirichletModel",
    "ExplorationResult",
    "Explorer",
    "ExplorerConfig",
    "GainDecomposition",
    "GainResult",
    "GainSettings",
    "GridMap",
    "GridWorld",
    "MapError",
    "Transition",
    "action_sequences",
    "blahut_arimoto",
    "builtin_map_names",
    "choose",
    "compose_channels",
    "compute_gains",
    "decompose_gain",
    "dirichlet_kl",
    "empowerment",
    "empowerment_landscape",
    "explore",
    "load_map",
    "parse_map",
    "to_units",
]
