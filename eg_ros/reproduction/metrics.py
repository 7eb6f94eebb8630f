"""Per-run measures of a visitation record, and the tests the paper's claims are checked with.

Every measure is computed per run, then summarised as mean +- standard deviation over runs.
A claim of an effect holds when a one-sided Welch t-test on the per-run values gives p < 0.05;
a claim of no effect holds when two one-sided tests (TOST) place the difference within a stated
margin at that level. With fewer than two runs per group a claim cannot be tested and says so."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from eg_ros.core.empowerment import empowerment_landscape
from eg_ros.core.gridmap import MAX_DENSE_STATES
from eg_ros.core.world import ACTIONS, GridWorld

SIGNIFICANCE = 0.05
NOISY_ACTIONS, RELIABLE_ACTIONS = ("up", "left"), ("down", "right")


def _ratio(numerator: float, denominator: float) -> float:
    """numerator / denominator, NaN (left out of every test) when the denominator is 0."""
    return float(numerator / denominator) if denominator > 0 else float("nan")


def frequencies(visits: np.ndarray) -> np.ndarray:
    return visits / max(int(visits.sum()), 1)


def coverage(visits: np.ndarray) -> float:
    """Share of the states visited at least once."""
    return float(np.count_nonzero(visits) / len(visits))


def variation(visits: np.ndarray) -> float:
    """Coefficient of variation, std / mean, of the visits over states: 0 for a uniform
    visitation."""
    return float(np.std(visits) / max(np.mean(visits), 1e-12))


def least_cell_share(visits: np.ndarray) -> float:
    """The least-visited state's share of the visits, times the number of states: 1 for a uniform
    visitation, 0 for a state never visited."""
    return float(visits.min() / max(int(visits.sum()), 1) * len(visits))


def largest_cell_share(visits: np.ndarray) -> float:
    """The largest share of the visits any one state received: 1 for an agent stuck in a cell."""
    return float(visits.max() / max(int(visits.sum()), 1))


def cover_steps(states: np.ndarray, n_states: int) -> float:
    """Steps until every state has been visited (a step's state is its start), NaN if the run
    never visited them all."""
    first = np.full(n_states, -1, dtype=np.int64)
    seen = np.unique(states, return_index=True)
    first[seen[0]] = seen[1]
    return float("nan") if (first < 0).any() else float(first.max() + 1)


def wall_cells(world: GridWorld) -> np.ndarray:
    """(S,) bool: states next to a wall (fewer than four free neighbours)."""
    return np.array([len(near) for near in world.grid.neighbours()]) < 5


def inner_to_wall_ratio(world: GridWorld, visits: np.ndarray) -> float:
    """Mean visits of a cell away from walls over the mean visits of a cell next to a wall."""
    wall = wall_cells(world) & ~world.grid.lava
    inner = ~wall_cells(world) & ~world.grid.lava
    return _ratio(visits[inner].mean(), visits[wall].mean())


def true_empowerment(world: GridWorld, horizon: int = 1) -> np.ndarray:
    """(S,) empowerment E^T of every state under the world's true dynamics, nats; NaN on a world
    whose (A, S, S) dynamics would not fit as a dense array (over MAX_DENSE_STATES states)."""
    if world.n_states > MAX_DENSE_STATES:
        return np.full(world.n_states, np.nan)
    return empowerment_landscape(
        world.transition_matrices(), horizon, max_iterations=2000
    ).capacity


def empowerment_correlation(world: GridWorld, visits: np.ndarray, landscape: np.ndarray) -> float:
    """Spearman correlation of the visits with the true one-step empowerment (over non-lava
    states)."""
    keep = ~world.grid.lava
    return float(stats.spearmanr(visits[keep], landscape[keep]).statistic)


def lava_ratio(world: GridWorld, visits: np.ndarray) -> float:
    """Mean visits of a lava cell over mean visits of another cell (Fig. 2d before normalising)."""
    lava = world.grid.lava
    return _ratio(visits[lava].mean(), visits[~lava].mean())


def action_shares(action_counts: np.ndarray) -> dict[str, float]:
    total = max(int(action_counts.sum()), 1)
    return {name: float(action_counts[i] / total) for i, name in enumerate(ACTIONS)}


def reliable_minus_noisy(action_counts: np.ndarray) -> float:
    """Share of the reliable actions (down, right) minus that of the noisy ones (up, left)."""
    shares = action_shares(action_counts)
    return sum(shares[a] for a in RELIABLE_ACTIONS) - sum(shares[a] for a in NOISY_ACTIONS)


def left_half_share(world: GridWorld, visits: np.ndarray) -> float:
    """Share of the visits off the centre column that fall in the left (noiseless) half."""
    x = world.grid.cells[:, 0]
    centre = (x.min() + x.max()) / 2
    left, right = visits[x < centre].sum(), visits[x > centre].sum()
    return float(left / max(left + right, 1))


@dataclass(frozen=True)
class Summary:
    values: np.ndarray

    """Mean and standard deviation over runs; runs where a measure is undefined (NaN) are left
    out."""

    @property
    def finite(self) -> np.ndarray:
        return self.values[np.isfinite(self.values)]

    @property
    def mean(self) -> float:
        return float(np.mean(self.finite)) if len(self.finite) else float("nan")

    @property
    def sd(self) -> float:
        return float(np.std(self.finite, ddof=1)) if len(self.finite) > 1 else 0.0

    def __str__(self) -> str:
        undefined = len(self.values) - len(self.finite)
        text = f"{self.mean:.3f} ± {self.sd:.3f}" if len(self.finite) else "undefined"
        return text + (f" ({undefined} run(s) undefined)" if undefined else "")


def greater(first: np.ndarray, second: np.ndarray | float) -> float | None:
    """One-sided p-value that ``first`` is larger (than ``second``'s runs, or a constant); None if
    untestable."""
    first = np.asarray(first, dtype=float)
    first = first[np.isfinite(first)]
    if len(first) < 2:
        return None
    if np.isscalar(second):
        if np.ptp(first) == 0:
            return 0.0 if first[0] > second else 1.0
        return float(stats.ttest_1samp(first, second, alternative="greater").pvalue)
    second = np.asarray(second, dtype=float)
    second = second[np.isfinite(second)]
    if len(second) < 2:
        return None
    if np.ptp(first) == 0 and np.ptp(second) == 0:
        return 0.0 if first[0] > second[0] else 1.0
    return float(stats.ttest_ind(first, second, equal_var=False, alternative="greater").pvalue)


def _finite(values) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return values[np.isfinite(values)]


def within_margin(
    first: np.ndarray, second: np.ndarray | float, margin: float
) -> float | None:
    """TOST p-value that mean(first) - mean(second) (runs, or a constant) lies within
    +-``margin``: the larger of the two one-sided p-values. None if untestable."""
    negated = -float(second) if np.isscalar(second) else -np.asarray(second, dtype=float)
    below = greater(np.asarray(first, dtype=float) + margin, second)
    above = greater(-np.asarray(first, dtype=float) + margin, negated)
    return None if below is None or above is None else max(below, above)


def not_below(first: np.ndarray, second: np.ndarray, margin: float) -> float | None:
    """One-sided p-value of non-inferiority: mean(first) > mean(second) - ``margin``."""
    return greater(np.asarray(first, dtype=float) + margin, second)


def below_times(first: np.ndarray, second: np.ndarray, factor: float) -> float | None:
    """One-sided p-value that ``first`` is below ``factor`` times ``second``, on the logarithms
    (for durations, whose spread grows with their size); None if untestable."""
    first, second = _finite(first), _finite(second)
    if len(first) < 2 or len(second) < 2 or (first <= 0).any() or (second <= 0).any():
        return None
    return greater(np.log(second) + np.log(factor), np.log(first))


def holm(p_values: list[float | None]) -> list[float | None]:
    """Holm-Bonferroni adjusted p-values (None stays None, and makes the family untestable)."""
    if any(p is None for p in p_values):
        return [None] * len(p_values)
    order = np.argsort(p_values)
    adjusted, running = [0.0] * len(p_values), 0.0
    for rank, index in enumerate(order):
        running = max(running, min(1.0, (len(p_values) - rank) * p_values[index]))
        adjusted[index] = running
    return adjusted


def decreasing(horizons: np.ndarray, values: np.ndarray) -> float | None:
    """One-sided p-value of a negative Spearman correlation between horizons and per-run values."""
    horizons, values = np.asarray(horizons, dtype=float), np.asarray(values, dtype=float)
    keep = np.isfinite(values)
    horizons, values = horizons[keep], values[keep]
    if len(values) < 3 or np.ptp(values) == 0:
        return None
    result = stats.spearmanr(horizons, values)
    return float(result.pvalue / 2 if result.statistic < 0 else 1 - result.pvalue / 2)
