"""The science of "Exploration via Empowerment Gain" in numpy/scipy, with no ROS import.

Worlds (:mod:`.gridmap`, :mod:`.world`), the Dirichlet forward model (:mod:`.dirichlet`), T-step
channels (:mod:`.channel`), Blahut-Arimoto (:mod:`.blahut_arimoto`), empowerment
(:mod:`.empowerment`), the criteria (:mod:`.criteria`) and the exploration loop of Algorithm 1
(:mod:`.explorer`). Values in nats."""

from pathlib import Path as _Path

from eg_ros.settings import CRITERIA, GAIN_MODES, OBJECTIVES

from .kernel_cache import clear_stale_kernels as _clear_stale_kernels

# Before any kernel is loaded: numba's cache would otherwise keep a kernel whose callee's file
# changed.
_clear_stale_kernels(_Path(__file__).parent)

from .blahut_arimoto import CapacityResult, blahut_arimoto, to_units  # noqa: E402
from .channel import ChannelTooLargeError, compose_channels  # noqa: E402
from .criteria import GainResult, GainSettings, choose, compute_gains  # noqa: E402
from .decomposition import GainDecomposition, decompose_gain  # noqa: E402
from .dirichlet import DirichletModel, dirichlet_kl  # noqa: E402
from .empowerment import empowerment, empowerment_landscape  # noqa: E402
from .explorer import ExplorationResult, Explorer, ExplorerConfig, explore  # noqa: E402
from .gridmap import GridMap, MapError, parse_map  # noqa: E402
from .map_loader import builtin_map_names, load_map  # noqa: E402
from .world import (  # noqa: E402
    ACTIONS,
    NOISE_PRESETS,
    WORLD_PRESETS,
    GridWorld,
    Transition,
    action_sequences,
)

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
