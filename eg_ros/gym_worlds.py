"""Worlds from Gymnasium environments: ``world: gymnasium:<env id>``, with ``world_options`` the
env's ``make`` keyword arguments as JSON.

- An env whose observation and action spaces are Discrete and which carries its exact table
  (``env.unwrapped.P``, as the toy-text envs FrozenLake, CliffWalking and Taxi do) becomes a
  :class:`eg_ros.core.tabular_world.TabularWorld` of that table: try-outs and truth come from it.
- Such an env without a table becomes a :class:`CopiedEnvWorld`: it steps the env itself and
  draws try-outs from copies of it.
- A MiniGrid navigation env becomes a TabularWorld over the agent's state (cell, direction) and
  the three navigation actions, its table read by stepping a copy of the env from every state.
  Taken: an env whose grid, after its seeded reset, holds only walls, floor, goals and lava (Empty,
  FourRooms, LavaGap, LavaCrossing, SimpleCrossing, DistShift, the WFC mazes). Refused: an env
  with doors, keys, balls or boxes, whose state is more than the agent's cell and direction.

An env's terminal states are traps: handled as the paper handles lava (see TabularWorld). gymnasium
and minigrid are imported only by a process whose world is one (minigrid imports pygame for its
rendering, which no run opens)."""

from __future__ import annotations

import copy
import json
import os

import numpy as np

from eg_ros.core.gridmap import MapError, parse_map
from eg_ros.core.rng import Stream, generator
from eg_ros.core.shape import WorldShape
from eg_ros.core.tabular_world import TabularWorld
from eg_ros.core.world import Transition, trap_clock

PREFIX = "gymnasium:"
#: Action names of the envs whose actions have names (by the env's name, before its version).
ACTION_NAMES = {
    "FrozenLake": ("left", "down", "right", "up"),
    "CliffWalking": ("up", "right", "down", "left"),
    "Taxi": ("south", "north", "east", "west", "pickup", "dropoff"),
}
#: Options under which a toy-text env's step() departs from its table P, by a hidden state the
#: observation does not hold: the env is then no finite MDP of its observations, and P no truth.
OFF_TABLE_OPTIONS = {
    "fickle_passenger": (
        "Taxi's passenger may change destination after the first move, outside its table P and by"
        " a flag the observation does not hold, so its observations are no finite MDP's states"
    ),
}
#: MiniGrid's navigation actions (of its seven; the rest do nothing on a navigation env).
MINIGRID_ACTIONS = ("left", "right", "forward")
MINIGRID_STATIC = {"wall", "floor", "goal", "lava"}
MINIGRID_TRAPS = {"goal", "lava"}


class WorldError(ValueError):
    """An env that cannot be a world, with the reason (gymnasium's own message included)."""


def is_gymnasium(world: str) -> bool:
    return world.startswith(PREFIX)


def world_options(text: str, world: str) -> dict:
    """The ``make`` keyword arguments of ``world_options`` (JSON, '' for none)."""
    if not text.strip():
        return {}
    try:
        options = json.loads(text)
    except json.JSONDecodeError as error:
        raise WorldError(
            f"world_options '{text}' is not valid JSON ({error.msg}); give the env's make"
            ' keyword arguments, e.g. {"map_name": "8x8", "is_slippery": true}'
        ) from None
    if not isinstance(options, dict):
        raise WorldError(f"world_options '{text}' must be a JSON object of keyword arguments")
    if not is_gymnasium(world):
        raise WorldError(
            f"world_options apply to a world 'gymnasium:<env id>', not '{world}'; leave them ''"
        )
    return options


