"""The forward model of :mod:`eg_ros.core.dirichlet` without its (A, S, S) arrays, for large maps.

Under the ``neighbours`` support the counts are kept by slot of each state's support, an (S, A, K)
array (K: the largest support, at most five); under ``all``, per visited (s, a), a dict of the next
states seen and their counts, so memory grows with what was observed. Every number
the criteria read is computed by the dense model's own formulas, elementwise and in the same order
(the row's prior total is its (S,) prior row summed as the dense model sums it), so the two models
give the same numbers to the bit and the explorer the same decisions.

Channels are composed over few states (:meth:`SparseDirichletModel.channel_model`). Under the
``neighbours`` support these are the cells within T steps of the start, as for the dense model.
Under ``all`` they are the states the channel can tell apart (every state with an observed row,
every state observed as a next state, the start and the candidates' sample targets) plus one
*rest* state standing for all others. The rest are strongly lumpable: every row gives each of them
the same mass (its prior share) and each of their rows is the uniform prior. Their output columns
are then equal in every row, and merging equal outputs leaves I(X; Y) unchanged: a merged column
of k columns c(x) adds -k q log k to both H(Y) and H(Y|X) (q the mean of c under the source).
Blahut-Arimoto's update is unchanged too: k c log(c / q) = (k c) log(k c / (k q)).

The capacities and gains agree with the dense model's to rounding, not to the bit; the decisions
agree except where two candidates' gains lie within rounding of the tie tolerance. How eqs. (11)
and (12) split a gain is not invariant under merging outputs, so under ``all`` the recorded
decomposition is that of the merged channel."""

from __future__ import annotations

from typing import Iterator

import numpy as np

from .channel import compose_channels
from .forward_model import ForwardModel, check_alpha, draw_dirichlet_rows
from .lazy_jit import njit


