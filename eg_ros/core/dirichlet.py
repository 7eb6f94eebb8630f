"""The Bayesian forward model: per (state, action) a Categorical over next states with a Dirichlet
prior.

The support (which next states s' the Categorical of (s, a) may put mass on) is a choice the paper
does not state; two are offered, and every result names the one it used:

- ``all``: every state of the map (all free cells, lava included). The agent knows which states
  exist (its observation space) but nothing of the geometry, so it rules out no next state a
  priori. An unvisited (s, a) predicts all S states equally.
- ``neighbours`` (default, the fidelity study's choice): s itself and the free cells next to it.
  The agent knows that one action moves it by at most one cell (true of every world here: noise
  replaces the action, lava keeps the agent, and the lava reset is never observed). Its support
  holds only free cells, so the prior knows where the walls are, but not what an action does: an
  unvisited (s, a) predicts its at most five neighbours equally, and the T-step channel lives on
  the cells within T steps.

Neither generalises between cells, as in the paper. With alpha = 0.01 a few observations make a row
nearly certain.

Counts are stored as ``counts[a, s, s']`` so that ``mean()[a]`` is the row-stochastic matrix of
action a."""

from __future__ import annotations

from typing import Iterator

import numpy as np

from eg_ros.settings import check, default

from .channel import batched_channels, local_channels, reachable_states
from .forward_model import ForwardModel, check_alpha, draw_dirichlet_rows
from .work_bounds import fits_every_state


def support_mask(grid, support: str) -> np.ndarray | None:
    """(S, S) bool support of the model of ``grid`` (a GridMap), or None for ``all`` (every
    state)."""
    return None if check("support", support) == "all" else grid.neighbourhood()