def make_env(env_id: str, options: dict):
    """``gymnasium.make(env_id, **options)``; WorldError with gymnasium's message otherwise."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import gymnasium

    if env_id.startswith(("MiniGrid-", "BabyAI-")):
        import minigrid  # noqa: F401  (registers its envs)
    try:
        return gymnasium.make(env_id, **options)
    except Exception as error:  # noqa: BLE001  (gymnasium's errors, an env's TypeError, ...)
        raise WorldError(
            f"{PREFIX}{env_id} with world_options {json.dumps(options)} cannot be made:"
            f" {type(error).__name__}: {error}"
        ) from None


def make_gymnasium_world(
    world: str, options_text: str, lava_reset_after: int, seed: int, max_states: int
):
    """The world of ``gymnasium:<env id>`` (see the module docstring)."""
    env_id = world[len(PREFIX):]
    env = make_env(env_id, world_options(options_text, world))
    unwrapped = env.unwrapped
    name = f"{PREFIX}{env_id}"
    if hasattr(unwrapped, "agent_pos") and hasattr(unwrapped, "grid"):
        return minigrid_world(env, name, lava_reset_after, seed, max_states)
    from gymnasium.spaces import Discrete

    spaces = (env.observation_space, env.action_space)
    if not all(isinstance(space, Discrete) for space in spaces):
        raise WorldError(
            f"{name}: observations {env.observation_space} and actions {env.action_space} must"
            " both be Discrete (a finite MDP); MiniGrid's navigation envs are taken through the"
            " agent's cell and direction"
        )
    n_states = int(env.observation_space.n)
    if n_states > max_states:
        raise WorldError(
            f"{name} has {n_states} states, more than max_free_cells = {max_states}; raise it"
        )
    names = ACTION_NAMES.get(env_id.split("-v")[0], None)
    names = names or tuple(f"action {a}" for a in range(int(env.action_space.n)))
    for flag, why in OFF_TABLE_OPTIONS.items():
        if getattr(unwrapped, flag, False):
            raise WorldError(f"{name} with {flag} = true: {why}; leave {flag} false")
    if hasattr(unwrapped, "P"):
        return table_world(unwrapped, name, names, lava_reset_after, seed)
    return CopiedEnvWorld(env, name, names, lava_reset_after, seed)


def table_world(unwrapped, name: str, names, lava_reset_after: int, seed: int) -> TabularWorld:
    """A TabularWorld of a toy-text env's ``P[s][a]``: (probability, next state, reward,
    terminated) lists; a state some transition enters terminated is a trap."""
    n_states, n_actions = int(unwrapped.observation_space.n), int(unwrapped.action_space.n)
    table = np.zeros((n_actions, n_states, n_states))
    traps = np.zeros(n_states, dtype=bool)
    for s in range(n_states):
        for a in range(n_actions):
            for probability, next_state, _, terminated in unwrapped.P[s][a]:
                table[a, s, int(next_state)] += probability
                traps[int(next_state)] |= bool(terminated) and probability > 0
    initial = getattr(unwrapped, "initial_state_distrib", None)
    if initial is None:
        state, _ = unwrapped.reset(seed=seed)
        initial = np.eye(n_states)[int(state)]
    grid, cells = toy_text_grid(unwrapped, name, traps)
    return TabularWorld(
        name, table, names, initial, traps, grid, cells, lava_reset_after, seed
    )


def toy_text_grid(unwrapped, name: str, traps: np.ndarray):
    """The map of a toy-text env laid out on a grid of one cell per state, row-major (FrozenLake's
    ``desc``, CliffWalking's ``shape``): its traps drawn as lava. (None, None) otherwise."""
    if hasattr(unwrapped, "desc"):
        rows, columns = np.asarray(unwrapped.desc).shape
    elif hasattr(unwrapped, "shape") and len(unwrapped.shape) == 2:
        rows, columns = unwrapped.shape
    else:
        return None, None
    if rows * columns != len(traps):
        return None, None
    cells = np.where(traps.reshape(rows, columns), "L", ".")
    if traps.all():
        return None, None
    text = "\n".join(
        ["#" * (columns + 2)] + [f"#{''.join(row)}#" for row in cells] + ["#" * (columns + 2)]
    )
    return parse_map(text, name, len(traps)), np.arange(len(traps))


def minigrid_world(env, name: str, lava_reset_after: int, seed: int, max_states: int):
    """A TabularWorld of a MiniGrid navigation env over (cell, direction): state 4 c + d of the
    c-th free cell (row by row) facing d, its table read by stepping the env from every state."""
    unwrapped = env.unwrapped
    unwrapped.reset(seed=seed)
    kinds = {
        unwrapped.grid.get(x, y).type
        for x in range(unwrapped.width)
        for y in range(unwrapped.height)
        if unwrapped.grid.get(x, y) is not None
    }
    if kinds - MINIGRID_STATIC or unwrapped.carrying is not None:
        raise WorldError(
            f"{name} holds {', '.join(sorted(kinds - MINIGRID_STATIC))}: its state is more than"
            " the agent's cell and direction. eg_ros takes MiniGrid's navigation envs, whose"
            " grid holds only walls, floor, goals and lava (Empty, FourRooms, LavaGap,"
            " LavaCrossing, SimpleCrossing, DistShift)"
        )
    text, traps_at = [], set()
    for y in range(unwrapped.height):
        row = ""
        for x in range(unwrapped.width):
            cell = unwrapped.grid.get(x, y)
            if cell is not None and cell.type == "wall":
                row += "#"
            elif cell is not None and cell.type in MINIGRID_TRAPS:
                row, _ = row + "L", traps_at.add((x, y))
            else:
                row += "."
        text.append(row)
    try:
        grid = parse_map("\n".join(text), name, max(1, max_states // 4))
    except MapError as error:
        raise WorldError(f"{name}: {error}") from None
    start_cell = grid.state_of(*(int(v) for v in unwrapped.agent_pos))
    start = 4 * start_cell + int(unwrapped.agent_dir)
    n_states = 4 * grid.n_states
    table = np.zeros((len(MINIGRID_ACTIONS), n_states, n_states))
    probe = copy.deepcopy(unwrapped)
    for c, (x, y) in enumerate(grid.cells):
        for d in range(4):
            for a in range(len(MINIGRID_ACTIONS)):
                probe.agent_pos, probe.agent_dir = (int(x), int(y)), d
                probe.step(a)
                after = grid.state_of(*(int(v) for v in probe.agent_pos))
                table[a, 4 * c + d, 4 * after + int(probe.agent_dir)] = 1.0
    traps = np.repeat(grid.lava, 4)
    initial = np.eye(n_states)[start]
    return TabularWorld(
        name,
        table,
        MINIGRID_ACTIONS,
        initial,
        traps,
        grid,
        np.repeat(np.arange(grid.n_states), 4),
        lava_reset_after,
        seed,
    )


class CopiedEnvWorld:
    """A Discrete env without a table: it steps the env itself, and each try-out steps a copy of
    it whose random generator is seeded by (seed, step, action, try-out). A terminal state is a
    sink for ``lava_reset_after`` actions (observed), then the env is reset (unobserved); a
    truncated episode is reset at once. Its truth is unknown: no transition matrices."""

    def __init__(self, env, name: str, names, lava_reset_after: int, seed: int) -> None:
        self.env, self.unwrapped = env, env.unwrapped
        self.name, self.action_names = name, tuple(names)
        self.n_states = int(env.observation_space.n)
        self.n_actions = int(env.action_space.n)
        self.lava_reset_after, self.seed = int(lava_reset_after), int(seed)
        self._restart()

    def _restart(self) -> None:
        state, _ = self.unwrapped.reset(seed=self.seed)
        self.state, self.step_count, self.steps_in_trap = int(state), 0, 0
        self._episodes, self._terminal = 1, False

    @property
    def shape(self) -> WorldShape:
        every = np.arange(self.n_states)
        return WorldShape(
            self.name,
            self.n_states,
            self.action_names,
            tuple(every for _ in range(self.n_states)),
            np.zeros(self.n_states, dtype=bool),
        )

    def transition_matrices(self) -> None:
        return None

    def _reset(self) -> int:
        seed = int(generator(self.seed, Stream.WORLD_START, self._episodes).integers(2**31))
        self._episodes += 1
        state, _ = self.unwrapped.reset(seed=seed)
        return int(state)

    def _try(self, action: int, k: int, stream: Stream = Stream.WORLD_PROBE) -> int:
        if self._terminal:
            return self.state  # a sink
        twin = copy.deepcopy(self.unwrapped)
        twin.np_random = generator(self.seed, stream, self.step_count * 4096 + k)
        state, *_ = twin.step(action)
        return int(state)

    def try_outs(self, action: int, n_samples: int) -> np.ndarray:
        if not 0 <= int(action) < self.n_actions:
            raise ValueError(f"action index {action} out of range 0..{self.n_actions - 1}")
        return np.array(
            [self._try(int(action), k, Stream.WORLD_UPDATE) for k in range(n_samples)],
            dtype=np.int64,
        )

    def probe(self, n_samples: int) -> np.ndarray:
        return np.array(
            [[self._try(a, a * n_samples + k) for k in range(n_samples)]
             for a in range(self.n_actions)],
            dtype=np.int64,
        )

    def probe_sequences(self, horizon: int, n_samples: int) -> np.ndarray:
        raise WorldError(
            f"{self.name} has no table: the sequence objective's try-outs need one"
            " (use objective 'action' or gain_mode 'predictive')"
        )

    def step(self, action: int) -> Transition:
        if not 0 <= int(action) < self.n_actions:
            raise ValueError(f"action index {action} out of range 0..{self.n_actions - 1}")
        state, reset_to = self.state, -1
        was_terminal, truncated = self._terminal, False
        if was_terminal:
            next_state = state  # a sink
        else:
            observed, _, self._terminal, truncated, _ = self.unwrapped.step(int(action))
            next_state = int(observed)
        # A terminal state is a trap: the rule of every world's lava.
        self.steps_in_trap, reset = trap_clock(
            self.steps_in_trap, was_terminal, self._terminal, self.lava_reset_after
        )
        if reset or (truncated and not self._terminal):
            reset_to, self._terminal = self._reset(), False
        transition = Transition(self.step_count, state, int(action), next_state, reset_to)
        self.state = transition.state_after
        self.step_count += 1
        return transition

    def resume(self, transitions: list[Transition]) -> None:
        """Replay the recorded actions from the seeded reset: the env's own state is not in the
        record."""
        self._restart()
        for transition in transitions:
            replayed = self.step(transition.action)
            if replayed != transition:
                raise ValueError(
                    f"recorded step {transition.step} ({transition}) does not replay: {replayed}"
                )
