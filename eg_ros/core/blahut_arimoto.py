"""Channel capacity by the Blahut-Arimoto algorithm, for a batch of channels at once.

Every iteration yields a lower bound (the mutual information I of the current source) and an upper
bound (max_x KL(p(.|x) || q)) of the capacity, so the capacity lies in [capacity, capacity + gap].
Each channel of a batch stops on its own, by one of two rules:

- ``gap`` (default): when the gap is at most ``tolerance``: a certificate, so the answer is within
  ``tolerance`` of the true capacity whatever the starting source (warm starts are then safe).
- ``change`` (the paper's rule, Appendix A, with tolerance 1e-6 and 1000 iterations): when I
  changes by less than ``tolerance`` from one iteration to the next. Its error depends on the
  starting source and can be far larger than the tolerance on the near-degenerate channels of a
  learnt model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eg_ros.settings import check, default

from .lazy_jit import njit
from .newton_polish import _information, _polish_source, _unreached_outputs_diverge

NATS_PER_BIT = float(np.log(2.0))
#: The paper's iteration budget per channel (Appendix A).
PAPER_MAX_ITERATIONS = 1000
#: Iterations after which an uncertified channel's source is refined by Newton's method
#: (polish_source), and the iterations between refinements. With many candidates (the sequence
#: objective's 25) the first one waits for POLISH_ITERATIONS_PER_CANDIDATE iterations per
#: candidate, so that BA settles the easy channels before the polish is paid for. The values were
#: chosen side by side (docs/DESIGN.md).
POLISH_AFTER, POLISH_EVERY, POLISH_ITERATIONS_PER_CANDIDATE = 30, 200, 4
#: Besides that schedule, a channel still open after EARLY_LOOK (then 2, 4, ... times EARLY_LOOK)
#: iterations is polished at once if BA's own rate (the last ratio of its gaps) predicts more than
#: POLISH_COST_ITERATIONS further iterations before its gap is small enough to decide it: near-tied
#: candidates stall at a ratio near 1 after a few iterations, and would otherwise wait for
#: POLISH_AFTER. A look earlier than EARLY_LOOK sees a rate that is not yet BA's asymptotic one
#: (docs/DESIGN.md).
EARLY_LOOK, POLISH_COST_ITERATIONS = 4, 20


def to_units(value_nats: np.ndarray | float, units: str) -> np.ndarray | float:
    """Convert nats to ``units`` ('nats' or 'bits')."""
    return value_nats / NATS_PER_BIT if check("units", units) == "bits" else value_nats


def check_ba_settings(
    tolerance: float, max_iterations: int, stopping: str = default("stopping")
) -> None:
    """ValueError naming a bad Blahut-Arimoto setting and what it must be."""
    check("stopping", stopping)
    check("tolerance", tolerance)
    check("max_iterations", max_iterations)


@dataclass(frozen=True)
class CapacityResult:
    """Blahut-Arimoto results for C channels with X inputs.

    Attributes:
        capacity: (C,) mutual information of the last evaluated source, nats (a lower bound of the
            capacity).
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
        products *= channels  # in place: one temporary of the channels' size, not two
        return products.sum(axis=-1)
    logs = np.log(channels, out=np.zeros_like(channels), where=channels > 0)
    return (channels * logs).sum(axis=-1)


#: numpy sums a row of up to this many entries in eight running sums, and longer ones in halves.
PAIRWISE_BLOCK = 128


def neg_entropy_beside_last(channels: np.ndarray) -> np.ndarray:
    """(C, X) sum_y P log P of every row of a (C, X, Y) batch whose channels differ from the last
    in a few rows (the gains request's candidates beside its baseline): a row equal to the last
    channel's takes its value, and logs are taken of the changed rows alone. Equal to
    :func:`row_neg_entropy` to the bit."""
    if channels.shape[2] <= PAIRWISE_BLOCK:
        # Compiled: in numpy, finding the changed rows cost as much as their logs.
        return _neg_entropy_beside_last(np.ascontiguousarray(channels, dtype=np.float64))
    base = row_neg_entropy(channels[-1])
    result = np.empty(channels.shape[:2])
    result[:] = base
    changed = (channels[:-1] != channels[-1]).any(axis=2)
    result[:-1][changed] = row_neg_entropy(channels[:-1][changed])
    return result


