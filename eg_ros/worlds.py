"""The world a node's parameters name, and what a record of it must match to be resumed."""

from __future__ import annotations

from eg_ros.core.gridmap import is_map_file
from eg_ros.core.world import GridWorld, noise_spec


def make_world(
    values: dict, noise: str = "", lava_reset_after: int = 1, seed: int = 0
) -> GridWorld:
    """A GridWorld of parameter ``values`` (world, cell_size and max_free_cells) and ``noise``
    (see :func:`noise_spec`)."""
    return GridWorld.from_preset(
        values["world"],
        noise=noise_spec(noise),
        cell_size=values["cell_size"],
        max_free_cells=values["max_free_cells"],
        lava_reset_after=lava_reset_after,
        seed=seed,
    )


def record_identity(values: dict, names: tuple[str, ...]) -> dict:
    """What a record must match to be resumed: the named parameter values, and the cell size
    where the world is a map file (records of other worlds stay as they were)."""
    identity = {name: values[name] for name in names}
    if is_map_file(values["world"]) or values["map_topic"]:
        identity["cell_size"] = values["cell_size"]
    if values["map_topic"]:
        identity["map_topic"] = values["map_topic"]
    return identity
