"""The interface both stores of the Bayesian forward model implement (:mod:`.dirichlet`, dense;
:mod:`.sparse_model`, counts per visited (s, a)), with what they share.

The criteria, the explorer and the nodes read a model through this protocol only; which store a
world gets is decided once, by :func:`eg_ros.core.models.forward_model`."""

from __future__ import annotations

from typing import Iterator, Protocol

import numpy as np

from eg_ros.settings import check


def check_alpha(alpha: float) -> float:
    """``alpha`` as a float; ValueError unless it is a positive finite Dirichlet concentration."""
    return float(check("alpha", alpha))


def draw_dirichlet_rows(parameters: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(K, S) theta ~ Dir(parameters[k]) per row, 0 where a parameter is 0: normalised gamma
    variates, one generator call for all rows (a zero shape draws nothing)."""
    gammas = rng.standard_gamma(parameters)
    totals = gammas.sum(axis=1, keepdims=True)
    for row in np.flatnonzero(totals[:, 0] == 0):
        # Every variate underflowed (all parameters tiny): numpy's dirichlet draws such rows
        # stably.
        positive = parameters[row] > 0
        gammas[row, positive], totals[row] = rng.dirichlet(parameters[row, positive]), 1.0
    return gammas / totals


class ForwardModel(Protocol):
    """Dirichlet(alpha) posteriors of the one-step forward model p(s' | s, a), over ``n_states``
    states and ``n_actions`` actions. The stores subclass it for its shared methods: index checks,
    and batched updates through the store's own ``update``."""

    n_states: int
    n_actions: int
    alpha: float
    n_updates: int

    def update(self, state: int, action: int, next_state: int, count: float = 1.0) -> None:
        """Add ``count`` observations of state --action--> next_state."""

    def posterior(
        self,
        states: np.ndarray | int,
        actions: np.ndarray | int,
        columns: np.ndarray | None = None,
    ) -> np.ndarray:
        """(..., S) Dirichlet parameters (counts + prior) of the rows (states, actions); (..., L)
        on sorted ``columns`` (L,) holding their supports."""

    def mean_row(self, state: int, action: int, added: np.ndarray | None) -> np.ndarray:
        """(S,) posterior mean of p(. | state, action) after adding ``added`` (S,) counts."""

    def mean_rows(
        self, states: np.ndarray, actions: np.ndarray, columns: np.ndarray | None = None
    ) -> np.ndarray:
        """(J, S) posterior means of the rows (states[j], actions[j]); (J, L) on sorted
        ``columns`` (L,) holding their supports."""

    def local_states(self, state: int, horizon: int) -> np.ndarray | None:
        """Sorted (L,) states within ``horizon`` steps of ``state`` on the support: every column a
        T-step channel from ``state``, or a row it reads, can have mass in. None under the ``all``
        support (every state)."""

    def mean_at(self, actions: np.ndarray, states: np.ndarray, next_states: np.ndarray):
        """Posterior means p(next_states | states, actions), elementwise over equal shapes."""

    def draw_rows(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """(K, S) theta ~ Dir(posterior of (states[k], actions[k])) per row."""

    def arrival_counts(self) -> np.ndarray:
        """(S,) how often each state was observed as a next state."""

    def nonzero_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """The observed counts as flat indices into an (A, S, S) array and their values."""

    def observed_rows(self) -> int:
        """How many (s, a) have counts."""

    def load_counts(self, indices: np.ndarray, values: np.ndarray) -> None:
        """Hold (K,) count ``values`` at flat (A, S, S) ``indices`` (a snapshot's), in a model
        that has none yet."""

    def channel_model(
        self,
        state: int,
        horizon: int,
        targets: np.ndarray,
        rows_state: np.ndarray,
        deltas: np.ndarray,
        local: bool = False,
    ):
        """The mean model, start and row changes to compose T-step channels from ``state``;
        ``local``: the ``deltas`` are on local_states(state, horizon) already."""

    def landscape_channels(self, horizon: int, max_channel_bytes: int) -> Iterator[np.ndarray]:
        """The T-step channels of every state under the posterior mean, in state order, in
        batches that fit ``max_channel_bytes``: (B, A**T, S') arrays."""

    def landscape_outputs(self, horizon: int) -> int:
        """The most states S' a channel of landscape_channels(horizon) has: what sizes a
        landscape's work before it is computed."""

    def check_state(self, state: int, what: str = "state") -> int:
        """``state`` as an int; ValueError unless it is one of the model's states."""
        if int(state) != state or not 0 <= state < self.n_states:
            raise ValueError(f"{what} {state} out of range: states are 0..{self.n_states - 1}")
        return int(state)

    def check_action(self, action: int) -> int:
        """``action`` as an int; ValueError unless it is one of the model's actions."""
        if int(action) != action or not 0 <= action < self.n_actions:
            raise ValueError(f"action {action} out of range: actions are 0..{self.n_actions - 1}")
        return int(action)

    def update_many(self, state: int, action: int, next_states: np.ndarray) -> None:
        """Add one observation of state --action--> s' for every s' of ``next_states`` (n,)."""
        next_states = np.asarray(next_states, dtype=np.int64)
        if next_states.ndim != 1 or not len(next_states):
            raise ValueError(
                "next_states must be a non-empty 1-D array of states, got shape"
                f" {next_states.shape}"
            )
        for s_next in np.unique(next_states):
            self.update(state, action, int(s_next), float((next_states == s_next).sum()))
