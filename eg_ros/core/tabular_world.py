"""A world given by its exact tables: the (A, S, S) probabilities of an environment that has them
(Gymnasium's toy-text ``P``, a MiniGrid navigation env read cell by cell).

Terminal states are handled as the paper handles lava: a sink (every action keeps the agent there)
left after ``lava_reset_after`` actions inside it by a reset the model does not observe, to a state
drawn from the environment's initial-state distribution. Every draw comes from
:func:`eg_ros.core.rng.generator` at the world's step counter, as in the grid world, so a world
rebuilt from (tables, seed, recorded steps) continues exactly as the original."""

from __future__ import annotations

from functools import cached_property

import numpy as np

from eg_ros.settings import check, default

from .gridmap import GridMap
from .rng import Stream, generator
from .shape import WorldShape
from .world import Transition, fresh_try_outs, trajectories, trap_clock


class TabularWorld:
    """The true world of exact tables. Stateful: current state, step counter, steps in a trap."""

    def __init__(
        self,
        name: str,
        table: np.ndarray,
        action_names: tuple[str, ...],
        initial: np.ndarray,
        traps: np.ndarray,
        grid: GridMap | None = None,
        state_cells: np.ndarray | None = None,
        lava_reset_after: int = default("lava_reset_after"),
        seed: int = default("seed"),
    ):
        """``table`` (A, S, S) row-stochastic; ``initial`` (S,) the initial-state distribution
        (starts and resets, traps left out); ``traps`` (S,) bool, the terminal states, whose rows
        become sinks."""
        check("lava_reset_after", lava_reset_after)
        check("seed", seed)
        table = np.array(table, dtype=float)
        n_actions, n_states, _ = table.shape
        traps = np.asarray(traps, dtype=bool)
        if table.shape != (len(action_names), n_states, n_states) or traps.shape != (n_states,):
            raise ValueError(
                f"a table of shape {table.shape} needs {table.shape[0]} action names and"
                f" {n_states} traps; got {len(action_names)} and {traps.shape}"
            )
        if (table < 0).any() or not np.allclose(table.sum(axis=2), 1.0):
            raise ValueError("every row of a world's table must be a probability distribution")
        table[:, traps] = 0.0
        table[:, traps, np.flatnonzero(traps)] = 1.0  # a trap is a sink, as lava
        start = np.where(traps, 0.0, np.asarray(initial, dtype=float))
        if not start.sum() > 0:
            raise ValueError("the initial-state distribution has no mass outside the traps")
        self.name, self.action_names = name, tuple(action_names)
        self.table = table
        self.traps = traps
        self.initial = start / start.sum()
        self.grid, self.state_cells = grid, state_cells
        self.n_states, self.n_actions = n_states, n_actions
        self.lava_reset_after = int(lava_reset_after)
        self.seed = int(seed)
        # Each row (a, s) as its successors and cumulative probabilities, concatenated: a draw u
        # in [0, 1) of row r is the first key above r + u, one searchsorted for any batch of rows.
        rows, targets = np.nonzero(table.reshape(n_actions * n_states, n_states))
        cumulative = np.cumsum(table.reshape(n_actions * n_states, n_states)[rows, targets])
        ends = np.flatnonzero(np.r_[rows[1:] != rows[:-1], True])
        before = np.r_[0.0, cumulative[ends[:-1]]]
        within = cumulative - np.repeat(before, np.diff(np.r_[-1, ends]))
        within[ends] = 1.0  # the last successor of a row ends it exactly
        self._keys, self._targets, self._row_ends = rows + within, targets, ends
        # Starts and resets: the same inversion on the initial distribution.
        self._initial_cumulative = np.cumsum(self.initial)
        self._initial_cumulative[-1] = 1.0
        self.step_count = 0
        self.steps_in_trap = 0
        self.state = self._draw_initial(generator(self.seed, Stream.WORLD_START, 0))

    @cached_property
    def shape(self) -> WorldShape:
        """Successors: the environment's declared ones, over all its actions (a trap's: itself)."""
        reach = self.table.any(axis=0)
        return WorldShape(
            self.name,
            self.n_states,
            self.action_names,
            tuple(np.flatnonzero(row) for row in reach),
            self.traps.copy(),
            self.grid,
            self.state_cells,
        )

    def transition_matrices(self) -> np.ndarray:
        return self.table.copy()

    def _draw_initial(self, rng: np.random.Generator) -> int:
        return int(np.searchsorted(self._initial_cumulative, rng.random(), side="right"))

    def _sample(self, states: np.ndarray, actions: np.ndarray, rng) -> np.ndarray:
        """Next states for arrays of states and actions (same shape), one uniform draw each."""
        rows = actions * self.n_states + states
        index = np.searchsorted(self._keys, rows + rng.random(states.shape), side="right")
        # r + u rounds up to r + 1 for a u within rounding of 1: still row r's last successor.
        return self._targets[np.minimum(index, self._row_ends[rows])]

    def probe(self, n_samples: int) -> np.ndarray:
        """(A, n) next states of trying each action n times from the current state."""
        rng = generator(self.seed, Stream.WORLD_PROBE, self.step_count)
        states = np.full((self.n_actions, n_samples), self.state)
        actions = np.repeat(np.arange(self.n_actions)[:, None], n_samples, axis=1)
        return self._sample(states, actions, rng)

    def probe_sequences(self, horizon: int, n_samples: int) -> np.ndarray:
        """(A**T, n, T) states visited by n trajectories of every action sequence of length T."""
        rng = generator(self.seed, Stream.WORLD_PROBE, self.step_count)
        return trajectories(self._sample, self.state, horizon, n_samples, self.n_actions, rng)

    def try_outs(self, action: int, n_samples: int) -> np.ndarray:
        """(n,) next states of trying ``action`` n times, from the update stream."""
        self._check_action(action)
        rng = generator(self.seed, Stream.WORLD_UPDATE, self.step_count)
        return fresh_try_outs(self._sample, self.state, int(action), n_samples, rng)

    def _check_action(self, action: int) -> None:
        if not 0 <= int(action) < self.n_actions:
            raise ValueError(
                f"action index {action} out of range; actions are 0..{self.n_actions - 1}"
                f" ({', '.join(self.action_names)})"
            )

    def step(self, action: int) -> Transition:
        """Execute an action: the transition (with its unobserved reset out of a trap)."""
        self._check_action(action)
        rng = generator(self.seed, Stream.WORLD_STEP, self.step_count)
        state = self.state
        next_state = int(self._sample(np.array([state]), np.array([int(action)]), rng)[0])
        reset_pick = self._draw_initial(rng)
        self.steps_in_trap, reset = trap_clock(
            self.steps_in_trap, self.traps[state], self.traps[next_state], self.lava_reset_after
        )
        reset_to = reset_pick if reset else -1
        transition = Transition(self.step_count, state, int(action), next_state, reset_to)
        self.state = transition.state_after
        self.step_count += 1
        return transition

    def resume(self, transitions: list[Transition]) -> None:
        """Continue after the recorded ``transitions`` (steps 0..n-1, in order)."""
        state, in_trap = self._draw_initial(generator(self.seed, Stream.WORLD_START, 0)), 0
        for k, transition in enumerate(transitions):
            if transition.step != k or transition.state != state:
                raise ValueError(
                    f"recorded step {transition.step} (from state {transition.state}) does not"
                    f" follow step {k - 1}, which left the agent in state {state}"
                )
            in_trap, _ = trap_clock(
                in_trap,
                self.traps[transition.state],
                self.traps[transition.next_state],
                self.lava_reset_after,
            )
            if transition.reset_to >= 0:
                in_trap = 0
            state = transition.state_after
        self.state, self.step_count, self.steps_in_trap = state, len(transitions), in_trap
