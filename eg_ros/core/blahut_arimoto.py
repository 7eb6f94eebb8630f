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
#: Iterations after which an uncertified channel's source is refined by Newton's method (polish_source),
#: and the iterations between refinements. A polish costs about as much as a hundred iterations of a small
#: batch, so with many candidates (the sequence objective's 25) the first one waits for
#: POLISH_ITERATIONS_PER_CANDIDATE iterations per candidate: 30 for the action objective, 100 for 25
#: sequences. Measured: the state-noise room's sequence objective (T = 2) ran 13.8 -> 6.7 ms a step with
#: the same decisions, while the open and lava rooms' action objective ran slower with 100 than with 30.
POLISH_AFTER, POLISH_EVERY, POLISH_ITERATIONS_PER_CANDIDATE = 30, 200, 4
#: Levenberg-Marquardt damping of the polish's Newton step, relative to the Hessian's largest diagonal entry:
#: where it starts, and where it gives up (the step is then the gradient's, scaled by 1/damping).
DAMPING_START, DAMPING_CAP = 1e-8, 1e4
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
        products = np.log(channels)
        products *= channels                         # in place: one temporary of the channels' size, not two
        return products.sum(axis=-1)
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
        self._subset_key: bytes | None = None
        self._index: slice | np.ndarray = slice(None)
        self._unpolishable: set[int] = set()
        self._subset_channels = channels
        self._subset_neg_entropy = self.neg_entropy

    def iterate(self, which: np.ndarray) -> None:
        """One iteration of the channels ``which`` (sorted indices): bounds at the current source, then
        the source update."""
        key = which.tobytes()
        if key != self._subset_key:
            # Copy the working channels only when the set changes, not every iteration; the whole batch is
            # read and written through a slice (fancy indexing copies: a third of an iteration at T = 3).
            everything = len(which) == len(self.channels)
            self._subset_key = key
            self._index = slice(None) if everything else which.copy()
            self._subset_channels = self.channels if everything else self.channels[which]
            self._subset_neg_entropy = self.neg_entropy if everything else self.neg_entropy[which]
        index, channels = self._index, self._subset_channels
        source = self.source[index]
        output = np.matmul(source[:, None, :], channels)                                # q, (c, 1, Y)
        if output.min() > 0:
            log_output = np.log(output)
        else:
            positive = output > 0
            log_output = np.where(positive, np.log(output, where=positive, out=np.zeros_like(output)), 0.0)
        # KL(p(.|x) || q) per input; an output with q = 0 has p(y|x) = 0 for every input in use.
        divergence = self._subset_neg_entropy - np.matmul(log_output, channels.transpose(0, 2, 1))[:, 0, :]
        information = np.matmul(source[:, None, :], divergence[:, :, None])[:, 0, 0]
        upper = divergence.max(axis=1)
        self.previous_lower[index] = self.lower[index]
        # Every iterate's bounds are valid: keep the tightest seen (BA's lower bound only rises; its upper
        # bound does not fall monotonically).
        self.lower[index] = information
        self.upper[index] = np.minimum(self.upper[index], upper)
        self.iterations[index] += 1
        divergence -= upper[:, None]
        weights = np.exp(divergence, out=divergence)
        weights *= source
        weights /= weights.sum(axis=1, keepdims=True)
        self.source[index] = weights

    def polish(self, which: np.ndarray) -> None:
        """Refine the sources of channels ``which`` by :func:`polish_source`, keeping a refined source only
        where its bounds are tighter, then evaluate the bounds there (one iteration)."""
        which = np.asarray([c for c in which if c not in self._unpolishable], dtype=np.int64)
        for c in which:
            refined = polish_source(self.channels[c], self.neg_entropy[c], self.source[c])
            lower, divergence = _information(self.channels[c], self.neg_entropy[c], refined)
            if divergence.max() - lower < self.upper[c] - self.lower[c] and lower >= self.lower[c] - 1e-15:
                self.source[c] = refined
            else:
                self._unpolishable.add(int(c))     # it would fail again from the same start: BA goes on alone
        if len(which):
            self.iterate(which)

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


