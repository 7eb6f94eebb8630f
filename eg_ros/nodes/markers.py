"""RViz markers of the explorer's choice (``explore/markers``, frame ``map``): the agent's cell,
an arrow per candidate to where its try-outs end most often, coloured by its gain, the chosen one
wider and labelled; the empowerment landscape as coloured cells when it is published."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from eg_ros.core.gridmap import GridMap
from eg_ros.nodes.messages import FRAME, cell_centre

#: Height (m, in units of the cell size) of the markers above the map, so the map does not hide
#: them.
LIFT = 0.05


def colour(level: float, alpha: float = 1.0) -> ColorRGBA:
    """Blue (0) to red (1)."""
    level = float(np.clip(level, 0.0, 1.0))
    return ColorRGBA(r=level, g=0.2, b=1.0 - level, a=alpha)


def levels(values: np.ndarray) -> np.ndarray:
    """``values`` scaled to 0..1 over their range (all 0.5 where they are equal)."""
    values = np.asarray(values, dtype=float)
    span = values.max() - values.min() if len(values) else 0.0
    return np.full(len(values), 0.5) if span <= 0 else (values - values.min()) / span


def _marker(namespace: str, index: int, kind: int, stamp: Time) -> Marker:
    marker = Marker(ns=namespace, id=index, type=kind, action=Marker.ADD)
    marker.header.frame_id, marker.header.stamp = FRAME, stamp
    marker.pose.orientation.w = 1.0
    return marker


def _point(grid: GridMap, cell: int, lift: float = LIFT) -> Point:
    x, y = cell_centre(grid, cell)
    return Point(x=x, y=y, z=lift * grid.resolution)


def decision_markers(
    grid: GridMap,
    agent_cell: int,
    gains: np.ndarray,
    chosen: int,
    end_cells: np.ndarray | None,
    stamp: Time,
) -> MarkerArray:
    """The agent's cell and the candidates of the last decision: arrows to ``end_cells`` (C,) (the
    cell each candidate's try-outs end in most often; None: a predictive decision, whose draws the
    explorer never sees), coloured by gain; the chosen candidate wider, its gain (nats) written
    above the agent."""
    clear = Marker(ns="candidates", action=Marker.DELETEALL)  # the last decision's arrows
    clear.header.frame_id, clear.header.stamp = FRAME, stamp
    markers = [clear]
    size = grid.resolution
    agent = _marker("agent", 0, Marker.CYLINDER, stamp)
    agent.pose.position = _point(grid, agent_cell)
    agent.scale.x = agent.scale.y = 0.6 * size
    agent.scale.z = 0.1 * size
    agent.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=0.9)
    markers.append(agent)
    shades = levels(gains)
    if end_cells is not None:
        for index, (cell, shade) in enumerate(zip(end_cells, shades)):
            width = 0.12 if index == chosen else 0.05
            if int(cell) == agent_cell:  # a candidate that ends where it starts
                arrow = _marker("candidates", index, Marker.SPHERE, stamp)
                arrow.pose.position = _point(grid, agent_cell, 2 * LIFT + 0.3)
                arrow.scale.x = arrow.scale.y = arrow.scale.z = 2 * width * size
            else:
                arrow = _marker("candidates", index, Marker.ARROW, stamp)
                arrow.points = [
                    _point(grid, agent_cell, 2 * LIFT),
                    _point(grid, int(cell), 2 * LIFT),
                ]
                arrow.scale.x, arrow.scale.y, arrow.scale.z = width * size, 2 * width * size, 0.0
            arrow.color = colour(shade, 1.0 if index == chosen else 0.6)
            markers.append(arrow)
    label = _marker("chosen", 0, Marker.TEXT_VIEW_FACING, stamp)
    label.pose.position = _point(grid, agent_cell, 1.2)
    label.scale.z = 0.4 * size
    label.color = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)
    label.text = f"candidate {chosen}: {gains[chosen]:.3g} nats" if len(gains) else ""
    markers.append(label)
    return MarkerArray(markers=markers)


def landscape_markers(grid: GridMap, values: np.ndarray, stamp: Time) -> MarkerArray:
    """The landscape's (cells,) values as one list of cubes, coloured from blue (least) to red."""
    cubes = _marker("landscape", 0, Marker.CUBE_LIST, stamp)
    cubes.scale.x = cubes.scale.y = 0.9 * grid.resolution
    cubes.scale.z = 0.02 * grid.resolution
    cubes.points = [_point(grid, cell, 0.0) for cell in range(grid.n_states)]
    cubes.colors = [colour(level, 0.7) for level in levels(values)]
    return MarkerArray(markers=[cubes])
