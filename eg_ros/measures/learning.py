"""How fast an explorer learns its world, where the world's exact tables are known: a measure
the paper's grid never allowed.

At a checkpoint of a run: the share of the reachable states and (s, a) pairs visited, the mean
total variation between the true rows and the model's posterior mean over every reachable (s, a),
and the mean absolute error of the learnt empowerment E^T against the exact one over the reachable
states (nats)."""

from __future__ import annotations

import functools

import numpy as np

from eg_ros.core.empowerment import empowerment_landscape, model_landscape
from eg_ros.core.forward_model import ForwardModel

#: The horizon of the empowerment whose error is measured, and the checkpoints it is measured at
#: (it costs up to a second a checkpoint on the larger worlds).
EMPOWERMENT_HORIZON = 2
EMPOWERMENT_AT = (1000, 5000, 20_000)
MEASURES = ("state_coverage", "pair_coverage", "model_error", "empowerment_error")


def reachable(table: np.ndarray, initial: np.ndarray) -> np.ndarray:
    """(S,) bool: the states reachable from the initial distribution's support under (A, S, S)
    ``table`` (a trap's reset leads back to that support, which is reachable already)."""
    reached = np.asarray(initial) > 0
    step = table.any(axis=0)
    while True:
        grown = reached | step[reached].any(axis=0)
        if (grown == reached).all():
            return reached
        reached = grown


@functools.lru_cache(maxsize=16)
def _exact_empowerment(key: bytes, shape: tuple, horizon: int) -> np.ndarray:
    # A copy: frombuffer's array is read-only, which numba compiles as a signature of its own (for
    # seconds, at the first run's end) where the set-up's kernels are writable arrays.
    table = np.frombuffer(key).reshape(shape).copy()
    return empowerment_landscape(table, horizon, max_iterations=5000).capacity


def exact_empowerment(table: np.ndarray, horizon: int = EMPOWERMENT_HORIZON) -> np.ndarray:
    """(S,) E^T of every state under the true ``table``, nats (once per table and process)."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    return _exact_empowerment(table.tobytes(), table.shape, horizon)


def model_error(model: ForwardModel, table: np.ndarray, states: np.ndarray) -> float:
    """Mean total variation, 0.5 sum |p - p_hat|, over every (s, a) of ``states``."""
    n_actions = table.shape[0]
    rows_state = np.repeat(states, n_actions)
    rows_action = np.tile(np.arange(n_actions), len(states))
    learnt = model.mean_rows(rows_state, rows_action)
    return float(0.5 * np.abs(learnt - table[rows_action, rows_state]).sum(axis=1).mean())


def checkpoint(
    model: ForwardModel,
    table: np.ndarray,
    reach: np.ndarray,
    pair_counts: np.ndarray,
    with_empowerment: bool,
) -> dict[str, float]:
    """Every one of MEASURES now (NaN for an empowerment error not asked for), from the
    executed (S, A) ``pair_counts``."""
    states = np.flatnonzero(reach)
    visited = pair_counts[states]
    measures = {
        "state_coverage": float((visited.sum(axis=1) > 0).mean()),
        "pair_coverage": float((visited > 0).mean()),
        "model_error": model_error(model, table, states),
        "empowerment_error": float("nan"),
    }
    if with_empowerment:
        learnt = model_landscape(model, EMPOWERMENT_HORIZON).capacity
        exact = exact_empowerment(table)
        measures["empowerment_error"] = float(np.abs(learnt - exact)[states].mean())
    return measures


#: A run's learning curve holds the world's (A, S, S) table in memory: only where it is this
#: small (bytes). Taxi's is 12 MB; a 100 x 100 room's would be 4 GB.
MAX_TABLE_BYTES = 2**27


def curve_steps(steps: int) -> list[int]:
    """The checkpoints of a run of ``steps`` steps: 10, 20, 50, 100, ... below it, then it."""
    marks, scale = [], 10
    while scale < steps:
        marks += [m for m in (scale, 2 * scale, 5 * scale) if m < steps]
        scale *= 10
    return marks + [steps] if steps > 0 else []


def run_curve(world, config, transitions: np.ndarray, try_outs: list[tuple[int, ...]]):
    """A run's learning curve from its record, or None for a run of no steps or a world with no
    known table (or one over MAX_TABLE_BYTES): the model rebuilt as the run's model node built
    it and measured at curve_steps; the empowerment error (nats) at the end alone, as it costs
    up to a second.

    ``transitions`` is the run's (steps, 4) [state, action, next_state, reset_to]; ``try_outs`` the
    next states the model learnt at each step instead of the transition (empty tuples if none)."""
    from eg_ros.core.models import forward_model

    if not len(transitions) or world.n_actions * world.n_states**2 * 8 > MAX_TABLE_BYTES:
        return None
    table = world.transition_matrices()
    if table is None:
        return None
    model = forward_model(world.shape, config.alpha, config.support, config.model_storage)
    # A grid world starts in one cell; a table world draws its start from a distribution.
    start = np.zeros(world.n_states)
    if len(transitions):
        start[int(transitions[0, 0])] = 1.0
    reach = reachable(table, getattr(world, "initial", start))
    pairs = np.zeros((world.n_states, world.n_actions), dtype=np.int64)
    marks = curve_steps(len(transitions))
    rows, done = [], 0
    for mark in marks:
        for step in range(done, mark):
            state, action, next_state, _ = map(int, transitions[step])
            pairs[state, action] += 1
            if try_outs[step]:
                model.update_many(state, action, np.asarray(try_outs[step], dtype=np.int64))
            else:
                model.update(state, action, next_state)
        done = mark
        rows.append(checkpoint(model, table, reach, pairs, with_empowerment=mark == marks[-1]))
    over_steps = [name for name in MEASURES if name != "empowerment_error"]
    return {
        "steps": marks,
        **{name: [row[name] for row in rows] for name in over_steps},
        "empowerment_error": rows[-1]["empowerment_error"],
        "empowerment_horizon": EMPOWERMENT_HORIZON,
    }
