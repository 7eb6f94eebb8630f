"""Measures of the noise claims (Figs. 3 and 4) whose null is the random explorer, not zero.

The paper's Fig. 3 caption speaks of where the agent goes ("prefers going to the bottom right, but
still stays away from the walls"), so the preferences are measured on visitation, in cells, and
read against the random explorer in the same world and seeds. Each comes with coverage and the
largest single-cell share of the visits, so that a preference won by getting stuck shows.

The share of chosen reliable minus noisy actions has a non-zero null of its own. In a bounded room
the executed displacement sums to about zero, and an action replaced with probability q (by a
uniform draw from all five) keeps its intended move with probability 1 - q and otherwise moves
nowhere on average. So for chosen-action shares sigma, with q the replacement probabilities,

    (sigma_down + sigma_right) - (sigma_up + sigma_left)
        = -(q_left sigma_left + q_up sigma_up) + (net share of blocked moves toward the bottom
          right) + O(room side / steps),

and ``share_residual`` is the share difference with the noise term taken off: what is left is the
agent's pressing against the bottom and right walls."""

from __future__ import annotations

from collections import deque

import numpy as np

from eg_ros.core.world import ACTIONS, GridWorld
from eg_ros.reproduction import metrics

MEASURE_NAMES = (
    "coverage",
    "largest_cell_share",
    "rightward_skew",
    "downward_skew",
    "wall_distance",
    "left_half_share",
    "share_difference",
    "share_residual",
)
LEFT, RIGHT, UP, DOWN = (ACTIONS.index(name) for name in ("left", "right", "up", "down"))


def wall_distance_of_cells(world: GridWorld) -> np.ndarray:
    """(S,) steps from each free cell to the nearest cell next to a wall (0 on such a cell)."""
    neighbours = world.grid.neighbours()
    distance = np.full(world.n_states, -1, dtype=np.int64)
    queue = deque(np.flatnonzero(metrics.wall_cells(world)).tolist())
    distance[list(queue)] = 0
    while queue:
        s = queue.popleft()
        for t in neighbours[s]:
            if distance[t] < 0:
                distance[t] = distance[s] + 1
                queue.append(t)
    return distance


def skews(world: GridWorld, visits: np.ndarray) -> tuple[float, float]:
    """Where the visits lean, relative to the room's size: the visit-weighted mean of
    (x - centre x) and of (y - centre y), each over half the room's extent (y grows downwards), so
    that -1..1 means the same in every room size; (> 0, > 0) leans to the bottom right. The two
    are apart, as the noise on left is twice that on up: a sum would score a lean to the top right
    0."""
    cells = world.grid.cells.astype(float)
    low, high = cells.min(axis=0), cells.max(axis=0)
    half = np.maximum((high - low) / 2.0, 1.0)
    weights = metrics.frequencies(visits)
    right, down = weights @ ((cells - (low + high) / 2.0) / half)
    return float(right), float(down)


def wall_distance(world: GridWorld, visits: np.ndarray) -> float:
    """Visit-weighted mean steps to the nearest cell next to a wall, over the largest such
    distance of the room (1 at its centre): the same in every room size."""
    distance = wall_distance_of_cells(world)
    return float(metrics.frequencies(visits) @ distance / max(int(distance.max()), 1))


largest_cell_share = metrics.largest_cell_share


def share_residual(world: GridWorld, state_action_counts: np.ndarray) -> float:
    """Reliable minus noisy chosen-action share, minus the noise term -(q_left sigma_left + q_up
    sigma_up) of the module docstring (q per state, weighted by where each action was chosen)."""
    total = max(int(state_action_counts.sum()), 1)
    chosen = state_action_counts / total  # (S, A) joint shares
    shares = chosen.sum(axis=0)
    difference = shares[DOWN] + shares[RIGHT] - shares[UP] - shares[LEFT]
    noise = world.noise
    noise_term = -(noise[:, LEFT] @ chosen[:, LEFT] + noise[:, UP] @ chosen[:, UP])
    return float(difference - noise_term)


def state_action_counts(states: np.ndarray, actions: np.ndarray, n_states: int) -> np.ndarray:
    """(S, A) counts of the chosen actions per state, from a run's (steps,) states and actions."""
    counts = np.zeros((n_states, len(ACTIONS)), dtype=np.int64)
    np.add.at(counts, (np.asarray(states, dtype=np.int64), np.asarray(actions, dtype=np.int64)), 1)
    return counts


def measures(world: GridWorld, states: np.ndarray, actions: np.ndarray) -> dict[str, float]:
    """Every noise measure of one run (or a window of it) from its (steps,) states and actions."""
    visits = np.bincount(np.asarray(states, dtype=np.int64), minlength=world.n_states)
    counts = state_action_counts(states, actions, world.n_states)
    right, down = skews(world, visits)
    return {
        "coverage": metrics.coverage(visits),
        "largest_cell_share": largest_cell_share(visits),
        "rightward_skew": right,
        "downward_skew": down,
        "wall_distance": wall_distance(world, visits),
        "left_half_share": metrics.left_half_share(world, visits),
        "share_difference": metrics.reliable_minus_noisy(counts.sum(axis=0)),
        "share_residual": share_residual(world, counts),
    }
