"""Worlds: the protocol every kind of world implements, and the paper's grid world (five actions,
walls, action noise, lava sinks with an unobserved reset).

Action noise: with probability ``p[s, a]`` the chosen action ``a`` is replaced by one drawn
uniformly from all five actions, which may be ``a`` itself; the effective probability of a
different action is ``p * 4 / 5``. A move into a wall leaves the agent where it is. Lava is a
perfect sink: every action keeps the agent there. After ``lava_reset_after`` actions taken inside
lava (each observed as a lava -> lava transition) the agent is moved to a uniformly random non-lava
cell; that jump is reported as ``reset_to`` and is never a transition of the forward model.

All randomness comes from :func:`eg_ros.core.rng.generator` at the world's step counter, so a world
rebuilt from (map, noise, seed, step, state) continues exactly as the original."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, Protocol

import numpy as np

from eg_ros.settings import check, default

from .gridmap import GridMap
from .map_loader import load_map
from .rng import Stream, generator
from .shape import WorldShape, grid_shape
from .work_bounds import sequence_count

ACTIONS: tuple[str, ...] = ("left", "right", "up", "down", "stay")
N_ACTIONS = len(ACTIONS)
_DELTAS = ((-1, 0), (1, 0), (0, -1), (0, 1), (0, 0))

#: The paper's action-noise levels p_a (Appendix A): noise on "up" with p_a and on "left" with 2
#: p_a.
ACTION_NOISE_LEVELS = {"action_small": 0.05, "action_medium": 0.1, "action_large": 0.2}
NOISE_PRESETS = ("none", *ACTION_NOISE_LEVELS, "state_dependent")

#: Built-in worlds: a map and a noise preset, one per experiment of the paper.
WORLD_PRESETS: dict[str, tuple[str, str]] = {
    "open_room": ("open_room", "none"),
    "two_rooms": ("two_rooms", "none"),
    "four_rooms": ("four_rooms", "none"),
    "lava_room": ("lava_room", "none"),
    "corridor": ("corridor", "none"),
    "action_noise_small": ("open_room", "action_small"),
    "action_noise_medium": ("open_room", "action_medium"),
    "action_noise_large": ("open_room", "action_large"),
    "state_noise_room": ("open_room", "state_dependent"),
}


def action_index(action: int | str) -> int:
    """Index of an action given by index or name; ValueError naming the valid actions otherwise."""
    if isinstance(action, str):
        if action not in ACTIONS:
            raise ValueError(f"unknown action '{action}'; actions are {', '.join(ACTIONS)}")
        return ACTIONS.index(action)
    if not 0 <= int(action) < N_ACTIONS:
        raise ValueError(
            f"action index {action} out of range; actions are 0..{N_ACTIONS - 1}"
            f" ({', '.join(ACTIONS)})"
        )
    return int(action)


def _check_probability(value: float, what: str) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0 or np.isnan(value):
        raise ValueError(f"{what} = {value} is not a probability; give a value in [0, 1]")
    return value


def noise_spec(noise: str) -> str | dict | None:
    """The noise of a ``noise`` parameter: '' (None: the world's preset), a preset name, or JSON
    such as '{"up": 0.1, "left": 0.2}'."""
    if noise.strip().startswith("{"):
        try:
            return json.loads(noise)
        except json.JSONDecodeError as error:
            raise ValueError(f"noise '{noise}' is not valid JSON: {error.msg}") from None
    return noise.strip() or None


def noise_matrix(
    grid: GridMap, noise: str | Mapping[str, float] | np.ndarray | None = "none"
) -> np.ndarray:
    """The (S, A) replacement probabilities p[s, a] of a noise preset, a per-action mapping or an
    array.

    Presets: ``none``; ``action_small`` / ``action_medium`` / ``action_large`` (up: p_a, left: 2
    p_a, with p_a = 0.05 / 0.1 / 0.2); ``state_dependent`` (columns left of or on the centre line
    noiseless, the columns right of it from 0.1 rising linearly to 0.4 in the rightmost column, for
    every action). A mapping such as ``{"up": 0.1, "left": 0.2}`` sets per-action probabilities in
    every state."""
    n_states = grid.n_states
    if noise is None or (isinstance(noise, str) and noise == "none"):
        return np.zeros((n_states, N_ACTIONS))
    if isinstance(noise, str):
        if noise in ACTION_NOISE_LEVELS:
            p_a = ACTION_NOISE_LEVELS[noise]
            return noise_matrix(grid, {"up": p_a, "left": 2 * p_a})
        if noise == "state_dependent":
            xs = grid.cells[:, 0]
            centre = (xs.min() + xs.max()) / 2.0
            noisy_columns = np.unique(xs[xs > centre])
            levels = (
                np.linspace(0.1, 0.4, len(noisy_columns))
                if len(noisy_columns) > 1
                else np.array([0.4])
            )
            per_state = np.zeros(n_states)
            for column, level in zip(noisy_columns, levels):
                per_state[xs == column] = level
            return np.repeat(per_state[:, None], N_ACTIONS, axis=1)
        raise ValueError(
            f"unknown noise preset '{noise}'; presets are {', '.join(NOISE_PRESETS)}, or give "
            "per-action probabilities such as {'up': 0.1, 'left': 0.2}"
        )
    if isinstance(noise, Mapping):
        matrix = np.zeros((n_states, N_ACTIONS))
        for name, value in noise.items():
            matrix[:, action_index(name)] = _check_probability(
                value, f"noise probability of '{name}'"
            )
        return matrix
    matrix = np.asarray(noise, dtype=float)
    if matrix.shape != (n_states, N_ACTIONS):
        raise ValueError(
            f"noise array has shape {matrix.shape}, expected (states, actions) = ({n_states},"
            f" {N_ACTIONS})"
        )
    if np.isnan(matrix).any() or (matrix < 0).any() or (matrix > 1).any():
        raise ValueError("noise array has entries outside [0, 1]; every entry is a probability")
    return matrix


@dataclass(frozen=True)
class Transition:
    """One executed step. ``next_state`` is what the model observes; ``reset_to`` is -1 or the cell
    the agent was moved to out of lava afterwards (not a transition of the model)."""

    step: int
    state: int
    action: int
    next_state: int
    reset_to: int = -1

    @property
    def state_after(self) -> int:
        return self.reset_to if self.reset_to >= 0 else self.next_state


class World(Protocol):
    """A finite MDP the explorer explores: S states, A actions, a step, try-outs from the current
    state without moving, and a seeded, resumable history. Its ``shape`` is what the model and
    the other nodes know of it."""

    n_states: int
    n_actions: int
    seed: int
    state: int
    step_count: int

    @property
    def shape(self) -> WorldShape:
        """What the model and the other nodes know of the world: its WorldShape."""

    def step(self, action: int) -> Transition:
        """Execute an action: the transition, the step counter advanced."""

    def probe(self, n_samples: int) -> np.ndarray:
        """(A, n) next states of trying each action n times from the current state, without
        moving."""

    def probe_sequences(self, horizon: int, n_samples: int) -> np.ndarray:
        """(A**T, n, T) states visited by n trajectories of every action sequence of length T."""

    def try_outs(self, action: int, n_samples: int) -> np.ndarray:
        """(n,) next states of trying ``action`` n times from the current state, without moving,
        from a stream of their own (Stream.WORLD_UPDATE): independent of every probe."""

    def resume(self, transitions: list[Transition]) -> None:
        """Continue after the recorded ``transitions`` (steps 0..n-1, in order)."""

    def transition_matrices(self) -> np.ndarray:
        """The true dynamics, (A, S, S) row-stochastic: what the model should learn."""


class GridWorld:
    """The true world. Stateful: current cell, step counter, steps spent inside lava."""

    def __init__(
        self,
        grid: GridMap,
        noise: str | Mapping[str, float] | np.ndarray | None = "none",
        lava_reset_after: int = default("lava_reset_after"),
        seed: int = default("seed"),
    ):
        check("lava_reset_after", lava_reset_after)
        check("seed", seed)
        self.grid = grid
        self.noise = noise_matrix(grid, noise)
        self.lava_reset_after = int(lava_reset_after)
        self.seed = int(seed)
        self.n_states = grid.n_states
        self.n_actions = N_ACTIONS
        self.next_state_table = self._deterministic_moves()
        self._resettable = np.flatnonzero(~grid.lava)
        # A world without noise draws nothing when it samples moves, and one without lava needs no
        # reset pick either: its steps and probes then skip building a generator, which costs more
        # than the step.
        self._noisy = bool(self.noise.any())
        self._random_steps = self._noisy or bool(grid.lava.any())
        self.step_count = 0
        self.steps_in_lava = 0
        self.state = self._start_state()

    @cached_property
    def shape(self) -> WorldShape:
        return grid_shape(self.grid, ACTIONS)

    @classmethod
    def from_preset(
        cls,
        name: str,
        noise: str | Mapping[str, float] | None = None,
        cell_size: float | None = None,
        max_free_cells: int | None = None,
        **kwargs,
    ) -> "GridWorld":
        """A built-in world (see WORLD_PRESETS), a built-in map or a map file (text, or a
        map_server YAML grouped into cells of ``cell_size`` m), with its preset noise unless
        ``noise`` is given."""
        map_name, preset_noise = WORLD_PRESETS.get(name, (name, "none"))
        grid = load_map(map_name, cell_size, max_free_cells)
        return cls(grid, noise=preset_noise if noise is None else noise, **kwargs)

    def _deterministic_moves(self) -> np.ndarray:
        table = np.empty((self.n_states, N_ACTIONS), dtype=np.int64)
        for s, (x, y) in enumerate(self.grid.cells):
            for a, (dx, dy) in enumerate(_DELTAS):
                if self.grid.lava[s] or not self.grid.is_free(x + dx, y + dy):
                    table[s, a] = s
                else:
                    table[s, a] = self.grid.state_of(x + dx, y + dy)
        return table

    def _start_state(self) -> int:
        if self.grid.start is not None:
            return self.grid.start
        rng = generator(self.seed, Stream.WORLD_START, 0)
        return int(self._resettable[rng.integers(len(self._resettable))])

    def restore(self, state: int, step_count: int, steps_in_lava: int = 0) -> None:
        """Continue from a known point of a run (after a restart)."""
        if not 0 <= state < self.n_states:
            raise ValueError(f"state {state} out of range 0..{self.n_states - 1}")
        self.state, self.step_count, self.steps_in_lava = (
            int(state),
            int(step_count),
            int(steps_in_lava),
        )

    def resume(self, transitions: list[Transition]) -> None:
        """Continue a run after its recorded ``transitions`` (steps 0..n-1, in order), e.g. after a
        restart: the cell, the step counter and the time spent in lava are as if the steps had just
        been executed."""
        state, steps_in_lava = self._start_state(), 0
        for k, transition in enumerate(transitions):
            if transition.step != k or transition.state != state:
                raise ValueError(
                    f"recorded step {transition.step} (from state {transition.state}) does not"
                    f" follow step {k - 1}, which left the agent in state {state}"
                )
            lava = self.grid.lava
            steps_in_lava, _ = trap_clock(
                steps_in_lava,
                lava[transition.state],
                lava[transition.next_state],
                self.lava_reset_after,
            )
            if transition.reset_to >= 0:
                steps_in_lava = 0
            state = transition.state_after
        self.restore(state, len(transitions), steps_in_lava)

    def transition_matrices(self) -> np.ndarray:
        """The true dynamics as (A, S, S) row-stochastic matrices P[a, s, s']."""
        matrices = np.zeros((N_ACTIONS, self.n_states, self.n_states))
        states = np.arange(self.n_states)
        for a in range(N_ACTIONS):
            keep = 1.0 - self.noise[:, a] * np.where(self.grid.lava, 0.0, 1.0)
            np.add.at(matrices[a], (states, self.next_state_table[:, a]), keep)
            for b in range(N_ACTIONS):
                np.add.at(
                    matrices[a], (states, self.next_state_table[:, b]), (1.0 - keep) / N_ACTIONS
                )
        return matrices

    def _sample(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator | None
    ) -> np.ndarray:
        """Next states for arrays of states and chosen actions (same shape); draws a fixed amount
        (nothing when ``rng`` is None, which only a noiseless world passes)."""
        if rng is None:
            return self.next_state_table[states, actions]
        replace = rng.random(states.shape) < self.noise[states, actions]
        drawn = rng.integers(0, N_ACTIONS, size=states.shape)
        executed = np.where(replace, drawn, actions)
        return self.next_state_table[states, executed]

    def probe(self, n_samples: int) -> np.ndarray:
        """(A, n) next states of trying each action n times from the current cell, without
        moving."""
        rng = generator(self.seed, Stream.WORLD_PROBE, self.step_count) if self._noisy else None
        states = np.full((N_ACTIONS, n_samples), self.state)
        actions = np.repeat(np.arange(N_ACTIONS)[:, None], n_samples, axis=1)
        return self._sample(states, actions, rng)

    def probe_sequences(self, horizon: int, n_samples: int) -> np.ndarray:
        """(A**T, n, T) cells visited by n trajectories of every action sequence of length T from
        the current cell, without moving; sequences in the order of :func:`action_sequences`."""
        rng = generator(self.seed, Stream.WORLD_PROBE, self.step_count) if self._noisy else None
        return trajectories(self._sample, self.state, horizon, n_samples, N_ACTIONS, rng)

    def try_outs(self, action: int, n_samples: int) -> np.ndarray:
        """(n,) next cells of trying ``action`` n times from the current cell, without moving,
        from the update stream (independent of every probe)."""
        rng = generator(self.seed, Stream.WORLD_UPDATE, self.step_count) if self._noisy else None
        return fresh_try_outs(self._sample, self.state, action_index(action), n_samples, rng)

    def step(self, action: int) -> Transition:
        """Execute an action: returns the transition and advances the step counter."""
        action = action_index(action)
        state, reset_to = self.state, -1
        if not self._random_steps:  # noiseless and lava-free: nothing to draw
            next_state = int(self.next_state_table[state, action])
        else:
            rng = generator(self.seed, Stream.WORLD_STEP, self.step_count)
            next_state = int(self._sample(np.array([state]), np.array([action]), rng)[0])
            reset_pick = int(self._resettable[rng.integers(len(self._resettable))])
            self.steps_in_lava, reset = trap_clock(
                self.steps_in_lava,
                self.grid.lava[state],
                self.grid.lava[next_state],
                self.lava_reset_after,
            )
            if reset:
                reset_to = reset_pick
        transition = Transition(self.step_count, state, action, next_state, reset_to)
        self.state = transition.state_after
        self.step_count += 1
        return transition


def fresh_try_outs(sample, state: int, action: int, n_samples: int, rng) -> np.ndarray:
    """(n,) next states of ``action`` tried n times from ``state``; ``sample(states, actions,
    rng)`` draws the next states of equal-shaped arrays."""
    return sample(np.full(n_samples, state), np.full(n_samples, action), rng)


def trap_clock(steps: int, from_trap: bool, into_trap: bool, reset_after: int) -> tuple[int, bool]:
    """The steps spent inside a trap after one step, and whether that step resets the agent: the
    paper's lava rule, for every world. A step into a trap from outside starts the count at 0,
    each further step inside adds one, and at ``reset_after`` the agent is reset (an unobserved
    jump), the count back to 0; a step outside a trap leaves the count alone."""
    if not into_trap:
        return steps, False
    steps = steps + 1 if from_trap else 0
    return (0, True) if steps >= reset_after else (steps, False)


def trajectories(sample, start: int, horizon: int, n_samples: int, n_actions: int, rng):
    """(A**T, n, T) states visited by n trajectories of every action sequence of length T from
    ``start`` (sequences in the order of :func:`action_sequences`); ``sample(states, actions,
    rng)`` draws the next states of equal-shaped arrays."""
    sequences = action_sequences(horizon, n_actions)
    states = np.full((len(sequences), n_samples), start)
    visited = np.empty((len(sequences), n_samples, horizon), dtype=np.int64)
    for k in range(horizon):
        actions = np.repeat(sequences[:, k:k + 1], n_samples, axis=1)
        states = sample(states, actions, rng)
        visited[:, :, k] = states
    return visited


def action_sequences(horizon: int, n_actions: int = N_ACTIONS) -> np.ndarray:
    """(A**T, T) every action sequence of length T, in the order of the composed channel's rows:
    row ``sum_k a_k * A**(k-1)`` is (a_1, ..., a_T), the first action the least significant digit.
    """
    index = np.arange(sequence_count(n_actions, horizon))  # refuses a horizon beyond the bound
    return np.stack([(index // n_actions**k) % n_actions for k in range(horizon)], axis=1)
