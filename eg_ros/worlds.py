"""The world a node's parameters name, of any kind, and what a record of it must match to be
resumed: the run script and the nodes both build their worlds here.

Kinds: a built-in world or map (the paper's grid, `run_experiment.py --help`), a text map file, a
map_server YAML file, and `gymnasium:<env id>` (:mod:`eg_ros.gym_worlds`)."""

from __future__ import annotations

from eg_ros.core.gridmap import is_map_file
from eg_ros.core.world import GridWorld, World, noise_spec
from eg_ros.gym_worlds import is_gymnasium, make_gymnasium_world, world_options


def make_world(
    values: dict, noise: str = "", lava_reset_after: int = 1, seed: int = 0
) -> World:
    """The world of parameter ``values`` (world, world_options, cell_size and max_free_cells) and
    ``noise`` (see :func:`noise_spec`; the grid's only)."""
    world = values["world"]
    if is_gymnasium(world):
        if noise_spec(noise) is not None:
            raise ValueError(
                f"noise '{noise}' is the grid world's; {world} has its own dynamics: leave it ''"
            )
        return make_gymnasium_world(
            world,
            values.get("world_options", ""),
            lava_reset_after,
            seed,
            values["max_free_cells"],
        )
    world_options(values.get("world_options", ""), world)  # refused for a grid world
    return GridWorld.from_preset(
        world,
        noise=noise_spec(noise),
        cell_size=values["cell_size"],
        max_free_cells=values["max_free_cells"],
        lava_reset_after=lava_reset_after,
        seed=seed,
    )


def record_identity(values: dict, names: tuple[str, ...]) -> dict:
    """What a record must match to be resumed: the named parameter values, the cell size where
    the world is a map file, the options of an env (records of other worlds stay as they were)."""
    identity = {name: values[name] for name in names}
    if is_map_file(values["world"]) or values["map_topic"]:
        identity["cell_size"] = values["cell_size"]
    if values["map_topic"]:
        identity["map_topic"] = values["map_topic"]
    if values.get("world_options"):
        identity["world_options"] = values["world_options"]
    return identity
