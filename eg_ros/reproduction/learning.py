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
    table = np.frombuffer(key).reshape(shape)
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
