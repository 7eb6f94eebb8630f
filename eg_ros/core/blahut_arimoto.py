"""Channel capacity by the Blahut-Arimoto algorithm, for a batch of channels at once.

Every iteration yields a lower bound (the mutual information I of the current source) and an upper bound
(max_x KL(p(.|x) || q)) of the capacity, so the capacity lies in [capacity, capacity + gap]. Each channel
of a batch stops on its own, by one of two rules:

- ``gap`` (default): when the gap is at most ``tolerance``: a certificate, so the answer is within
  ``tolerance`` of the true capacity whatever the starting source (warm starts are then safe).
- ``change`` (the paper's rule, Appendix A, with tolerance 1e-6 and 1000 iterations): when I changes by less
  than ``tolerance`` from one iteration to the next. Its error depends on the starting source and can be
  far larger than the tolerance on the near-degenerate channels of a learnt model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NATS_PER_BIT = float(np.log(2.0))
UNITS = ("nats", "bits")
STOPPING_RULES = ("gap", "change")
#: The paper's stopping rule and budget (Appendix A).
PAPER_STOPPING = {"stopping": "change", "tolerance": 1e-6, "max_iterations": 1000}


def to_units(value_nats: np.ndarray | float, units: str) -> np.ndarray | float:
    """Convert nats to ``units`` ('nats' or 'bits')."""
    if units == "nats":
        return value_nats
    if units == "bits":
        return value_nats / NATS_PER_BIT
    raise ValueError(f"unknown units '{units}'; use one of {', '.join(UNITS)}")


def check_ba_settings(tolerance: float, max_iterations: int, stopping: str = "gap") -> None:
    if stopping not in STOPPING_RULES:
        raise ValueError(f"unknown stopping rule '{stopping}'; use one of {', '.join(STOPPING_RULES)}")
    if not tolerance > 0 or not np.isfinite(tolerance):
        raise ValueError(f"tolerance = {tolerance} must be a positive number of nats (the paper uses 1e-6)")
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise ValueError(f"max_iterations = {max_iterations} must be a whole number >= 1 (the paper uses 1000)")


@dataclass(frozen=True)
class CapacityResult:
    """Blahut-Arimoto results for C channels with X inputs.

    Attributes:
        capacity: (C,) mutual information of the last evaluated source, nats (a lower bound of the capacity).
        gap: (C,) upper bound minus ``capacity``, nats (>= 0 up to rounding).
        iterations: (C,) iterations run.
        source: (C, X) the source after the last update (a warm start for a nearby channel).
    """

    capacity: np.ndarray
    gap: np.ndarray
    iterations: np.ndarray
    source: np.ndarray


def row_neg_entropy(channels: np.ndarray) -> np.ndarray:
    """(..., X) sum_y P log P of every channel row, with 0 log 0 = 0."""
    if channels.min() > 0:
        return (channels * np.log(channels)).sum(axis=-1)
    logs = np.log(channels, out=np.zeros_like(channels), where=channels > 0)
    return (channels * logs).sum(axis=-1)


class BlahutArimotoBatch:
    """The iteration state of a (C, X, Y) batch of channels; iterate any subset, read the bounds."""

    def __init__(self, channels: np.ndarray, initial_source: np.ndarray | None = None):
        self.channels = channels
        n_channels, n_inputs, _ = channels.shape
        self.neg_entropy = row_neg_entropy(channels)
        self.source = (np.full((n_channels, n_inputs), 1.0 / n_inputs) if initial_source is None
                       else np.array(initial_source, dtype=float))
        self.lower = np.full(n_channels, -np.inf)
        self.upper = np.full(n_channels, np.inf)
        self.previous_lower = np.full(n_channels, np.nan)
        self.iterations = np.zeros(n_channels, dtype=np.int64)
        self._subset: np.ndarray | None = None
        self._subset_channels = channels
        self._subset_neg_entropy = self.neg_entropy

    def iterate(self, which: np.ndarray) -> None:
        """One iteration of the channels ``which`` (sorted indices): bounds at the current source, then
        the source update."""
        if self._subset is None or not np.array_equal(self._subset, which):
            # Copy the working channels only when the set changes, not every iteration.
            everything = len(which) == len(self.channels)
            self._subset = which.copy()
            self._subset_channels = self.channels if everything else self.channels[which]
            self._subset_neg_entropy = self.neg_entropy if everything else self.neg_entropy[which]
        channels, source = self._subset_channels, self.source[which]
        output = np.matmul(source[:, None, :], channels)[:, 0, :]                       # q, (c, Y)
        positive = output > 0
        log_output = np.log(output) if positive.all() else np.where(positive, np.log(output, where=positive,
                                                                                     out=np.zeros_like(output)), 0.0)
        # KL(p(.|x) || q) per input; an output with q = 0 has p(y|x) = 0 for every input in use.
        divergence = self._subset_neg_entropy - np.matmul(channels, log_output[:, :, None])[:, :, 0]
        information = np.einsum("cx,cx->c", source, divergence)
        upper = divergence.max(axis=1)
        self.previous_lower[which] = self.lower[which]
        # Every iterate's bounds are valid: keep the tightest seen (BA's lower bound only rises; its upper
        # bound does not fall monotonically).
        self.lower[which] = information
        self.upper[which] = np.minimum(self.upper[which], upper)
        self.iterations[which] += 1
        weights = source * np.exp(divergence - upper[:, None])
        self.source[which] = weights / weights.sum(axis=1, keepdims=True)

    @property
    def gap(self) -> np.ndarray:
        return np.maximum(self.upper - self.lower, 0.0)

    def converged(self, tolerance: float, stopping: str) -> np.ndarray:
        """(C,) bool: the channels that meet the stopping rule."""
        if stopping == "gap":
            return self.upper - self.lower <= tolerance
        return np.abs(self.lower - self.previous_lower) < tolerance

    def result(self) -> CapacityResult:
        return CapacityResult(self.lower.copy(), self.gap, self.iterations.copy(), self.source.copy())


def blahut_arimoto(channels: np.ndarray, tolerance: float = 1e-10, max_iterations: int = 10_000,
                   initial_source: np.ndarray | None = None, stopping: str = "gap") -> CapacityResult:
    """Capacity of each channel of a (C, X, Y) batch of row-stochastic matrices, in nats.

    ``initial_source`` (C, X) warm-starts the iteration (a positive source; the default is uniform).
    ``stopping`` is ``gap`` or ``change`` (see the module docstring).
    """
    check_ba_settings(tolerance, max_iterations, stopping)
    batch = BlahutArimotoBatch(channels, initial_source)
    active = np.arange(len(channels))
    while len(active):
        batch.iterate(active)
        done = batch.converged(tolerance, stopping)[active] | (batch.iterations[active] >= max_iterations)
        active = active[~done]
    return batch.result()


def _max_of_others(values: np.ndarray) -> np.ndarray:
    """(C,) the largest of ``values`` without element c, for every c (-inf for a single value)."""
    if len(values) == 1:
        return np.array([-np.inf])
    order = np.argsort(values)
    best, second = values[order[-1]], values[order[-2]]
    others = np.full(len(values), best)
    others[order[-1]] = second
    return others


@dataclass(frozen=True)
class CertifiedChoice:
    """Capacities of candidate channels iterated until the set of near-best candidates is certain.

    ``tied``: (C,) bool, the candidates whose capacity is within ``tie_tolerance`` of the best one;
    ``certified``: whether the bounds prove that set (False only when ``max_iterations`` ran out)."""

    result: CapacityResult
    tied: np.ndarray
    certified: bool


def certify_near_best(batch: BlahutArimotoBatch, candidates: np.ndarray, tie_tolerance: float,
                      tolerance: float, max_iterations: int) -> CertifiedChoice:
    """Iterate the ``candidates`` channels of ``batch`` until every one is proven within ``tie_tolerance``
    of the best candidate capacity or proven below it, or its own gap is at most ``tolerance``.

    The answer is the set the exact capacities give (up to ``tolerance`` at its boundary), whatever the
    starting sources, at a fraction of the iterations that full convergence needs when margins are wide.
    """
    while True:
        lower, upper = batch.lower[candidates], batch.upper[candidates]
        # c is near-best for sure if it beats every *other* candidate's upper bound less the tolerance
        # (either c is the best, or the best is at most tie_tolerance above it).
        surely_in = lower >= _max_of_others(upper) - tie_tolerance
        surely_out = upper < lower.max() - tie_tolerance
        precise = upper - lower <= tolerance
        exhausted = batch.iterations[candidates] >= max_iterations
        undecided = ~(surely_in | surely_out)
        if not (undecided & ~precise).any():
            certified = True
            break
        needed = ~surely_out & ~precise & ~exhausted
        if not needed.any():
            certified = False
            break
        batch.iterate(candidates[needed])
    tied = batch.lower[candidates] >= batch.lower[candidates].max() - tie_tolerance
    return CertifiedChoice(batch.result(), tied, certified)
