"""The T-step channel p(s_{T+1} | s, a_{1:T}) over all |A|^T action sequences.

Row k of a channel is the distribution of the state after executing action sequence k of
:func:`eg_ros.core.world.action_sequences` from the start state, i.e. ``e_s M[a_1] M[a_2] ...
M[a_T]``.

Several channels that share one model except for a few rows (the hypothetical updates of the
candidate actions) are composed together: one pass per level for all of them, plus a rank-one
correction ``v[s] * delta`` for every changed row (s, a). Compiled with numba (see
:func:`_compose`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from eg_ros.settings import default

from .lazy_jit import njit
from .work_bounds import gib_text, power_text, product_at_most

#: Default ceiling for the memory of the channels of one gains request.
DEFAULT_MAX_CHANNEL_BYTES = default("max_channel_bytes")


class ChannelTooLargeError(MemoryError):
    """A horizon whose channels would not fit in the memory allowed for them."""


def channel_bytes(n_actions: int, n_states: int, horizon: int, n_channels: int = 1) -> int:
    """Bytes of ``n_channels`` float64 channels of shape (A**T, S), counting the working copies of
    composition and Blahut-Arimoto (about three times the channels themselves)."""
    return 3 * 8 * n_channels * n_actions**horizon * n_states


def check_channel_fits(
    n_actions: int,
    n_states: int,
    horizon: int,
    n_channels: int = 1,
    max_bytes: int = DEFAULT_MAX_CHANNEL_BYTES,
) -> None:
    """Raise ChannelTooLargeError saying how much memory the channels would need and how to
    proceed. Compares logarithms first, so a huge horizon costs nothing to refuse."""
    if int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon = {horizon} must be a whole number >= 1")
    fits = product_at_most(max_bytes, (24 * n_channels * n_states, 1), (n_actions, int(horizon)))
    if fits is None:
        needed = math.log(24 * n_channels * n_states) + int(horizon) * math.log(n_actions)
        raise ChannelTooLargeError(
            f"horizon {horizon} needs {n_channels} channel(s) of"
            f" {power_text(n_actions, int(horizon))} action sequences x {n_states} states, about"
            f" {gib_text(needed)}, more than the {max_bytes / 1024**3:.2f} GiB allowed;"
            " use a shorter horizon or a smaller map"
        )


@dataclass(frozen=True)
class RowChanges:
    """Rows of the model changed per candidate: candidate ``candidate[j]`` replaces row
    (``state[j]``, ``action[j]``) of the mean model by ``mean[action, state] + delta[j]``."""

    candidate: np.ndarray  # (J,) int
    state: np.ndarray  # (J,) int
    action: np.ndarray  # (J,) int
    delta: np.ndarray  # (J, S) float

    @staticmethod
    def none(n_states: int) -> "RowChanges":
        empty = np.zeros(0, dtype=np.int64)
        return RowChanges(empty, empty, empty, np.zeros((0, n_states)))


def reachable_states(support: np.ndarray, start: int, horizon: int) -> np.ndarray:
    """Sorted indices of the states a (S, S) bool ``support`` allows within ``horizon`` steps of
    ``start``: the only columns a T-step channel from ``start`` can have mass in."""
    reached = np.zeros(len(support), dtype=bool)
    reached[start] = True
    for _ in range(horizon):
        grown = reached | support[reached].any(axis=0)
        if (grown == reached).all():
            break
        reached = grown
    return np.flatnonzero(reached)


def batched_channels(mean: np.ndarray, horizon: int, max_bytes: int) -> Iterator[np.ndarray]:
    """The (B, A**T, S) T-step channels of every state under (A, S, S) ``mean``, in state order, in
    batches of consecutive states that fit ``max_bytes``."""
    n_actions, n_states, _ = mean.shape
    check_channel_fits(n_actions, n_states, horizon, 1, max_bytes)
    batch = max(1, min(n_states, max_bytes // channel_bytes(n_actions, n_states, horizon)))
    for first in range(0, n_states, batch):
        starts = np.arange(first, min(first + batch, n_states))
        yield compose_channels(mean, starts, horizon, len(starts))


def local_channels(
    mean: np.ndarray, horizon: int, cells_of: Callable[[int], np.ndarray]
) -> Iterator[np.ndarray]:
    """The (1, A**T, L) T-step channel of every state under (A, S, S) ``mean``, in state order,
    each on the sorted (L,) states ``cells_of(state)`` that hold all its mass (those within T
    steps): the capacities are those of the full channels, at L outputs instead of S."""
    for state in range(mean.shape[1]):
        cells = cells_of(state)
        local = mean[:, cells][:, :, cells]
        yield compose_channels(local, int(np.searchsorted(cells, state)), horizon, 1)


def compose_channels(
    mean: np.ndarray,
    start: int | np.ndarray,
    horizon: int,
    n_candidates: int,
    changes: RowChanges | None = None,
) -> np.ndarray:
    """(C, A**T, S) T-step channels for C candidate models.

    Row ``sum_k a_k * A**(k-1)`` of a channel belongs to the action sequence (a_1, ..., a_T): the
    first action is the least significant digit (see :func:`eg_ros.core.world.action_sequences`).

    Args:
        mean: (A, S, S) row-stochastic transition matrices shared by all candidates.
        start: start state index, the same for every candidate, or (C,) one per candidate.
        horizon: T >= 1.
        n_candidates: C; a candidate without entries in ``changes`` uses ``mean`` unchanged.
        changes: per-candidate row replacements (see RowChanges); None for none.
    """
    n_states = mean.shape[1]
    changes = RowChanges.none(n_states) if changes is None else changes
    starts = np.broadcast_to(np.asarray(start, dtype=np.int64), (n_candidates,)).copy()
    as_index = lambda values: np.ascontiguousarray(values, dtype=np.int64)  # noqa: E731
    return _compose(
        np.ascontiguousarray(mean, dtype=np.float64),
        starts,
        int(horizon),
        as_index(changes.candidate),
        as_index(changes.state),
        as_index(changes.action),
        np.ascontiguousarray(changes.delta, dtype=np.float64).reshape(
            len(changes.candidate), n_states
        ),
    )


@njit(cache=True)
def _level_row(
    mean: np.ndarray,
    a: int,
    s: int,
    offsets: np.ndarray,
    counts: np.ndarray,
    targets: np.ndarray,
    values: np.ndarray,
) -> None:
    """Row (a, s) of an (A, S, S) model as its smallest entry plus a sparse rest, into offsets[s,
    a] and the first counts[a, s] entries of targets[a, s] (next states) and values[a, s]. A learnt
    row is alpha's share on every state plus mass on the few states seen, so the rest is short."""
    row = mean[a, s]
    low = row.min()
    offsets[s, a] = low
    k = 0
    for t in range(len(row)):
        if row[t] != low:
            targets[a, s, k] = t
            values[a, s, k] = row[t] - low
            k += 1
    counts[a, s] = k


