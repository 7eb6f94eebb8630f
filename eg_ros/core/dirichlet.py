"""The Bayesian forward model: per (state, action) a Categorical over next states with a Dirichlet prior.

Support: every state of the map (all free cells, lava included). The agent knows which states exist
(its observation space) but nothing of the geometry, so it cannot rule out any next state a priori;
this is also the paper's choice of a model that does not generalise between cells. With alpha = 0.01
an unvisited (s, a) predicts all S states equally, and a few observations make it nearly certain.

Counts are stored as ``counts[a, s, s']`` so that ``mean()[a]`` is the row-stochastic matrix of action a.
"""

from __future__ import annotations

import numpy as np
from scipy.special import digamma, gammaln


def check_alpha(alpha: float) -> float:
    alpha = float(alpha)
    if not alpha > 0 or not np.isfinite(alpha):
        raise ValueError(f"alpha = {alpha} must be a positive finite Dirichlet concentration (the paper uses 0.01)")
    return alpha


def dirichlet_kl(posterior: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """KL(Dir(posterior) || Dir(prior)) in nats over the last axis; arrays (..., K) of positive parameters."""
    post0, prior0 = posterior.sum(-1), prior.sum(-1)
    return (gammaln(post0) - gammaln(posterior).sum(-1) - gammaln(prior0) + gammaln(prior).sum(-1)
            + ((posterior - prior) * (digamma(posterior) - digamma(post0)[..., None])).sum(-1))


class DirichletModel:
    """Dirichlet(alpha) posteriors of the one-step forward model, updated one transition at a time."""

    def __init__(self, n_states: int, n_actions: int, alpha: float = 0.01):
        self.n_states, self.n_actions = int(n_states), int(n_actions)
        self.alpha = check_alpha(alpha)
        self.counts = np.zeros((self.n_actions, self.n_states, self.n_states))
        self.row_totals = np.zeros((self.n_actions, self.n_states))
        self._mean = np.full((self.n_actions, self.n_states, self.n_states), 1.0 / self.n_states)
        self.n_updates = 0

    @classmethod
    def from_counts(cls, counts: np.ndarray, alpha: float = 0.01) -> "DirichletModel":
        """A model holding given (A, S, S) counts (a snapshot)."""
        counts = np.asarray(counts, dtype=float)
        if counts.ndim != 3 or counts.shape[1] != counts.shape[2] or (counts < 0).any():
            raise ValueError(f"counts must be a non-negative (A, S, S) array, got shape {counts.shape}")
        model = cls(counts.shape[1], counts.shape[0], alpha)
        model.counts = counts.copy()
        model.row_totals = counts.sum(-1)
        model._mean = (counts + model.alpha) / (model.row_totals[..., None] + model.alpha * model.n_states)
        model.n_updates = int(round(counts.sum()))
        return model

    def check_state(self, state: int, what: str = "state") -> int:
        if int(state) != state or not 0 <= state < self.n_states:
            raise ValueError(f"{what} {state} out of range: states are 0..{self.n_states - 1}")
        return int(state)

    def check_action(self, action: int) -> int:
        if int(action) != action or not 0 <= action < self.n_actions:
            raise ValueError(f"action {action} out of range: actions are 0..{self.n_actions - 1}")
        return int(action)

    def update(self, state: int, action: int, next_state: int, count: float = 1.0) -> None:
        """Add ``count`` observations of state --action--> next_state; only that mean row is recomputed."""
        s, a = self.check_state(state), self.check_action(action)
        s_next = self.check_state(next_state, "next state")
        self.counts[a, s, s_next] += count
        self.row_totals[a, s] += count
        self._mean[a, s] = self.mean_row(s, a, None)
        self.n_updates += 1

    def mean(self) -> np.ndarray:
        """(A, S, S) posterior mean transition matrices (a view kept up to date; do not modify)."""
        return self._mean

    def mean_row(self, state: int, action: int, added: np.ndarray | None) -> np.ndarray:
        """(S,) posterior mean of p(. | state, action) after adding ``added`` (S,) counts (None: nothing)."""
        counts = self.counts[action, state]
        total = self.row_totals[action, state]
        if added is not None:
            counts = counts + added
            total = total + added.sum()
        return (counts + self.alpha) / (total + self.alpha * self.n_states)

    def information_gain(self, state: int, action: int, added: np.ndarray) -> float:
        """KL(posterior after adding ``added`` (S,) counts || current posterior) at (state, action), nats."""
        current = self.counts[action, state] + self.alpha
        return float(dirichlet_kl(current + added, current))

    def surprise(self, state: int, action: int, next_states: np.ndarray) -> np.ndarray:
        """-log p(next_state | state, action) under the posterior predictive (= posterior mean), nats."""
        return -np.log(self._mean[action, state, next_states])

    def sample_predictive(self, state: int, action: int, n_samples: int, rng: np.random.Generator) -> np.ndarray:
        """(n,) next states from the Dirichlet-multinomial posterior predictive: theta ~ Dir(posterior) once,
        then n draws from Categorical(theta)."""
        theta = rng.dirichlet(self.counts[action, state] + self.alpha)
        return rng.choice(self.n_states, size=n_samples, p=theta)

    def arrival_counts(self) -> np.ndarray:
        """(S,) how often each state was observed as a next state."""
        return self.counts.sum(axis=(0, 1))
