"""Conversions between the core's values and the graph's messages: transitions, probes, the
samples of a gains request, and grids (the cell encoding on the ``map`` topic)."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid

from eg_ros.core.gridmap import FREE, LAVA, WALL, GridMap, parse_map
from eg_ros.core.shape import WorldShape
from eg_ros.core.world import Transition
from eg_ros.transition_record import Step
from eg_ros_interfaces.msg import ProbeResult, Transition as TransitionMsg, WorldInfo


FRAME = "map"
#: The cell encoding of the gridworld's ``map`` topic (OccupancyGrid values), which the other nodes
#: decode into the same states in the same order: walls occupied, lava half, free cells (the start
#: among them: only the gridworld needs to know it) free.
MAP_VALUES = {WALL: 100, LAVA: 50, FREE: 0}


def transition_to_msg(transition: Transition, stamp: Time) -> TransitionMsg:
    msg = TransitionMsg()
    msg.header.stamp, msg.header.frame_id = stamp, FRAME
    msg.step, msg.state, msg.action = transition.step, transition.state, transition.action
    msg.next_state, msg.reset_to = transition.next_state, transition.reset_to
    msg.try_outs = list(getattr(transition, "try_outs", ()))
    return msg


def transition_from_msg(msg: TransitionMsg) -> Step:
    return Step(
        int(msg.step),
        int(msg.state),
        int(msg.action),
        int(msg.next_state),
        int(msg.reset_to),
        tuple(int(s) for s in msg.try_outs),
    )


def probe_to_msg(samples: np.ndarray, step: int, state: int) -> ProbeResult:
    """(C, n, L) samples as a ProbeResult."""
    msg = ProbeResult()
    msg.step, msg.state = int(step), int(state)
    msg.candidates, msg.samples, msg.length = (int(v) for v in samples.shape)
    msg.next_states = samples.astype(np.uint32).ravel().tolist()
    return msg


def probe_from_msg(msg: ProbeResult) -> np.ndarray:
    """The (C, n, L) samples of a ProbeResult; ValueError if its sizes do not match its data."""
    shape = (int(msg.candidates), int(msg.samples), int(msg.length))
    data = np.asarray(msg.next_states, dtype=np.int64)
    if data.size != shape[0] * shape[1] * shape[2]:
        raise ValueError(
            f"probe holds {data.size} states, but candidates x samples x length = {shape}"
        )
    return data.reshape(shape)


def grid_message(grid: GridMap, values: np.ndarray | None, stamp: Time) -> OccupancyGrid:
    """An OccupancyGrid of the map (``values`` None: the cells in MAP_VALUES) or of per-state
    values scaled to 0..100 over their range (walls -1). Row 0 of the message is the bottom line of
    the map text."""
    msg = OccupancyGrid()
    msg.header.stamp, msg.header.frame_id = stamp, FRAME
    msg.info.resolution = float(grid.resolution)
    msg.info.width, msg.info.height = grid.width, grid.height
    x, y, yaw = grid.origin
    msg.info.origin.position.x, msg.info.origin.position.y = float(x), float(y)
    msg.info.origin.orientation.z, msg.info.origin.orientation.w = (
        math.sin(yaw / 2.0),
        math.cos(yaw / 2.0),
    )
    cells = np.full(
        (grid.height, grid.width), MAP_VALUES[WALL] if values is None else -1, dtype=np.int8
    )
    if values is None:
        levels = np.where(grid.lava, MAP_VALUES[LAVA], MAP_VALUES[FREE])
    else:
        values = np.asarray(values, dtype=float)
        span = values.max() - values.min()
        levels = np.zeros(len(values)) if span <= 0 else (values - values.min()) / span * 100.0
    cells[grid.cells[:, 1], grid.cells[:, 0]] = np.round(levels).astype(np.int8)
    msg.data = np.flipud(cells).ravel().tolist()
    return msg


def shape_to_msg(shape: WorldShape, stamp: Time) -> WorldInfo:
    """The WorldInfo of a world's shape: what the other nodes learn the world from."""
    msg = WorldInfo()
    msg.header.stamp, msg.header.frame_id = stamp, FRAME
    msg.name, msg.n_states, msg.action_names = shape.name, shape.n_states, list(shape.action_names)
    lengths = [len(targets) for targets in shape.successors]
    msg.successor_offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.uint32).tolist()
    msg.successors = np.concatenate(shape.successors).astype(np.uint32).tolist()
    msg.traps = [bool(t) for t in shape.traps]
    if shape.grid is not None:
        msg.state_cells = np.asarray(shape.state_cells, dtype=np.int32).tolist()
        msg.map = grid_message(shape.grid, None, stamp)
    return msg


def shape_of_msg(msg: WorldInfo) -> WorldShape:
    """The WorldShape a WorldInfo carries (ValueError naming what does not add up)."""
    n_states, offsets = int(msg.n_states), np.asarray(msg.successor_offsets, dtype=np.int64)
    targets = np.asarray(msg.successors, dtype=np.int64)
    if len(offsets) != n_states + 1 or offsets[-1] != len(targets) or len(msg.traps) != n_states:
        raise ValueError(
            f"world '{msg.name}': {n_states} states need {n_states + 1} successor offsets and"
            f" {n_states} traps, got {len(offsets)} and {len(msg.traps)}"
        )
    grid, cells = None, None
    if msg.map.info.width:
        grid = grid_of_message(msg.map, msg.name)
        cells = np.asarray(msg.state_cells, dtype=np.int64)
    return WorldShape(
        msg.name,
        n_states,
        tuple(msg.action_names),
        tuple(targets[offsets[s]:offsets[s + 1]] for s in range(n_states)),
        np.asarray(msg.traps, dtype=bool),
        grid,
        cells,
    )


def cell_centre(grid: GridMap, cell: int) -> tuple[float, float]:
    """(x, y) in metres in the map frame of a cell's centre (y up, as in the OccupancyGrid)."""
    column, row = grid.cells[cell]
    u, v = (float(column) + 0.5) * grid.resolution, (
        grid.height - 0.5 - float(row)
    ) * grid.resolution
    x, y, yaw = grid.origin
    return x + u * math.cos(yaw) - v * math.sin(yaw), y + u * math.sin(yaw) + v * math.cos(yaw)


def grid_of_message(msg: OccupancyGrid, name: str) -> GridMap:
    """The GridMap of an OccupancyGrid that :func:`grid_message` made (MAP_VALUES): the same
    states in the same order, in the message's metric frame."""
    width, height = int(msg.info.width), int(msg.info.height)
    values = np.flipud(np.asarray(msg.data, dtype=np.int8).reshape(height, width))
    text = np.full(values.shape, WALL)
    for kind in (FREE, LAVA):
        text[values == MAP_VALUES[kind]] = kind
    grid = parse_map("\n".join("".join(row) for row in text), name, max_free_cells=values.size)
    return grid.placed(msg.info.resolution, pose_of(msg), None)


def pose_of(msg: OccupancyGrid) -> tuple[float, float, float]:
    """(x, y, yaw) of an OccupancyGrid's origin (m, m, rad)."""
    origin = msg.info.origin
    yaw = 2.0 * math.atan2(origin.orientation.z, origin.orientation.w)
    return float(origin.position.x), float(origin.position.y), yaw