@njit(cache=True)
def _neg_entropy_beside_last(channels: np.ndarray) -> np.ndarray:
    """neg_entropy_beside_last of rows of at most PAIRWISE_BLOCK entries, compiled."""
    n_channels, n_inputs, n_outputs = channels.shape
    result = np.empty((n_channels, n_inputs))
    products = np.empty(n_outputs)
    last = channels[n_channels - 1]
    for x in range(n_inputs):
        result[n_channels - 1, x] = _row_neg_entropy(last[x], products)
    for c in range(n_channels - 1):
        for x in range(n_inputs):
            row, base = channels[c, x], last[x]
            same = True
            for y in range(n_outputs):
                if row[y] != base[y]:
                    same = False
                    break
            result[c, x] = result[n_channels - 1, x] if same else _row_neg_entropy(row, products)
    return result


@njit(cache=True)
def _row_neg_entropy(row: np.ndarray, products: np.ndarray) -> float:
    """sum_y P log P of one (Y,) row, Y <= PAIRWISE_BLOCK, 0 log 0 = 0, summed in numpy's order
    (so to the bit): eight running sums, then the rest; ``products`` (Y,) is scratch."""
    n = len(row)
    for y in range(n):
        products[y] = row[y] * np.log(row[y]) if row[y] > 0.0 else 0.0
    if n < 8:
        total = 0.0
        for y in range(n):
            total += products[y]
        return total
    s0, s1, s2, s3 = products[0], products[1], products[2], products[3]
    s4, s5, s6, s7 = products[4], products[5], products[6], products[7]
    y = 8
    while y < n - n % 8:
        s0 += products[y]
        s1 += products[y + 1]
        s2 += products[y + 2]
        s3 += products[y + 3]
        s4 += products[y + 4]
        s5 += products[y + 5]
        s6 += products[y + 6]
        s7 += products[y + 7]
        y += 8
    total = ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))
    for k in range(y, n):
        total += products[k]
    return total


class BlahutArimotoBatch:
    """The iteration state of a (C, X, Y) batch of channels; iterate any subset, read the
    bounds."""

    def __init__(
        self,
        channels: np.ndarray,
        initial_source: np.ndarray | None = None,
        neg_entropy: np.ndarray | None = None,
    ):
        """``neg_entropy`` (C, X): the rows' sum_y P log P where the caller has them (see
        :func:`neg_entropy_beside_last`)."""
        # One compiled kernel serves every batch: numba compiles anew for each array layout and
        # dtype.
        self.channels = channels = np.ascontiguousarray(channels, dtype=np.float64)
        n_channels, n_inputs, _ = channels.shape
        self.neg_entropy = row_neg_entropy(channels) if neg_entropy is None else neg_entropy
        self.source = (
            np.full((n_channels, n_inputs), 1.0 / n_inputs)
            if initial_source is None
            else np.array(initial_source, dtype=np.float64, order="C")
        )
        self.lower = np.full(n_channels, -np.inf)
        self.upper = np.full(n_channels, np.inf)
        self.previous_lower = np.full(n_channels, np.nan)
        #: upper - lower before the last iteration: with the gap after it, BA's rate of
        #: convergence.
        self.previous_gap = np.full(n_channels, np.inf)
        self.iterations = np.zeros(n_channels, dtype=np.int64)
        #: Channels whose polish once failed: it would fail again from the same start, so BA goes
        #: on alone.
        self.unpolishable = np.zeros(n_channels, dtype=np.bool_)

    def _state(self) -> tuple:
        """The arrays the compiled kernels update in place, in their argument order."""
        return (
            self.channels,
            self.neg_entropy,
            self.source,
            self.lower,
            self.upper,
            self.previous_lower,
            self.previous_gap,
            self.iterations,
        )

    def iterate(self, which: np.ndarray) -> None:
        """One iteration of the channels ``which`` (indices): bounds at the current source, then
        the source update."""
        _iterate(*self._state(), np.asarray(which, dtype=np.int64))

    def polish(self, which: np.ndarray) -> None:
        """Refine the sources of channels ``which`` by Newton's method
        (:func:`.newton_polish.polish_source`), keeping a refined source only where its bounds are
        tighter, then evaluate the bounds there (one iteration)."""
        _polish(*self._state(), self.unpolishable, np.asarray(which, dtype=np.int64))

    @property
    def gap(self) -> np.ndarray:
        return np.maximum(self.upper - self.lower, 0.0)

    def converged(self, tolerance: float, stopping: str) -> np.ndarray:
        """(C,) bool: the channels that meet the stopping rule."""
        if stopping == "gap":
            return self.upper - self.lower <= tolerance
        return np.abs(self.lower - self.previous_lower) < tolerance

    def result(self) -> CapacityResult:
        return CapacityResult(
            self.lower.copy(), self.gap, self.iterations.copy(), self.source.copy()
        )