@njit(cache=True)
def _compose(
    mean: np.ndarray,
    starts: np.ndarray,
    horizon: int,
    candidate: np.ndarray,
    state: np.ndarray,
    action: np.ndarray,
    delta: np.ndarray,
) -> np.ndarray:
    """compose_channels, compiled. Each level extends every prefix row p by every action a as p M_a
    = (p . offsets_a) + sum_s p_s rest_a(s): about 3 S operations a row instead of BLAS's S^2; then
    the rank-one correction prefix_s * delta of every changed row (s, a) of a candidate.

    The prefixes are held transposed, (C, S, k): the masses of all k prefixes at one state are
    contiguous, so each sparse entry of the model updates them in one vector operation. Every
    output element still receives the same products in the same order as a row-by-row pass (states
    ascending, then entries), so the channels are the same to the bit as row by row, which is
    several times slower."""
    n_actions, n_states, _ = mean.shape
    n_candidates = len(starts)
    # Rows are split (see _level_row) only where a prefix has mass: at T = 1 the start's rows
    # alone. An unsplit row's offset stays 0 and meets only prefixes of mass 0, adding nothing.
    offsets = np.zeros((n_states, n_actions))
    counts = np.zeros((n_actions, n_states), dtype=np.int64)
    targets = np.empty((n_actions, n_states, n_states), dtype=np.int64)
    values = np.empty((n_actions, n_states, n_states))
    split = np.zeros(n_states, dtype=np.bool_)
    reached = np.zeros(n_states, dtype=np.bool_)
    prefixes = np.zeros((n_candidates, n_states, 1))
    for c in range(n_candidates):
        prefixes[c, starts[c], 0] = 1.0
    for _ in range(horizon):
        n_prefixes = prefixes.shape[2]
        # (C, S, A, k): appending an action makes it the most significant index of the next level's
        # prefixes.
        extended = np.empty((n_candidates, n_states, n_actions, n_prefixes))
        base = np.empty((n_actions, n_prefixes))
        for c in range(n_candidates):
            masses = prefixes[c]
            for s in range(n_states):
                reached[s] = False
                for i in range(n_prefixes):
                    if masses[s, i] != 0.0:
                        reached[s] = True
                        break
                if reached[s] and not split[s]:
                    split[s] = True
                    for a in range(n_actions):
                        _level_row(mean, a, s, offsets, counts, targets, values)
            # Terms of prefixes without mass at s are exact zeros; leaving them out changes no bit.
            base[:] = 0.0
            for s in range(n_states):
                if reached[s]:
                    for a in range(n_actions):
                        offset = offsets[s, a]
                        for i in range(n_prefixes):
                            base[a, i] += masses[s, i] * offset
            for t in range(n_states):
                extended[c, t] = base
            for s in range(n_states):
                if reached[s]:
                    for a in range(n_actions):
                        for j in range(counts[a, s]):
                            row, value = extended[c, targets[a, s, j], a], values[a, s, j]
                            for i in range(n_prefixes):
                                row[i] += masses[s, i] * value
        for j in range(len(candidate)):
            c, s, a = candidate[j], state[j], action[j]
            weights = prefixes[c, s]  # the prefixes' masses at the changed row
            for t in range(n_states):
                row, change = extended[c, t, a], delta[j, t]
                for i in range(n_prefixes):
                    row[i] += weights[i] * change  # a weight of 0 adds an exact zero
        prefixes = extended.reshape(n_candidates, n_states, n_actions * n_prefixes)
    # Back to rows of sequences. Reading down a column touches one cache line per state, and the
    # next 7 rows reuse them (numba's generic strided copy of the transpose is far slower).
    n_rows = prefixes.shape[2]
    channels = np.empty((n_candidates, n_rows, n_states))
    for c in range(n_candidates):
        for r in range(n_rows):
            for t in range(n_states):
                channels[c, r, t] = prefixes[c, t, r]
    return channels
