"""The T-step channel p(s_{T+1} | s, a_{1:T}) over all |A|^T action sequences.

Row k of a channel is the distribution of the state after executing action sequence k of
:func:`eg_ros.core.world.action_sequences` from the start state, i.e. ``e_s M[a_1] M[a_2] ... M[a_T]``.

Several channels that share one model except for a few rows (the hypothetical updates of the
candidate actions) are composed together: one batched matrix product per level for all of them, plus a
rank-one correction ``v[s] * delta`` for every changed row (s, a).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Default ceiling for the memory of the channels of one gains request.
DEFAULT_MAX_CHANNEL_BYTES = 2 * 1024**3


class ChannelTooLargeError(MemoryError):
    """A horizon whose channels would not fit in the memory allowed for them."""


def channel_bytes(n_actions: int, n_states: int, horizon: int, n_channels: int = 1) -> int:
    """Bytes of ``n_channels`` float64 channels of shape (A**T, S), counting the working copies of
    composition and Blahut-Arimoto (about three times the channels themselves)."""
    return 3 * 8 * n_channels * n_actions**horizon * n_states


def check_channel_fits(n_actions: int, n_states: int, horizon: int, n_channels: int = 1,
                       max_bytes: int = DEFAULT_MAX_CHANNEL_BYTES) -> None:
    """Raise ChannelTooLargeError saying how much memory the channels would need and how to proceed."""
    if int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon = {horizon} must be a whole number >= 1")
    needed = channel_bytes(n_actions, n_states, horizon, n_channels)
    if needed > max_bytes:
        raise ChannelTooLargeError(
            f"horizon {horizon} needs {n_channels} channel(s) of {n_actions}^{horizon} = {n_actions**horizon} "
            f"action sequences x {n_states} states, about {needed / 1024**3:.2f} GiB, more than the "
            f"{max_bytes / 1024**3:.2f} GiB allowed; use a shorter horizon or a smaller map")


@dataclass(frozen=True)
class RowChanges:
    """Rows of the model changed per candidate: candidate ``candidate[j]`` replaces row
    (``state[j]``, ``action[j]``) of the mean model by ``mean[action, state] + delta[j]``."""

    candidate: np.ndarray  # (J,) int
    state: np.ndarray      # (J,) int
    action: np.ndarray     # (J,) int
    delta: np.ndarray      # (J, S) float

    @staticmethod
    def none(n_states: int) -> "RowChanges":
        empty = np.zeros(0, dtype=np.int64)
        return RowChanges(empty, empty, empty, np.zeros((0, n_states)))


def reachable_states(support: np.ndarray, start: int, horizon: int) -> np.ndarray:
    """Sorted indices of the states a (S, S) bool ``support`` allows within ``horizon`` steps of ``start``:
    the only columns a T-step channel from ``start`` can have mass in."""
    reached = np.zeros(len(support), dtype=bool)
    reached[start] = True
    for _ in range(horizon):
        grown = reached | support[reached].any(axis=0)
        if (grown == reached).all():
            break
        reached = grown
    return np.flatnonzero(reached)


def compose_channels(mean: np.ndarray, start: int | np.ndarray, horizon: int, n_candidates: int,
                     changes: RowChanges | None = None) -> np.ndarray:
    """(C, A**T, S) T-step channels for C candidate models.

    Row ``sum_k a_k * A**(k-1)`` of a channel belongs to the action sequence (a_1, ..., a_T): the first
    action is the least significant digit (see :func:`eg_ros.core.world.action_sequences`).

    Args:
        mean: (A, S, S) row-stochastic transition matrices shared by all candidates.
        start: start state index, the same for every candidate, or (C,) one per candidate.
        horizon: T >= 1.
        n_candidates: C; a candidate without entries in ``changes`` uses ``mean`` unchanged.
        changes: per-candidate row replacements (see RowChanges); None for none.
    """
    n_actions, n_states, _ = mean.shape
    changes = RowChanges.none(n_states) if changes is None else changes
    # Layout (C, prefixes, S): appending an action makes it the most significant index, so every level is
    # one batched product into (C, A, prefixes, S) and a reshape without copying. (A (prefixes, C, S) layout
    # with one GEMM per action needed a transposed copy of the whole channel at the end, and composed 6
    # channels at T = 3 in 0.77 ms against 0.30 ms.)
    prefixes = np.zeros((n_candidates, 1, n_states))
    prefixes[np.arange(n_candidates), 0, start] = 1.0
    unique_pairs = len(np.unique(changes.action * n_candidates + changes.candidate)) == len(changes.candidate)
    for _ in range(horizon):
        count = prefixes.shape[1]
        extended = np.matmul(prefixes[:, None], mean[None])                         # (C, A, k, S)
        if len(changes.candidate):
            weights = prefixes[changes.candidate, :, changes.state]                   # (J, k): mass at the row
            correction = weights[:, :, None] * changes.delta[:, None, :]              # (J, k, S)
            if unique_pairs:
                extended[changes.candidate, changes.action] += correction
            else:
                np.add.at(extended, (changes.candidate, changes.action), correction)
        prefixes = extended.reshape(n_candidates, n_actions * count, n_states)
    return prefixes