@njit(cache=True)
def _iterate(
    channels: np.ndarray,
    neg_entropy: np.ndarray,
    source: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    previous_lower: np.ndarray,
    previous_gap: np.ndarray,
    iterations: np.ndarray,
    which: np.ndarray,
) -> None:
    """One BA iteration of the channels ``which`` of a (C, X, Y) batch, in place: the bounds at the
    current source, then the source update. Compiled: on the handful of small channels of a gains
    request, numpy's dozen calls per iteration cost more than their arithmetic."""
    log_output = np.empty(channels.shape[2])
    for c in which:
        rows, p = channels[c], source[c]
        output = p @ rows  # q, BLAS as numpy's products
        for y in range(len(output)):
            # An output with q = 0 has p(y|x) = 0 for every input in use; the unused inputs that
            # reach it are marked below.
            log_output[y] = np.log(output[y]) if output[y] > 0.0 else 0.0
        divergence = neg_entropy[c] - rows @ log_output  # KL(p(.|x) || q) per input
        information = p @ divergence
        _unreached_outputs_diverge(rows, output, divergence)
        top = divergence.max()
        # Every iterate's bounds are valid: keep the tightest seen (BA's lower bound only rises;
        # its upper bound does not fall monotonically).
        previous_lower[c] = lower[c]
        previous_gap[c] = upper[c] - lower[c]
        lower[c] = information
        upper[c] = min(upper[c], top)
        iterations[c] += 1
        if top == np.inf:
            # Only an unused input diverges, and mass 0 stays 0 under the multiplicative update:
            # scale by the largest divergence of the used inputs instead.
            used = p > 0.0
            weights = np.where(used, np.exp(divergence - divergence[used].max()) * p, 0.0)
        else:
            weights = np.exp(divergence - top) * p
        source[c] = weights / weights.sum()


@njit(cache=True)
def _polish(
    channels: np.ndarray,
    neg_entropy: np.ndarray,
    source: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    previous_lower: np.ndarray,
    previous_gap: np.ndarray,
    iterations: np.ndarray,
    unpolishable: np.ndarray,
    which: np.ndarray,
) -> None:
    """BlahutArimotoBatch.polish, compiled so that certify_near_best's loop can call it."""
    polished = np.empty(len(which), dtype=np.int64)
    n_polished = 0
    for c in which:
        if unpolishable[c]:
            continue
        refined = _polish_source(channels[c], neg_entropy[c], source[c])
        value, divergence = _information(channels[c], neg_entropy[c], refined)
        if divergence.max() - value < upper[c] - lower[c] and value >= lower[c] - 1e-15:
            source[c] = refined
        else:
            unpolishable[c] = True
        polished[n_polished] = c
        n_polished += 1
    if n_polished:
        _iterate(
            channels,
            neg_entropy,
            source,
            lower,
            upper,
            previous_lower,
            previous_gap,
            iterations,
            polished[:n_polished],
        )


def blahut_arimoto(
    channels: np.ndarray,
    tolerance: float = default("tolerance"),
    max_iterations: int = default("max_iterations"),
    initial_source: np.ndarray | None = None,
    stopping: str = default("stopping"),
) -> CapacityResult:
    """Capacity of each channel of a (C, X, Y) batch of row-stochastic matrices, in nats.

    ``initial_source`` (C, X) warm-starts the iteration (a positive source; the default is
    uniform). ``stopping`` is ``gap`` or ``change`` (see the module docstring)."""
    check_ba_settings(tolerance, max_iterations, stopping)
    batch = BlahutArimotoBatch(channels, initial_source)
    active = np.arange(len(channels))
    while len(active):
        batch.iterate(active)
        done = batch.converged(tolerance, stopping)[active] | (
            batch.iterations[active] >= max_iterations
        )
        active = active[~done]
    return batch.result()


@dataclass(frozen=True)
class CertifiedChoice:
    """Capacities of candidate channels iterated until the set of near-best candidates is certain.

    ``tied``: (C,) bool, the candidates whose capacity is within ``tie_tolerance`` of the best one;
    ``certified``: whether the bounds prove that set. False only when ``max_iterations`` ran out:
    ``tied`` then adds every candidate whose interval still reaches the best lower bound less
    ``tie_tolerance``, the candidates the bounds cannot tell from the best (tied at the certified
    precision).
    """

    result: CapacityResult
    tied: np.ndarray
    certified: bool