class SparseDirichletModel(ForwardModel):
    """Dirichlet(alpha) posteriors of the one-step forward model, counts per visited (s, a)."""

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        alpha: float,
        neighbours: list[np.ndarray] | None = None,
    ):
        """``neighbours``: per state the sorted (k,) states its rows may reach (the
        ``neighbours`` support), or None for every state (``all``)."""
        self.n_states, self.n_actions = int(n_states), int(n_actions)
        self.alpha = check_alpha(alpha)
        self.neighbours = neighbours
        self.full_support = neighbours is None
        # Under `all`, the counts of every observed row: s * A + a -> {s': count}, and its total.
        self._counts: dict[int, dict[int, float]] = {}
        self._totals: dict[int, float] = {}
        # The `all` support's prior total, the same for every row.
        self._full_prior_total = float(self.prior_row(0).sum()) if neighbours is None else None
        self._arrivals = np.zeros(self.n_states)
        self.n_updates = 0
        if neighbours is not None:
            # (S, K) each state's support, padded with -1: the geometry, like the world's own
            # table of moves. An observed row also keeps its counts in this order (K,).
            width = max(len(near) for near in neighbours)
            self._slots = np.full((self.n_states, width), -1, dtype=np.int64)
            for s, near in enumerate(neighbours):
                self._slots[s, : len(near)] = near
            # Under `neighbours`, the counts of every row by slot, (S, A, K), and their totals
            # (S, A): the only copy, at 8 (K + 1) bytes per (s, a), far below the dense (A, S, S).
            self._slot_counts = np.zeros((self.n_states, self.n_actions, width))
            self._slot_totals = np.zeros((self.n_states, self.n_actions))
            self._slot_of: dict[int, dict[int, int]] = {}  # s -> {s': its slot}, as needed
            self._prior_total_of = np.full(self.n_states, np.nan)  # prior_total, as known
            self._reach: dict[tuple[int, int], np.ndarray] = {}  # _within's answers

    # -- the dense model's numbers, row by row
    def prior_row(self, state: int) -> np.ndarray:
        """(S,) the Dirichlet prior of every row of ``state``: alpha on its support."""
        if self.neighbours is None:
            return np.full(self.n_states, self.alpha)
        row = np.zeros(self.n_states)
        row[self.neighbours[state]] = self.alpha
        return row

    def prior_total(self, state: int) -> float:
        """The prior's total of a row of ``state``, summed over (S,) as the dense model sums it
        (the order of a floating-point sum decides its last bit)."""
        if self._full_prior_total is not None:
            return self._full_prior_total
        total = self._prior_total_of[state]
        if np.isnan(total):
            total = self._prior_total_of[state] = float(self.prior_row(state).sum())
        return float(total)

    def count_row(self, state: int, action: int) -> np.ndarray:
        """(S,) counts of row (state, action)."""
        row = np.zeros(self.n_states)
        if self.neighbours is not None:
            near = self.neighbours[state]
            row[near] = self._slot_counts[state, action, : len(near)]
            return row
        seen = self._counts.get(state * self.n_actions + action)
        if seen:
            row[list(seen)] = list(seen.values())
        return row

    def total(self, state: int, action: int) -> float:
        if self.neighbours is not None:
            return float(self._slot_totals[state, action])
        return self._totals.get(state * self.n_actions + action, 0.0)

    def _count(self, state: int, action: int, next_state: int) -> float:
        """The count of state --action--> next_state."""
        if self.neighbours is not None:
            slot = self._slots_of(state).get(next_state)
            return 0.0 if slot is None else float(self._slot_counts[state, action, slot])
        return self._counts.get(state * self.n_actions + action, {}).get(next_state, 0.0)

    def _slots_of(self, state: int) -> dict[int, int]:
        """{s': its slot} of the support of ``state``."""
        known = self._slot_of.get(state)
        if known is None:
            near = self.neighbours[state].tolist()
            known = self._slot_of[state] = dict(zip(near, range(len(near))))
        return known

    def update(self, state: int, action: int, next_state: int, count: float = 1.0) -> None:
        """Add ``count`` observations of state --action--> next_state."""
        s, a = self.check_state(state), self.check_action(action)
        s_next = self.check_state(next_state, "next state")
        if self.neighbours is not None:
            slot = self._slots_of(s).get(s_next)
            if slot is None:
                raise ValueError(
                    f"transition {s} -> {s_next} lies outside the model's support (state {s_next}"
                    f" is not next to state {s}); use the support 'all' for this world"
                )
            self._slot_counts[s, a, slot] += count
            self._slot_totals[s, a] += count
        else:
            key = s * self.n_actions + a
            row = self._counts.setdefault(key, {})
            row[s_next] = row.get(s_next, 0.0) + count
            self._totals[key] = self._totals.get(key, 0.0) + count
        self._arrivals[s_next] += count
        self.n_updates += 1

    def posterior(
        self,
        states: np.ndarray | int,
        actions: np.ndarray | int,
        columns: np.ndarray | None = None,
    ) -> np.ndarray:
        """(..., S) Dirichlet parameters (counts + prior) of the rows (states, actions); (..., L)
        on sorted ``columns`` (L,) holding their supports."""
        states, actions = np.broadcast_arrays(np.asarray(states), np.asarray(actions))
        if self.neighbours is not None:
            rows = self._support_rows(states.ravel(), actions.ravel(), columns, False)
            return rows.reshape(states.shape + rows.shape[-1:])
        rows = np.array([
            self.count_row(int(s), int(a)) + self.prior_row(int(s))
            for s, a in zip(states.ravel(), actions.ravel())
        ]).reshape(states.shape + (self.n_states,))
        return rows if columns is None else rows[..., columns]

    def mean_row(self, state: int, action: int, added: np.ndarray | None) -> np.ndarray:
        """(S,) posterior mean of p(. | state, action) after adding ``added`` (S,) counts."""
        counts, total = self.count_row(state, action), self.total(state, action)
        if added is not None:
            counts, total = counts + added, total + added.sum()
        return (counts + self.prior_row(state)) / (total + self.prior_total(state))

    def mean_rows(
        self, states: np.ndarray, actions: np.ndarray, columns: np.ndarray | None = None
    ) -> np.ndarray:
        """(J, S) posterior means of the rows (states[j], actions[j]); (J, L) on sorted
        ``columns`` (L,) holding their supports."""
        if self.neighbours is not None:
            return self._support_rows(states, actions, columns, True)
        rows = np.array(
            [self.mean_row(int(s), int(a), None) for s, a in zip(states, actions)]
        ).reshape(len(states), self.n_states)
        return rows if columns is None else rows[:, columns]

    def local_states(self, state: int, horizon: int) -> np.ndarray | None:
        """Sorted (L,) states within ``horizon`` steps of ``state`` on the support (None under
        ``all``)."""
        return None if self.neighbours is None else self._within(state, horizon)

    def mean_at(self, actions: np.ndarray, states: np.ndarray, next_states: np.ndarray):
        """Posterior means p(next_states | states, actions), elementwise over equal shapes."""
        actions, states, next_states = np.broadcast_arrays(actions, states, next_states)
        values = np.empty(states.shape)
        flat = values.reshape(-1)
        for i, (a, s, t) in enumerate(zip(actions.ravel(), states.ravel(), next_states.ravel())):
            s, a, t = int(s), int(a), int(t)
            prior = self.alpha if self.neighbours is None or t in self._slots_of(s) else 0.0
            flat[i] = (self._count(s, a, t) + prior) / (self.total(s, a) + self.prior_total(s))
        return values

    def arrival_counts(self) -> np.ndarray:
        """(S,) how often each state was observed as a next state."""
        return self._arrivals.copy()

    def draw_rows(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """(K, S) theta ~ Dir(posterior) per row, drawn exactly as the dense model draws them."""
        return draw_dirichlet_rows(self.posterior(states, actions), rng)

    def nonzero_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """The observed counts as flat indices into an (A, S, S) array and their (K,) values, in
        index order."""
        n_states, n_actions = self.n_states, self.n_actions
        if self.neighbours is not None:
            s, a, slot = np.nonzero(self._slot_counts)
            keys = (a * n_states + s) * n_states + self._slots[s, slot]
            order = np.argsort(keys, kind="stable")
            return keys[order].astype(np.int64), self._slot_counts[s, a, slot][order]
        keys, values = [], []
        for key, row in self._counts.items():
            s, a = divmod(key, n_actions)
            for t, value in row.items():
                if value:
                    keys.append((a * n_states + s) * n_states + t)
                    values.append(value)
        order = np.argsort(keys, kind="stable")
        return np.asarray(keys, dtype=np.int64)[order], np.asarray(values, dtype=float)[order]

    def observed_rows(self) -> int:
        """How many (s, a) have counts: what the model's memory grows with under ``all``."""
        if self.neighbours is not None:
            return int(np.count_nonzero(self._slot_totals))
        return len(self._counts)

    def load_counts(self, indices: np.ndarray, values: np.ndarray) -> None:
        """Add (K,) ``values`` at flat (A, S, S) ``indices`` (a snapshot's) to an empty model."""
        n_states = self.n_states
        for index, value in zip(np.asarray(indices, dtype=np.int64), values):
            a, rest = divmod(int(index), n_states * n_states)
            s, t = divmod(rest, n_states)
            self.update(s, a, t, float(value))
        self.n_updates = int(round(float(np.sum(values))))

    def landscape_outputs(self, horizon: int) -> int:
        """The cells within T steps (neighbours support), or the observed states, the start and
        the merged rest (``all``): see :meth:`channel_model`."""
        if self.neighbours is not None:
            return max(len(self._within(state, horizon)) for state in range(self.n_states))
        observed = {key // self.n_actions for key in self._counts}
        for row in self._counts.values():
            observed.update(row)
        return min(self.n_states, len(observed) + 2)

    def landscape_channels(self, horizon: int, max_channel_bytes: int) -> Iterator[np.ndarray]:
        """The (1, A**T, L) T-step channel of each state in turn, on its few states (see
        :meth:`channel_model`): one at a time, each far below ``max_channel_bytes``."""
        nothing = np.zeros(0, dtype=np.int64)
        for state in range(self.n_states):
            mean, start, *_ = self.channel_model(
                state, horizon, nothing, nothing, np.zeros((0, self.n_states))
            )
            yield compose_channels(mean, start, horizon, 1)

    # -- channels over few states
    def channel_model(
        self,
        state: int,
        horizon: int,
        targets: np.ndarray,
        rows_state: np.ndarray,
        deltas: np.ndarray,
        local: bool = False,
    ):
        """The mean model, start and row changes to compose T-step channels from ``state`` on few
        states: (A, L, L) mean, the start's position, the kept changes' (J',) positions of their
        states, their (J', L) deltas, and the (J,) bool of which changes were kept.

        ``targets`` are the states the candidates' samples reach; ``deltas`` (J, S) change rows
        (``rows_state``, ...) of the mean, or (J, L) on local_states(state, horizon) if
        ``local``."""
        if self.neighbours is not None:
            cells = self._within(state, horizon)
            rest = 0
        elif local:
            raise ValueError("local deltas need the neighbours support (local_states is None)")
        else:
            observed = {key // self.n_actions for key in self._counts}
            for row in self._counts.values():
                observed.update(row)
            observed.update(int(t) for t in targets)
            observed.update(int(s) for s in rows_state)
            observed.add(int(state))
            cells = np.array(sorted(observed), dtype=np.int64)
            rest = self.n_states - len(cells)
        position = np.full(self.n_states, -1)
        position[cells] = np.arange(len(cells))
        size = len(cells) + (1 if rest else 0)
        mean = np.zeros((self.n_actions, size, size))
        if self.neighbours is not None:
            self._fill_neighbours(mean, cells, position)
        else:
            self._fill_all(mean, cells, position, rest)
        if rest:
            uniform = self.alpha / self.prior_total(0)
            mean[:, -1, :-1] = uniform
            mean[:, -1, -1] = rest * uniform
        kept = position[rows_state] >= 0
        local_deltas = deltas[kept] if local else deltas[kept][:, cells]
        if rest:
            # Every rest column of a changed row moves by the same amount (its prior share).
            outside = np.ones(self.n_states, dtype=bool)
            outside[cells] = False
            first = int(np.flatnonzero(outside)[0])
            local_deltas = np.concatenate(
                [local_deltas, rest * deltas[kept][:, first:first + 1]], axis=1
            )
        return mean, int(position[state]), position[rows_state[kept]], local_deltas, kept

    def _fill_neighbours(self, mean: np.ndarray, local: np.ndarray, position: np.ndarray) -> None:
        """Rows of ``local`` states over ``local`` columns into ``mean`` (A, L, L): the neighbours
        support's rows have at most K entries each."""
        _fill_neighbour_rows(
            mean,
            local,
            position,
            self._slots,
            self._slot_counts,
            self._slot_totals,
            self._prior_totals_at(local),
            self.alpha,
        )

    def _fill_all(
        self, mean: np.ndarray, local: np.ndarray, position: np.ndarray, rest: int
    ) -> None:
        """Rows of ``local`` states over ``local`` columns (and ``rest`` merged ones, the last
        column) into ``mean`` under the ``all`` support: every observed state is local."""
        n_actions, n = self.n_actions, len(local)
        prior_total = self.prior_total(0)
        row_totals = np.full((n_actions, n), prior_total)
        numerators = np.full((n_actions, n, n), self.alpha)
        for key, seen in self._counts.items():
            u, a = divmod(key, n_actions)
            i = position[u]
            # Elementwise as the dense model: (count + alpha) / (total + prior total).
            row_totals[a, i] = self._totals[key] + prior_total
            numerators[a, i, position[list(seen)]] = np.array(list(seen.values())) + self.alpha
        mean[:, :n, :n] = numerators / row_totals[:, :, None]
        if rest:
            mean[:, :n, -1] = rest * (self.alpha / row_totals)

    def _support_rows(
        self, states: np.ndarray, actions: np.ndarray, columns: np.ndarray | None, means: bool
    ) -> np.ndarray:
        """(J, S) rows (states[j], actions[j]) under the neighbours support, or (J, L) on sorted
        ``columns`` (L,): their Dirichlet parameters, or with ``means`` their posterior means."""
        # Fresh writable int64 copies: numba compiles anew for a read-only or other-typed array.
        s = np.array(states, dtype=np.int64).ravel()
        a = np.array(actions, dtype=np.int64).ravel()
        width = self.n_states if columns is None else len(columns)
        on = np.array([] if columns is None else columns, dtype=np.int64)
        if means and np.isnan(self._prior_total_of[s]).any():
            self._prior_totals_at(s)  # the kernel reads them
        rows = np.zeros((len(s), width))
        inside = _fill_support_rows(
            rows,
            s,
            a,
            on,
            columns is not None,
            self._slots,
            self._slot_counts,
            self._slot_totals,
            self._prior_total_of,
            self.alpha,
            means,
        )
        if not inside:
            raise ValueError("columns must hold the supports of the rows asked for")
        return rows

    def _prior_totals_at(self, states: np.ndarray) -> np.ndarray:
        """(L,) prior_total of each of ``states``, computed once per state."""
        known = self._prior_total_of[states]
        for i in np.flatnonzero(np.isnan(known)):
            known[i] = self.prior_total(int(states[i]))
        return known

    def _within(self, state: int, horizon: int) -> np.ndarray:
        """Sorted states within ``horizon`` steps of ``state`` on the support: geometry only, so
        computed once per (state, horizon)."""
        known = self._reach.get((state, horizon))
        if known is not None:
            return known
        reached, frontier = {int(state)}, [int(state)]
        for _ in range(horizon):
            grown = []
            for u in frontier:
                for t in self.neighbours[u]:
                    if int(t) not in reached:
                        reached.add(int(t))
                        grown.append(int(t))
            if not grown:
                break
            frontier = grown
        known = self._reach[state, horizon] = np.array(sorted(reached), dtype=np.int64)
        known.setflags(write=False)
        return known


@njit(cache=True)
def _fill_support_rows(
    rows: np.ndarray,
    states: np.ndarray,
    actions: np.ndarray,
    columns: np.ndarray,
    on_columns: bool,
    slots: np.ndarray,
    slot_counts: np.ndarray,
    slot_totals: np.ndarray,
    prior_total_of: np.ndarray,
    alpha: float,
    means: bool,
) -> bool:
    """Rows (states[j], actions[j]) into zero ``rows`` (J, S), or (J, L) on sorted ``columns`` if
    ``on_columns``: count + alpha on each support entry, divided by the row's total plus its
    prior total (known for these states) if ``means``, elementwise as the dense model. Compiled:
    a request's few rows cost a dozen numpy calls otherwise. False if a support entry lies
    outside the columns."""
    for j in range(len(states)):
        s, a = states[j], actions[j]
        total = slot_totals[s, a] + prior_total_of[s] if means else 1.0
        for k in range(slots.shape[1]):
            t = slots[s, k]
            if t < 0:
                continue
            column = t
            if on_columns:
                column = np.searchsorted(columns, t)
                if column >= len(columns) or columns[column] != t:
                    return False
            value = slot_counts[s, a, k] + alpha
            rows[j, column] = value / total if means else value
    return True


@njit(cache=True)
def _fill_neighbour_rows(
    mean: np.ndarray,
    cells: np.ndarray,
    position: np.ndarray,
    slots: np.ndarray,
    slot_counts: np.ndarray,
    slot_totals: np.ndarray,
    prior_totals: np.ndarray,
    alpha: float,
) -> None:
    """The rows of (L,) ``cells`` over their own columns (``position`` (S,) of each state, -1
    outside) into ``mean`` (A, L, L), from the (S, K) supports, (S, A, K) counts, (S, A) totals and
    (L,) prior totals. Compiled: numpy's calls on these few entries cost a request more than the
    arithmetic."""
    for i in range(len(cells)):
        u = cells[i]
        for a in range(mean.shape[0]):
            # Elementwise as the dense model: (count + alpha) / (total + prior total).
            total = slot_totals[u, a] + prior_totals[i]
            for k in range(slots.shape[1]):
                t = slots[u, k]
                if t >= 0 and position[t] >= 0:
                    mean[a, i, position[t]] = (slot_counts[u, a, k] + alpha) / total


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the channel model's kernel, with the argument types a
    request passes."""
    model = SparseDirichletModel(2, 1, 1.0, [np.array([0, 1]), np.array([0, 1])])
    nothing = np.zeros(0, dtype=np.int64)
    model.channel_model(0, 1, nothing, nothing, np.zeros((0, 2)))
    for columns in (None, model.local_states(0, 1)):
        model.posterior(nothing, nothing, columns)
        model.mean_rows(nothing, nothing, columns)