def dirichlet_kl(posterior: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """KL(Dir(posterior) || Dir(prior)) in nats over the last axis; arrays (..., K) of non-negative
    parameters.

    An entry that is 0 in the prior lies outside the support and must be 0 in the posterior too; it
    is left out (the Dirichlet lives on the other entries)."""
    # Here, not at the top: the nodes that import the models but compute no IG (the explorer, the
    # empowerment node) start without scipy.special's import.
    from scipy.special import digamma, gammaln

    present = prior > 0
    if (posterior[~present] != 0).any():
        raise ValueError("posterior has mass outside the prior's support")
    post0, prior0 = posterior.sum(-1), prior.sum(-1)
    # Absent entries become 1 (finite gamma functions) and are masked out of the sum.
    posterior, prior = np.where(present, posterior, 1.0), np.where(present, prior, 1.0)
    terms = (
        gammaln(prior)
        - gammaln(posterior)
        + (posterior - prior) * (digamma(posterior) - digamma(post0)[..., None])
    )
    return gammaln(post0) - gammaln(prior0) + np.where(present, terms, 0.0).sum(-1)


class DirichletModel(ForwardModel):
    """Dirichlet(alpha) posteriors of the one-step forward model, updated one transition at a
    time."""

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        alpha: float = default("alpha"),
        support: np.ndarray | None = None,
    ):
        """``support``: (S, S) bool, True where s' is possible after s (see :func:`support_mask`);
        None: all."""
        self.n_states, self.n_actions = int(n_states), int(n_actions)
        self.alpha = check_alpha(alpha)
        if support is None:
            support = np.ones((self.n_states, self.n_states), dtype=bool)
        support = np.asarray(support, dtype=bool)
        if support.shape != (self.n_states, self.n_states) or not support.any(axis=1).all():
            raise ValueError(
                f"support must be an (S, S) = ({self.n_states}, {self.n_states}) bool array with "
                "at least one possible next state per state"
            )
        self.support = support
        self.full_support = bool(support.all())
        #: (S, S) Dirichlet prior of every row (a, s): alpha on the support of s, 0 elsewhere.
        self.prior = np.where(support, self.alpha, 0.0)
        self.counts = np.zeros((self.n_actions, self.n_states, self.n_states))
        self.row_totals = np.zeros((self.n_actions, self.n_states))
        self._mean = np.broadcast_to(
            self.prior / self.prior.sum(1, keepdims=True), self.counts.shape
        ).copy()
        self.n_updates = 0
        self._reach: dict[tuple[int, int], np.ndarray] = {}  # local_states' answers

    @classmethod
    def from_counts(
        cls, counts: np.ndarray, alpha: float = default("alpha"), support: np.ndarray | None = None
    ) -> "DirichletModel":
        """A model holding given (A, S, S) counts (a snapshot)."""
        counts = np.asarray(counts, dtype=float)
        if counts.ndim != 3 or counts.shape[1] != counts.shape[2] or (counts < 0).any():
            raise ValueError(
                f"counts must be a non-negative (A, S, S) array, got shape {counts.shape}"
            )
        model = cls(counts.shape[1], counts.shape[0], alpha, support)
        model._set_counts(counts)
        return model

    def load_counts(self, indices: np.ndarray, values: np.ndarray) -> None:
        """Replace the counts by (K,) ``values`` at flat (A, S, S) ``indices`` (a snapshot's)."""
        counts = np.zeros(self.counts.size)
        counts[indices] = values
        self._set_counts(counts.reshape(self.counts.shape))

    def _set_counts(self, counts: np.ndarray) -> None:
        if (counts[:, ~self.support] != 0).any():
            raise ValueError("counts have transitions outside the model's support")
        self.counts = counts.copy()
        self.row_totals = counts.sum(-1)
        self._mean = (counts + self.prior) / (
            self.row_totals[..., None] + self.prior.sum(1)[:, None]
        )
        self.n_updates = int(round(counts.sum()))

    def update(self, state: int, action: int, next_state: int, count: float = 1.0) -> None:
        """Add ``count`` observations of state --action--> next_state; only that mean row is
        recomputed."""
        s, a = self.check_state(state), self.check_action(action)
        s_next = self.check_state(next_state, "next state")
        if not self.support[s, s_next]:
            raise ValueError(
                f"transition {s} -> {s_next} lies outside the model's support (state {s_next} is "
                f"not next to state {s}); use the support 'all' for this world"
            )
        self.counts[a, s, s_next] += count
        self.row_totals[a, s] += count
        self._mean[a, s] = self.mean_row(s, a, None)
        self.n_updates += 1

    def mean(self) -> np.ndarray:
        """(A, S, S) posterior mean transition matrices (a view kept up to date; do not modify)."""
        return self._mean

    def mean_row(self, state: int, action: int, added: np.ndarray | None) -> np.ndarray:
        """(S,) posterior mean of p(. | state, action) after adding ``added`` (S,) counts (None:
        nothing)."""
        counts = self.counts[action, state]
        total = self.row_totals[action, state]
        if added is not None:
            counts = counts + added
            total = total + added.sum()
        prior = self.prior[state]
        return (counts + prior) / (total + prior.sum())

    def posterior(
        self,
        states: np.ndarray | int,
        actions: np.ndarray | int,
        columns: np.ndarray | None = None,
    ) -> np.ndarray:
        """(..., S) Dirichlet parameters (counts + prior) of the rows (states, actions); (..., L)
        on sorted ``columns`` (L,) holding their supports."""
        if columns is None:
            return self.counts[actions, states] + self.prior[states]
        return self.counts[actions, states][..., columns] + self.prior[states][..., columns]

    def information_gain(self, state: int, action: int, added: np.ndarray) -> float:
        """KL(posterior after adding ``added`` (S,) counts || current posterior) at (state,
        action), nats."""
        current = self.posterior(state, action)
        return float(dirichlet_kl(current + added, current))

    def draw_row(self, state: int, action: int, rng: np.random.Generator) -> np.ndarray:
        """(S,) theta ~ Dir(posterior of (state, action)), 0 outside the support."""
        return self.draw_rows(np.array([state]), np.array([action]), rng)[0]

    def draw_rows(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """(K, S) theta ~ Dir(posterior of (states[k], actions[k])) per row, 0 outside the support:
        normalised gamma variates, one generator call for all rows."""
        return draw_dirichlet_rows(self.posterior(states, actions), rng)

    def surprise(self, state: int, action: int, next_states: np.ndarray) -> np.ndarray:
        """-log p(next_state | state, action) under the posterior predictive (= posterior mean),
        nats."""
        return -np.log(self._mean[action, state, next_states])

    def sample_predictive(
        self, state: int, action: int, n_samples: int, rng: np.random.Generator
    ) -> np.ndarray:
        """(n,) next states from the Dirichlet-multinomial posterior predictive: theta ~
        Dir(posterior) once, then n draws from Categorical(theta)."""
        theta = self.draw_row(state, action, rng)
        return rng.choice(self.n_states, size=n_samples, p=theta)

    def arrival_counts(self) -> np.ndarray:
        """(S,) how often each state was observed as a next state."""
        return self.counts.sum(axis=(0, 1))

    def mean_rows(
        self, states: np.ndarray, actions: np.ndarray, columns: np.ndarray | None = None
    ) -> np.ndarray:
        """(J, S) posterior means of the rows (states[j], actions[j]); (J, L) on sorted
        ``columns`` (L,) holding their supports."""
        rows = self._mean[actions, states]
        return rows if columns is None else rows[:, columns]

    def local_states(self, state: int, horizon: int) -> np.ndarray | None:
        """Sorted (L,) states within ``horizon`` steps of ``state`` on the support (None under
        ``all``): geometry only, so computed once per (state, horizon)."""
        if self.full_support:
            return None
        known = self._reach.get((state, horizon))
        if known is None:
            known = self._reach[state, horizon] = reachable_states(self.support, state, horizon)
            known.setflags(write=False)
        return known

    def mean_at(self, actions: np.ndarray, states: np.ndarray, next_states: np.ndarray):
        """Posterior means p(next_states | states, actions), elementwise over equal shapes."""
        return self._mean[actions, states, next_states]

    def nonzero_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """The observed counts as flat indices into the (A, S, S) counts and their (K,)
        values."""
        flat = self.counts.ravel()
        nonzero = np.flatnonzero(flat)
        return nonzero, flat[nonzero]

    def observed_rows(self) -> int:
        """How many (s, a) have counts."""
        return int(np.count_nonzero(self.row_totals))

    def channel_model(
        self,
        state: int,
        horizon: int,
        targets: np.ndarray,
        rows_state: np.ndarray,
        deltas: np.ndarray,
        local: bool = False,
    ):
        """The mean model, start and row changes to compose T-step channels from ``state``: see
        :meth:`eg_ros.core.sparse_model.SparseDirichletModel.channel_model` (``targets`` is not
        needed here)."""
        if self.full_support:
            kept = np.ones(len(rows_state), dtype=bool)
            return self._mean, int(state), rows_state, deltas, kept
        # Over the cells within T steps only: the channel has no mass anywhere else, so the
        # capacities are the same, at a fraction of the work.
        cells = self.local_states(state, horizon)
        position = np.full(self.n_states, -1)
        position[cells] = np.arange(len(cells))
        kept = position[rows_state] >= 0
        mean = self._mean[:, cells][:, :, cells]
        deltas = deltas[kept] if local else deltas[kept][:, cells]
        return mean, int(position[state]), position[rows_state[kept]], deltas, kept

    def _composes_locally(self, horizon: int) -> bool:
        return not self.full_support and not fits_every_state(
            self.n_states, self.n_actions, horizon
        )

    def landscape_outputs(self, horizon: int) -> int:
        """Every state, or the most cells within T steps of a state where the channels are
        composed on those (see landscape_channels)."""
        if not self._composes_locally(horizon):
            return self.n_states
        return max(len(self.local_states(s, horizon)) for s in range(self.n_states))

    def landscape_channels(self, horizon: int, max_channel_bytes: int) -> Iterator[np.ndarray]:
        """The T-step channels of every state under the posterior mean: (B, A**T, S) batches over
        every state where those fit the landscape's work bound (fits_every_state); else, under the
        ``neighbours`` support, one (1, A**T, L) channel a state on its cells within T steps."""
        if not self._composes_locally(horizon):
            yield from batched_channels(self._mean, horizon, max_channel_bytes)
        else:
            yield from local_channels(
                self._mean, horizon, lambda state: self.local_states(state, horizon)
            )