@dataclass(frozen=True)
class Companion:
    """A channel of the batch outside the candidates (the baseline E^T(s) of the gains) that rides
    along in the candidates' batched iterations until its gap is at most ``tolerance`` or it has
    run ``max_iterations``; it is polished once, after POLISH_AFTER iterations."""

    channel: int
    tolerance: float
    max_iterations: int


@njit(cache=True)
def _companion_open(
    lower: np.ndarray,
    upper: np.ndarray,
    iterations: np.ndarray,
    channel: int,
    tolerance: float,
    max_iterations: int,
) -> bool:
    """Whether the companion channel still needs iterations: its gap above ``tolerance`` and budget
    left."""
    return not (
        upper[channel] - lower[channel] <= tolerance or iterations[channel] >= max_iterations
    )


@njit(cache=True)
def _companion_polish_due(iterations: np.ndarray, channel: int) -> bool:
    return iterations[channel] == POLISH_AFTER


@njit(cache=True)
def _is_early_look(iterations: int, polish_after: int) -> bool:
    """Whether a channel's rate is looked at after this many iterations: EARLY_LOOK times a power
    of 2, below polish_after. Doubling bounds the looks (and the polishes they may call) to a
    handful per request."""
    if iterations < EARLY_LOOK or iterations >= polish_after or iterations % EARLY_LOOK:
        return False
    multiple = iterations // EARLY_LOOK
    return multiple & (multiple - 1) == 0


@njit(cache=True)
def _iterations_to(gap: float, previous_gap: float, target: float) -> float:
    """BA iterations until ``gap`` falls to ``target`` if it keeps shrinking by gap / previous_gap
    per iteration (BA converges linearly); infinite if it did not shrink."""
    if gap <= target:
        return 0.0
    if not gap < previous_gap:
        return np.inf
    return np.log(target / gap) / np.log(gap / previous_gap)


