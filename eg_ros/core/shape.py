"""What every node knows of a world: its states and actions, the local successors that bound a
model row's support, its traps, and its map where it has one.

A world of any kind (the paper's grid, an environment's exact tables) has one; the model, the
criteria and the explorer read a world through it and the World protocol (:mod:`.world`) only,
so they hold no branch per kind of world. The graph's world node publishes it on ``world``, and
the other nodes build their models from it (eg_ros.nodes.messages)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from .gridmap import GridMap

#: Entries of the reach matrix a horizon's channel bound may compute before it gives the
#: conservative answer, every state (a bound refuses more, never less, than the channels need).
MAX_REACH_ENTRIES = 20_000_000


@dataclass(frozen=True)
class WorldShape:
    """A world's shape.

    Attributes:
        name: where the world came from.
        n_states: S.
        action_names: the A actions, in index order.
        successors: per state, the sorted states any of its rows may reach (the ``neighbours``
            support: a grid's cell and the free cells next to it; an environment's declared
            successors over all its actions).
        traps: (S,) bool, the sinks the agent is reset from (lava, an environment's terminal
            states).
        grid: the map of cells where the world has one (its lava: the cells of traps).
        state_cells: (S,) the cell of every state, an index into ``grid.cells`` (None: no map).
    """

    name: str
    n_states: int
    action_names: tuple[str, ...]
    successors: tuple[np.ndarray, ...]
    traps: np.ndarray
    grid: GridMap | None = None
    state_cells: np.ndarray | None = None
    _reach: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.successors) != self.n_states or len(self.traps) != self.n_states:
            raise ValueError(
                f"a world of {self.n_states} states needs successors and traps for each, got"
                f" {len(self.successors)} and {len(self.traps)}"
            )
        if not self.action_names:
            raise ValueError("a world needs at least one action")
        if (self.grid is None) != (self.state_cells is None):
            raise ValueError("a world's map and its states' cells come together")

    @property
    def n_actions(self) -> int:
        return len(self.action_names)

    def neighbourhood(self) -> np.ndarray:
        """(S, S) bool: True where s' is among the successors of s (the dense model's support)."""
        near = np.zeros((self.n_states, self.n_states), dtype=bool)
        for s, targets in enumerate(self.successors):
            near[s, targets] = True
        return near

    def digest(self) -> str:
        """A hash of the shape (states, actions, successors, traps): whose record a record is."""
        sha = hashlib.sha256(f"{self.n_states} {' '.join(self.action_names)}".encode())
        sha.update(self.traps.astype(bool).tobytes())
        for targets in self.successors:
            sha.update(np.asarray(targets, dtype=np.int64).tobytes() + b"|")
        return sha.hexdigest()[:16]

    def channel_states(self, support: str, horizon: int) -> int:
        """The most states a T-step channel can reach: every state under ``all``; under
        ``neighbours`` the largest set of states within ``horizon`` steps of one state along the
        successors (every state where that is too costly to count)."""
        if support == "all":
            return self.n_states
        if horizon not in self._reach:
            self._reach[horizon] = self._largest_reach(horizon)
        return self._reach[horizon]

    def _largest_reach(self, horizon: int) -> int:
        from scipy import sparse  # here: only a check of a horizon needs it

        rows = np.repeat(np.arange(self.n_states), [len(t) for t in self.successors])
        step = sparse.csr_matrix(
            (np.ones(len(rows), dtype=bool), (rows, np.concatenate(self.successors))),
            shape=(self.n_states, self.n_states),
        )
        step = (step + sparse.identity(self.n_states, dtype=bool, format="csr")).astype(bool)
        reached = step
        for _ in range(1, int(horizon)):
            if reached.nnz * max(1, step.getnnz(axis=1).max()) > MAX_REACH_ENTRIES:
                return self.n_states
            grown = (reached @ step).astype(bool)
            if grown.nnz == reached.nnz:
                break
            reached = grown
        return int(reached.getnnz(axis=1).max())

    def trap_entries(self, states: np.ndarray | int, next_states: np.ndarray | int) -> int:
        """How many of the steps ``states`` -> ``next_states`` (arrays or single states) entered
        a trap (lava) from outside."""
        return int(np.count_nonzero(self.traps[next_states] & ~self.traps[states]))

    def cell_values(self, per_state: np.ndarray, reduce=np.add) -> np.ndarray:
        """(cells,) per-state values gathered on the map's cells by ``reduce`` (a ufunc: sums of
        visits, np.maximum of a landscape); the map's cells are its states where they are one to
        one."""
        per_state = np.asarray(per_state)
        if len(self.state_cells) == self.grid.n_states and (
            self.state_cells == np.arange(self.grid.n_states)
        ).all():
            return per_state
        start = 0 if reduce is np.add else -np.inf
        cells = np.full(self.grid.n_states, start, dtype=float)
        reduce.at(cells, self.state_cells, per_state)
        return cells


def grid_shape(grid: GridMap, action_names: tuple[str, ...]) -> WorldShape:
    """The shape of the paper's grid world on ``grid``: a state per free cell, successors the
    cell and its free neighbours, lava the traps."""
    return WorldShape(
        grid.name,
        grid.n_states,
        tuple(action_names),
        tuple(grid.neighbours()),
        grid.lava.copy(),
        grid,
        np.arange(grid.n_states),
    )