def _information(channel: np.ndarray, neg_entropy: np.ndarray, source: np.ndarray) -> tuple[float, np.ndarray]:
    """I(source) and the (X,) divergences KL(p(.|x) || q) of one (X, Y) channel."""
    output = source @ channel
    divergence = neg_entropy - channel @ np.log(np.where(output > 0, output, 1.0))
    return float(source @ divergence), divergence


def _without_dependent_rows(channel: np.ndarray, neg_entropy: np.ndarray, active: np.ndarray,
                            source: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """While the active rows are affinely dependent, move the source along a direction that keeps the output
    (hence every divergence) fixed and does not lower I, until an input's mass reaches 0, and drop it.

    One SVD finds the null space {n : n W_A = 0, sum n = 0}; each drop then removes one dimension from it by
    elimination, so k dependent rows cost one SVD and k small updates."""
    if len(active) < 2:
        return active, source
    constraints = np.vstack([channel[active].T, np.ones(len(active))])
    # vt is (n, n) either way while there are at least n constraints; the thin SVD skips the (Y+1, Y+1) U.
    _, singular, vt = np.linalg.svd(constraints, full_matrices=len(active) > len(constraints))
    rank = int((singular > 1e-12 * singular[0]).sum())
    null = vt[rank:]                                       # (k, n), orthonormal rows
    # Along the null space the output is fixed, so the divergences are too: I is linear there.
    _, divergence = _information(channel[active], neg_entropy[active], source)
    while len(null):
        direction = null.T @ (null @ divergence)
        if np.abs(direction).max() < 1e-14:
            direction = null[0]                            # I is flat here: any dependent input may go
        if not (direction < 0).any():
            direction = -direction
        shrinking = direction < 0
        ratios = np.where(shrinking, -source / np.where(shrinking, direction, -1.0), np.inf)
        hit = int(np.argmin(ratios))
        source = np.maximum(source + ratios[hit] * direction, 0.0)
        source[hit] = 0.0
        # The null space of the remaining inputs: combinations of the rows with no weight on ``hit``.
        column = null[:, hit]
        pivot = int(np.argmax(np.abs(column)))
        if abs(column[pivot]) > 1e-14:
            null = np.delete(null - np.outer(column / column[pivot], null[pivot]), pivot, axis=0)
        null = np.delete(null, hit, axis=1)
        keep = np.ones(len(active), dtype=bool)
        keep[hit] = False
        active, source, divergence = active[keep], source[keep], divergence[keep]
        if len(null):
            null = np.linalg.qr(null.T)[0].T               # orthonormal again
    return active, source / source.sum()


_PROJECTIONS: dict[int, np.ndarray] = {}


def _identical_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first index of each distinct row, (n,) group of every row), groups numbered in order of first
    appearance. Rows are keyed by a random projection, and the grouping is checked exactly."""
    width = rows.shape[1]
    if width not in _PROJECTIONS:
        _PROJECTIONS[width] = np.random.default_rng(width).random(width)
    key = rows @ _PROJECTIONS[width]
    _, first, group = np.unique(key, return_index=True, return_inverse=True)
    if not (rows == rows[first[group]]).all():           # a collision of keys: group exactly instead
        _, first, group = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    return first, group.ravel()


def polish_source(channel: np.ndarray, neg_entropy: np.ndarray, source: np.ndarray, mass_share: float = 0.01,
                  rounds: int = 8, newton_steps: int = 50) -> np.ndarray:
    """A capacity-achieving source of one (X, Y) channel, refined from a Blahut-Arimoto iterate (X,).

    BA converges linearly at a rate set by how close the best unused input comes to the capacity, which on
    the near-degenerate channels of a learnt model means thousands of iterations. Here the inputs holding
    at least ``mass_share`` of the largest mass form an active set; Newton's method solves the capacity
    problem on it (after removing affinely dependent rows, along which I is linear), and inputs whose
    divergence exceeds the capacity join the set until the KKT conditions hold. The caller keeps whichever
    source has the better bounds, so the answer stays certified either way.
    """
    active = np.flatnonzero(source >= mass_share * source.max())
    # Identical rows are one input: keep the first of each, holding their mass.
    first, group = _identical_rows(channel[active])
    p = np.bincount(group, weights=source[active], minlength=len(first))
    active, p = active[first], p / p.sum()
    polished = source
    joining = -1                                  # the input that joined this round (a state index)
    for _ in range(rounds):
        # Independent rows stay independent as inputs leave; only a joining input can make them dependent.
        active, p = _without_dependent_rows(channel, neg_entropy, active, p)
        damping = 0.0
        # The rows, I and divergences of the current iterate, carried from one Newton step to the next (an
        # input whose mass reaches 0 leaves the output, hence every other divergence, unchanged).
        rows, negative = channel[active], neg_entropy[active]
        value, divergence = _information(rows, negative, p)
        for _ in range(newton_steps):
            output = p @ rows
            used = output > 0
            hessian = -(rows[:, used] / output[used]) @ rows[:, used].T
            n = len(active)
            system = np.zeros((n + 1, n + 1))
            system[:n, :n], system[:n, n], system[n, :n] = hessian, -1.0, 1.0
            if damping:
                system[:n, :n] -= damping * np.eye(n)
            try:
                step = np.linalg.solve(system, np.concatenate([-divergence, [0.0]]))[:n]
            except np.linalg.LinAlgError:
                return polished
            # The longest step (at most Newton's) that keeps every mass >= 0; then halve while I falls.
            size, hit = 1.0, -1
            shrinking = step < 0
            if shrinking.any():
                ratios = np.where(shrinking, -p / np.where(shrinking, step, -1.0), np.inf)
                hit = int(np.argmin(ratios))
                size, hit = (float(ratios[hit]), hit) if ratios[hit] < 1.0 else (1.0, -1)
            if hit >= 0 and active[hit] == joining:
                # Near-dependent rows make Newton's step huge along an almost flat direction, and it would
                # throw the input that just joined straight out again (the late-run stall: the same join
                # repeated every round). Damping turns the step towards the gradient, which raises the mass
                # of an input whose divergence exceeds the capacity (Levenberg-Marquardt).
                scale = np.abs(np.diag(hessian)).max()
                if damping < DAMPING_CAP * scale:
                    damping = max(10.0 * damping, DAMPING_START * scale)
                    continue
            damping /= 10.0
            while True:
                trial = p + size * step
                if hit >= 0:
                    trial[hit] = 0.0
                trial = np.maximum(trial, 0.0)
                trial /= trial.sum()
                trial_value, trial_divergence = _information(rows, negative, trial)
                if trial_value >= value - 1e-15 or size < 1e-12:
                    break
                size, hit = size / 2, -1
            keep = trial > 0
            if keep.all():
                p, value, divergence = trial, trial_value, trial_divergence
            else:
                active, rows, negative = active[keep], rows[keep], negative[keep]
                p, value, divergence = trial[keep], trial_value, trial_divergence[keep]
            if hit < 0 and np.abs(size * step).max() < 1e-14:
                break
        polished = np.zeros(len(source))
        polished[active] = p
        capacity, divergence = _information(channel, neg_entropy, polished)
        beating = divergence > capacity + 1e-14
        beating[active] = False
        violators = np.flatnonzero(beating)
        if not len(violators):
            break
        joining = int(violators[np.argmax(divergence[violators])])
        active, p = np.append(active, joining), np.append(p * (1 - 1e-3), 1e-3)
    return polished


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


@dataclass(frozen=True)
class CertifiedChoice:
    """Capacities of candidate channels iterated until the set of near-best candidates is certain.

    ``tied``: (C,) bool, the candidates whose capacity is within ``tie_tolerance`` of the best one;
    ``certified``: whether the bounds prove that set (False only when ``max_iterations`` ran out)."""

    result: CapacityResult
    tied: np.ndarray
    certified: bool


@dataclass(frozen=True)
class Companion:
    """A channel of the batch outside the candidates (the baseline E^T(s) of the gains) that rides along in
    the candidates' batched iterations until its gap is at most ``tolerance`` or it has run
    ``max_iterations``; it is polished once, after POLISH_AFTER iterations."""

    channel: int
    tolerance: float
    max_iterations: int

    def is_open(self, batch: BlahutArimotoBatch) -> bool:
        return not (batch.gap[self.channel] <= self.tolerance
                    or batch.iterations[self.channel] >= self.max_iterations)

    def polish_due(self, batch: BlahutArimotoBatch) -> bool:
        return bool(batch.iterations[self.channel] == POLISH_AFTER)


def certify_near_best(batch: BlahutArimotoBatch, candidates: np.ndarray, tie_tolerance: float,
                      tolerance: float, max_iterations: int, companion: Companion | None = None) -> CertifiedChoice:
    """Iterate the ``candidates`` channels of ``batch`` until every one is proven within ``tie_tolerance``
    of the best candidate capacity or proven below it, or its own gap is at most ``tolerance``.

    The answer is the set the exact capacities give (up to ``tolerance`` at its boundary), whatever the
    starting sources, at a fraction of the iterations that full convergence needs when margins are wide.
    A ``companion`` channel is iterated in the same batched calls (its own loop cost as much per iteration
    as the whole batch's: the per-call cost dominates a single channel) and then alone until it is done.
    """
    polish_after = max(POLISH_AFTER, POLISH_ITERATIONS_PER_CANDIDATE * len(candidates))
    # The check runs after every iteration on a handful of candidates, where numpy's per-call cost would
    # match the iteration's own: plain Python floats, same comparisons.
    positions = candidates.tolist()
    while True:
        lower, upper = batch.lower[candidates].tolist(), batch.upper[candidates].tolist()
        iterations = batch.iterations[candidates].tolist()
        best_lower = max(lower)
        order = sorted(range(len(upper)), key=upper.__getitem__)
        top, runner_up = upper[order[-1]], (upper[order[-2]] if len(upper) > 1 else -np.inf)
        needed, slow, open_question = [], [], False
        for i, c in enumerate(positions):
            # c is near-best for sure if it beats every *other* candidate's upper bound less the tolerance
            # (either c is the best, or the best is at most tie_tolerance above it).
            surely_in = lower[i] >= (runner_up if i == order[-1] else top) - tie_tolerance
            surely_out = upper[i] < best_lower - tie_tolerance
            precise = upper[i] - lower[i] <= tolerance
            open_question = open_question or not (surely_in or surely_out or precise)
            if not surely_out and not precise and iterations[i] < max_iterations:
                needed.append(c)
                if iterations[i] >= polish_after and (iterations[i] - polish_after) % POLISH_EVERY == 0:
                    slow.append(c)
        if not open_question or not needed:
            certified = not open_question
            break
        if companion is not None and companion.is_open(batch):
            if companion.polish_due(batch):
                slow.append(companion.channel)
            needed.append(companion.channel)
        if slow:
            batch.polish(np.array(slow, dtype=np.int64))
        batch.iterate(np.array(needed, dtype=np.int64))
    while companion is not None and companion.is_open(batch):
        # The candidates are settled; the companion goes on alone, as it would have from the start.
        if companion.polish_due(batch):
            batch.polish(np.array([companion.channel]))
        else:
            batch.iterate(np.array([companion.channel]))
    tied = batch.lower[candidates] >= batch.lower[candidates].max() - tie_tolerance
    return CertifiedChoice(batch.result(), tied, certified)