@njit(cache=True)
def _triage(
    lower: np.ndarray,
    upper: np.ndarray,
    previous_gap: np.ndarray,
    iterations: np.ndarray,
    candidates: np.ndarray,
    tie_tolerance: float,
    tolerance: float,
    max_iterations: int,
    polish_after: int,
    polish_every: int,
    companion: int,
    companion_polish: bool,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """What certify_near_best does next: (channels to iterate, channels to polish first, whether
    the near-best set is still open). ``companion``: an open companion's channel, which rides along
    (and is polished first if ``companion_polish``) while the set is open, or -1. Compiled: it runs
    after every iteration, over up to 125 candidates."""
    n = len(candidates)
    best_lower, top, runner_up, top_position = -np.inf, -np.inf, -np.inf, -1
    for i in range(n):
        c = candidates[i]
        best_lower = max(best_lower, lower[c])
        if upper[c] >= top:  # >=: of equal upper bounds the last counts as the top
            runner_up, top, top_position = top, upper[c], i
        elif upper[c] > runner_up:
            runner_up = upper[c]
    needed = np.empty(n + 1, dtype=np.int64)
    slow = np.empty(n + 1, dtype=np.int64)
    n_needed = n_slow = 0
    open_question = False
    for i in range(n):
        c = candidates[i]
        # c is near-best for sure if it beats every *other* candidate's upper bound less the
        # tolerance (either c is the best, or the best is at most tie_tolerance above it).
        surely_in = lower[c] >= (runner_up if i == top_position else top) - tie_tolerance
        surely_out = upper[c] < best_lower - tie_tolerance
        precise = upper[c] - lower[c] <= tolerance
        open_question = open_question or not (surely_in or surely_out or precise)
        if not surely_out and not precise and iterations[c] < max_iterations:
            needed[n_needed] = c
            n_needed += 1
            scheduled = (
                iterations[c] >= polish_after
                and (iterations[c] - polish_after) % polish_every == 0
            )
            # The gap that would decide c: below the distance to the near-best threshold, or the
            # tolerance.
            deciding_gap = max(tolerance, best_lower - tie_tolerance - lower[c])
            early = (
                _is_early_look(iterations[c], polish_after)
                and not surely_in
                and _iterations_to(upper[c] - lower[c], previous_gap[c], deciding_gap)
                > POLISH_COST_ITERATIONS
            )
            if scheduled or early:
                slow[n_slow] = c
                n_slow += 1
    if open_question and n_needed and companion >= 0:
        if companion_polish:
            slow[n_slow] = companion
            n_slow += 1
        needed[n_needed] = companion
        n_needed += 1
    return needed[:n_needed], slow[:n_slow], open_question


def certify_near_best(
    batch: BlahutArimotoBatch,
    candidates: np.ndarray,
    tie_tolerance: float,
    tolerance: float,
    max_iterations: int,
    companion: Companion | None = None,
) -> CertifiedChoice:
    """Iterate the ``candidates`` channels of ``batch`` until every one is proven within
    ``tie_tolerance`` of the best candidate capacity or proven below it, or its own gap is at most
    ``tolerance``.

    The answer is the set the exact capacities give (up to ``tolerance`` at its boundary), whatever
    the starting sources, at a fraction of the iterations that full convergence needs when margins
    are wide. A ``companion`` channel is iterated in the same batched calls (its own loop cost as
    much per iteration as the whole batch's: the per-call cost dominates a single channel) and then
    alone until it is done."""
    polish_after = max(POLISH_AFTER, POLISH_ITERATIONS_PER_CANDIDATE * len(candidates))
    candidates = np.asarray(candidates, dtype=np.int64)
    # Plain int and float arguments: numba compiles anew for every argument type.
    rider = (
        (-1, 0.0, 0)
        if companion is None
        else (int(companion.channel), float(companion.tolerance), int(companion.max_iterations))
    )
    certified = _certify(
        *batch._state(),
        batch.unpolishable,
        candidates,
        float(tie_tolerance),
        float(tolerance),
        int(max_iterations),
        polish_after,
        POLISH_EVERY,
        *rider,
    )
    threshold = batch.lower[candidates].max() - tie_tolerance
    tied = batch.lower[candidates] >= threshold
    if not certified:
        tied |= batch.upper[candidates] >= threshold
    return CertifiedChoice(batch.result(), tied, certified)


@njit(cache=True)
def _certify(
    channels: np.ndarray,
    neg_entropy: np.ndarray,
    source: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    previous_lower: np.ndarray,
    previous_gap: np.ndarray,
    iterations: np.ndarray,
    unpolishable: np.ndarray,
    candidates: np.ndarray,
    tie_tolerance: float,
    tolerance: float,
    max_iterations: int,
    polish_after: int,
    polish_every: int,
    companion: int,
    companion_tolerance: float,
    companion_max_iterations: int,
) -> bool:
    """certify_near_best's loop, compiled: at T = 1 its dozen iterations a request cost more in
    Python's calls than in arithmetic. ``companion`` is the companion's channel or -1. Returns
    whether certified."""
    state = (channels, neg_entropy, source, lower, upper, previous_lower, previous_gap, iterations)
    while True:
        riding = companion >= 0 and _companion_open(
            lower, upper, iterations, companion, companion_tolerance, companion_max_iterations
        )
        needed, slow, open_question = _triage(
            lower,
            upper,
            previous_gap,
            iterations,
            candidates,
            tie_tolerance,
            tolerance,
            max_iterations,
            polish_after,
            polish_every,
            companion if riding else -1,
            riding and _companion_polish_due(iterations, companion),
        )
        if not open_question or len(needed) == 0:
            break
        if len(slow):
            _polish(*state, unpolishable, slow)
        _iterate(*state, needed)
    if companion >= 0:
        alone = np.array([companion], dtype=np.int64)
        while _companion_open(
            lower, upper, iterations, companion, companion_tolerance, companion_max_iterations
        ):
            # The candidates are settled; the companion goes on alone, as it would have from the
            # start.
            if _companion_polish_due(iterations, companion):
                _polish(*state, unpolishable, alone)
            else:
                _iterate(*state, alone)
    return not open_question


def compile_kernels() -> None:
    """Compile (or load from numba's cache beside the sources) the BA iteration, its triage and the
    Newton polish (see :func:`eg_ros.core.criteria.compile_kernels`)."""
    channels = np.array([[[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.5, 0.5]]] * 2)
    certify_near_best(
        BlahutArimotoBatch(channels), np.array([0]), 1e-8, 1e-10, 40, Companion(1, 1e-6, 40)
    )
    BlahutArimotoBatch(channels).polish(np.array([0]))
    neg_entropy_beside_last(channels)
