"""Exploration criteria: the gain of every candidate (action or action sequence) at a state.

Each candidate comes with hypothetical experience: ``samples[c, j, k]`` is the state reached at
step k of the j-th trajectory of candidate c (one step for the action objective, T steps for the
sequence objective). The experience is either *oracle* (tried out in the real world without moving
the agent, as in Algorithm 1) or *predictive* (drawn from the model's own posterior predictive,
needing no oracle).

- ``eg``: empowerment gain, E^T(s) under the model updated with the candidate's samples minus
  E^T(s) now.
- ``ig``: information gain, KL(updated posterior || current posterior) summed over the touched (s,
  a).
- ``pe``: prediction error (surprise), -log p(s' | s, a) of the samples under the current model,
  summed over a trajectory's steps and averaged over trajectories.
- ``novelty``: count-based novelty -log((N(s') + 1) / (N + S)) of the states the samples reach,
  with N(s') the observed arrivals at s' and N all arrivals; summed and averaged like ``pe``.
- ``random``: every gain 0, so the seeded tie-break picks uniformly.

Each is one entry of ``CRITERION_TABLE`` (its gain function, the node that serves it, whether it
needs try-outs), which ``compute_gains``, the nodes, the explorer and the runner read. All gains
are in nats."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from eg_ros.settings import check, default

from .blahut_arimoto import (
    PAPER_MAX_ITERATIONS,
    BlahutArimotoBatch,
    Companion,
    blahut_arimoto,
    certify_near_best,
    neg_entropy_beside_last,
)
from .blahut_arimoto import compile_kernels as compile_ba_kernels
from .certify_means import certify_near_best_means
from .channel import RowChanges, check_channel_fits, compose_channels
from .decomposition import Decomposer, GainDecomposition, decompose_gain
from .dirichlet import dirichlet_kl
from .forward_model import ForwardModel
from .sparse_model import compile_kernels as compile_sparse_kernels
from .work_bounds import check_hypothetical_states
from .world import action_sequences

#: Iteration budget of the baseline E^T(s), which only shifts every gain equally (the paper's
#: budget).
BASELINE_MAX_ITERATIONS = PAPER_MAX_ITERATIONS
#: Share of the uniform source mixed into a warm start.
WARM_START_UNIFORM_SHARE = 1e-10
#: The most work the certified rule spends on one channel of a request, in iterations x inputs x
#: outputs, before the candidates the bounds cannot separate are tied. An iteration's cost grows
#: about eightfold with each step of T (5**T sequences over the cells within T steps), so a
#: bound in iterations alone let a request at T = 5 run for seconds. Under the neighbours support
#: at T <= 4 (at most 625 sequences over 41 cells) `max_iterations` binds first. Under `all` the
#: outputs are the states the model tells apart, so on a large or well-explored map the work
#: binds sooner.
CHANNEL_WORK_BUDGET = 3e8


def iteration_budget(max_iterations: int, shape: tuple[int, int, int]) -> int:
    """Iterations per channel of a batch of ``shape`` (C, X, Y) under the certified rule:
    ``max_iterations``, or fewer where the channels are so large that CHANNEL_WORK_BUDGET binds."""
    _, n_inputs, n_outputs = shape
    return max(1, min(int(max_iterations), int(CHANNEL_WORK_BUDGET // (n_inputs * n_outputs))))


@dataclass(frozen=True)
class GainSettings:
    """What to compute. ``horizon`` is the empowerment horizon T (and the sequence length of the
    sequence objective); ``samples`` the hypothetical trajectories of one batch; ``batches`` (K)
    the independent batches per candidate, whose gains are averaged: the same estimand as one
    batch (the gain of an update by ``samples`` try-outs) with K times less variance."""

    criterion: str = default("criterion")
    horizon: int = default("horizon")
    objective: str = default("objective")
    samples: int = default("samples")
    gain_mode: str = default("gain_mode")
    tolerance: float = default("tolerance")
    max_iterations: int = default("max_iterations")
    stopping: str = default("stopping")
    tie_tolerance: float = default("tie_tolerance")
    report_tolerance: float = default("report_tolerance")
    max_channel_bytes: int = default("max_channel_bytes")
    batches: int = default("batches")

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            check(name, getattr(self, name))

    @property
    def criterion_entry(self) -> Criterion:
        """This criterion's entry in CRITERION_TABLE."""
        return CRITERION_TABLE[self.criterion]

    @property
    def trajectory_length(self) -> int:
        return self.criterion_entry.trajectory_length(self)

    @property
    def draws(self) -> int:
        """Hypothetical trajectories per candidate a request carries: K batches of ``samples``."""
        return self.samples * self.batches

    def candidates(self, n_actions: int) -> np.ndarray:
        """(C, L) the action sequences of the candidates: the single actions, or all sequences of
        length T."""
        if self.objective == "action":
            return np.arange(n_actions)[:, None]
        return action_sequences(self.horizon, n_actions)

    def needs_samples(self) -> bool:
        return self.criterion_entry.needs_samples

    def check_work(self, n_actions: int, n_states: int) -> None:
        """WorkTooLargeError or ChannelTooLargeError, naming the bound, if a request of these
        settings would enumerate, carry or compose more than the work bounds allow
        (:mod:`.work_bounds`), its channels on ``n_states`` states. A few logarithms, whatever
        the horizon: call it before anything that the horizon sizes."""
        length = candidate_length(self)
        draws = self.draws if self.needs_samples() else 1
        n_candidates = check_hypothetical_states(n_actions, length, draws, length)
        if self.criterion_entry.builds_channels:
            check_channel_fits(
                n_actions,
                n_states,
                self.horizon,
                n_candidates * self.batches + 1,
                self.max_channel_bytes,
            )


@dataclass(frozen=True)
class GainResult:
    """Gains (C,) in nats; for ``eg`` also the current empowerment E^T(s), the most BA iterations
    and the largest capacity gap of any channel, the source (A**T,) of E^T(s) (a warm start for the
    next request), and whether the set of near-best candidates is certified by the BA bounds.

    ``eg`` gains are as precise as the decision needs: the true gain of candidate c lies within
    ``candidate_gaps[c] + gap_of_empowerment`` of ``gains[c]`` (a clearly losing candidate may stay
    coarse). ``decomposition()`` splits ``eg`` gains into novelty, learning progress and residual
    (eqs. 10-12), at the sources Blahut-Arimoto reports."""

    gains: np.ndarray
    empowerment: float = float("nan")
    iterations: int = 0
    gap: float = 0.0
    source: np.ndarray | None = None
    certified: bool = True
    candidate_gaps: np.ndarray | None = None
    empowerment_gap: float = 0.0
    decomposer: Callable[[np.ndarray | None], GainDecomposition] | None = None

    def decomposition(self, candidates: np.ndarray | None = None) -> GainDecomposition | None:
        """The eqs. (10)-(12) terms of ``candidates`` (default all), in nats; None for criteria
        other than eg."""
        return None if self.decomposer is None else self.decomposer(candidates)


def predictive_samples(
    model: ForwardModel,
    state: int,
    sequences: np.ndarray,
    n_samples: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """(C, n, L) hypothetical trajectories drawn from the model: per candidate, theta ~
    Dir(posterior) once for each (s, a) its trajectories meet, then next states ~
    Categorical(theta).

    Drawn a step at a time for all candidates together: the thetas a step needs first, as
    normalised gamma variates in the order of their (candidate, s, a) keys, then one uniform per
    trajectory, inverted through its theta's cumulative sums: one generator call per step, not one
    per theta and per group of trajectories, whose overhead dominated the sequence objective's
    steps."""
    n_candidates, length = sequences.shape
    n_states, n_actions = model.n_states, model.n_actions
    visited = np.empty((n_candidates, n_samples, length), dtype=np.int64)
    if length == 1:
        # Single actions: one theta per candidate, in candidate (= key) order, and none of the
        # bookkeeping below, which would cost more than the draws. The same draws, in the same
        # order, as below.
        thetas = model.draw_rows(np.full(n_candidates, int(state)), sequences[:, 0], rng)
        rows = np.broadcast_to(
            np.cumsum(thetas, axis=1)[:, None, :], (n_candidates, n_samples, n_states)
        )
        visited[:, :, 0] = _next_states(rows, rng)
        return visited
    current = np.full((n_candidates, n_samples), int(state), dtype=np.int64)
    candidate = np.arange(n_candidates)[:, None]
    keys_drawn = np.zeros(0, dtype=np.int64)  # sorted (candidate, s, a) keys with a theta
    cumulative = np.zeros((0, n_states))  # their thetas' cumulative sums, in key order
    for k in range(length):
        keys = (candidate * n_states + current) * n_actions + sequences[:, k:k + 1]
        needed = np.unique(keys)
        new = needed[~np.isin(needed, keys_drawn)]
        if len(new):
            rows_state, rows_action = (new // n_actions) % n_states, new % n_actions
            thetas = model.draw_rows(rows_state, rows_action, rng)
            keys_drawn = np.concatenate([keys_drawn, new])
            cumulative = np.concatenate([cumulative, np.cumsum(thetas, axis=1)])
            order = np.argsort(keys_drawn, kind="stable")
            keys_drawn, cumulative = keys_drawn[order], cumulative[order]
        current = _next_states(cumulative[np.searchsorted(keys_drawn, keys)], rng)
        visited[:, :, k] = current
    return visited


def draw_predictive(
    model: ForwardModel, state: int, settings: GainSettings, rng: np.random.Generator
) -> np.ndarray:
    """(C, K n, L) predictive samples of ``settings``' candidates: each of the K batches of a
    candidate draws its own thetas, so that the batches are independent given the posterior.
    Batch k of candidate c is ``[:, k n:(k + 1) n]``; with K = 1 these are predictive_samples'
    draws."""
    sequences = settings.candidates(model.n_actions)
    batches = settings.batches
    drawn = predictive_samples(
        model, state, np.repeat(sequences, batches, axis=0), settings.samples, rng
    )
    return drawn.reshape(len(sequences), batches * settings.samples, drawn.shape[2])


def _next_states(cumulative: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(C, n) next states, one uniform draw per trajectory inverted through its theta's (C, n, S)
    cumulative sums. u lies in (0, total]: it falls in the interval of a state with mass, never in
    an empty one."""
    u = (1.0 - rng.random(cumulative.shape[:2])) * cumulative[:, :, -1]
    return (cumulative < u[:, :, None]).sum(axis=2)


def check_samples(
    samples: np.ndarray, n_candidates: int, length: int, n_states: int
) -> np.ndarray:
    """Validate (C, n, L) hypothetical samples; ValueError naming the problem."""
    samples = np.asarray(samples)
    if (
        samples.ndim != 3
        or samples.shape[0] != n_candidates
        or samples.shape[2] != length
        or samples.shape[1] < 1
    ):
        raise ValueError(
            f"samples have shape {samples.shape}, expected (candidates, n >= 1, steps) = "
            f"({n_candidates}, n, {length})"
        )
    if not np.issubdtype(samples.dtype, np.integer):
        raise ValueError("samples must be integer state indices")
    if samples.size and (samples.min() < 0 or samples.max() >= n_states):
        raise ValueError(f"samples name states outside 0..{n_states - 1}")
    return samples.astype(np.int64, copy=False)


def _hypothetical_rows(
    model: ForwardModel,
    state: int,
    sequences: np.ndarray,
    samples: np.ndarray,
    positions: np.ndarray | None = None,
    width: int | None = None,
):
    """Group the candidates' hypothetical transitions by (candidate, s, a).

    Returns (candidate, s, a) arrays of the J touched rows and the (J, S) counts added to each,
    or (J, W) where ``positions`` (shaped like ``samples``) gives each sample's column of W."""
    n_candidates, n_samples, length = samples.shape
    if positions is None:
        positions, width = samples, model.n_states
    if length == 1 and (sequences[:, 0] == np.arange(n_candidates)).all():
        # Single actions (the action objective, every step of a run): candidate c touches row
        # (state, c) only, so the rows come in the order np.unique gives below, and one bincount
        # fills them.
        rows = np.arange(n_candidates)
        offsets = (rows * width)[:, None]
        added = np.bincount((positions[:, :, 0] + offsets).ravel(), minlength=n_candidates * width)
        return (
            rows,
            np.full(n_candidates, state),
            rows,
            added.reshape(n_candidates, width).astype(float),
        )
    sources = np.concatenate(
        [np.full((n_candidates, n_samples, 1), state), samples[:, :, :-1]], axis=2
    )
    actions = np.broadcast_to(sequences[:, None, :], samples.shape)
    candidate = np.broadcast_to(np.arange(n_candidates)[:, None, None], samples.shape)
    keys = (candidate * model.n_states + sources) * model.n_actions + actions
    unique_keys, inverse = np.unique(keys.ravel(), return_inverse=True)
    added = np.zeros((len(unique_keys), width))
    np.add.at(added, (inverse, positions.ravel()), 1.0)
    rows_action = unique_keys % model.n_actions
    rows_state = (unique_keys // model.n_actions) % model.n_states
    rows_candidate = unique_keys // (model.n_actions * model.n_states)
    return rows_candidate, rows_state, rows_action, added


def _trajectory_mean(values: np.ndarray) -> np.ndarray:
    """(C, n, L) per-step values -> (C,) sum over steps, mean over trajectories."""
    return values.sum(axis=2).mean(axis=1)


def split_batches(
    samples: np.ndarray, sequences: np.ndarray, batches: int
) -> tuple[np.ndarray, np.ndarray]:
    """(C, K n, L) samples and (C, L) sequences as C K candidates of one batch each: (C K, n, L)
    and (C K, L), batch k of candidate c at c K + k. ValueError unless K divides the samples."""
    n_candidates, draws, length = samples.shape
    if draws % batches:
        raise ValueError(
            f"{draws} samples per candidate do not split into {batches} equal batches; send "
            f"batches x samples = {batches} x n"
        )
    return (
        samples.reshape(n_candidates * batches, draws // batches, length),
        np.repeat(sequences, batches, axis=0),
    )


def compute_gains(
    model: ForwardModel,
    state: int,
    settings: GainSettings,
    samples: np.ndarray | None,
    initial_source: np.ndarray | None = None,
) -> GainResult:
    """Gains of every candidate of ``settings`` at ``state``, from (C, K n, L) hypothetical
    ``samples`` (K = ``settings.batches``; each batch's gain is computed on its own and the K are
    averaged), by the criterion's entry in CRITERION_TABLE.

    ``initial_source`` (A**T,) warm-starts Blahut-Arimoto of every ``eg`` channel; it is ignored
    under the ``change`` stopping rule, whose answer depends on the start (the paper starts from
    uniform)."""
    state = model.check_state(state)
    # Before anything the horizon sizes; the channels' own size is checked once it is known.
    settings.check_work(model.n_actions, 1)
    sequences = settings.candidates(model.n_actions)
    criterion = settings.criterion_entry
    if criterion.needs_samples:
        samples = check_samples(
            samples, len(sequences), settings.trajectory_length, model.n_states
        )
    return criterion.gains(model, state, settings, sequences, samples, initial_source)


def random_gains(model, state, settings, sequences, samples, initial_source) -> GainResult:
    """Every gain 0 (C,), so that the seeded tie-break picks uniformly; needs no model."""
    return GainResult(np.zeros(len(sequences)))


def prediction_error_gains(
    model, state, settings, sequences, samples, initial_source
) -> GainResult:
    """(C,) -log p(s' | s, a) of the samples under the current model, in nats, summed over a
    trajectory's steps and averaged over its trajectories: over all K batches at once, which is
    the mean of the K batches' means."""
    sources = np.concatenate(
        [np.full(samples.shape[:2] + (1,), state), samples[:, :, :-1]], axis=2
    )
    actions = np.broadcast_to(sequences[:, None, :], samples.shape)
    return GainResult(_trajectory_mean(-np.log(model.mean_at(actions, sources, samples))))


def novelty_gains(model, state, settings, sequences, samples, initial_source) -> GainResult:
    """(C,) count-based novelty -log((N(s') + 1) / (N + S)) of the states the samples reach, in
    nats, summed and averaged like prediction error."""
    arrivals = model.arrival_counts()
    novelty = -np.log((arrivals + 1.0) / (arrivals.sum() + model.n_states))
    return GainResult(_trajectory_mean(novelty[samples]))


def information_gain_gains(
    model, state, settings, sequences, samples, initial_source
) -> GainResult:
    """(C,) KL(updated posterior || current posterior) in nats, summed over the (s, a) a batch
    touches, averaged over the K batches."""
    n_candidates, batches = len(sequences), settings.batches
    rows_candidate, rows_state, rows_action, added, current, _ = _batch_rows(
        model, state, settings, sequences, samples, settings.trajectory_length
    )
    kl = dirichlet_kl(current + added, current)
    gains = np.bincount(rows_candidate, weights=kl, minlength=n_candidates * batches)
    return GainResult(gains.reshape(n_candidates, batches).mean(axis=1))


def _batch_rows(model, state, settings, sequences, samples, reach: int) -> tuple:
    """The rows each of the C K batches touches (see :func:`_hypothetical_rows`: candidate,
    state, action and (J, W) added counts), their (J, W) current posteriors, and the (W,) columns
    they are on (None: all S): what IG and EG both start from.

    The columns are the states within ``reach`` steps, which hold the rows' supports and every
    sample, where the support is local: so a request's cost does not grow with the map."""
    samples, sequences = split_batches(samples, sequences, settings.batches)
    columns, positions = model.local_states(state, reach), None
    if columns is not None:
        positions = np.minimum(np.searchsorted(columns, samples), len(columns) - 1)
        if (columns[positions] != samples).any():
            # A sample off the support: the full rows say so (dirichlet_kl raises).
            columns, positions = None, None
    rows_candidate, rows_state, rows_action, added = _hypothetical_rows(
        model, state, sequences, samples, positions, None if columns is None else len(columns)
    )
    current = model.posterior(rows_state, rows_action, columns)
    return rows_candidate, rows_state, rows_action, added, current, columns


def empowerment_gains(
    model: ForwardModel,
    state: int,
    settings: GainSettings,
    sequences: np.ndarray,
    samples: np.ndarray,
    initial_source: np.ndarray | None,
) -> GainResult:
    """(C,) E^T(s) under the model updated with each batch of a candidate's samples minus E^T(s)
    now, in nats, averaged over the K batches; certified as GainResult says."""
    n_candidates = len(sequences) * settings.batches
    rows_candidate, rows_state, rows_action, added, current, columns = _batch_rows(
        model, state, settings, sequences, samples, settings.horizon
    )
    updated = current + added
    updated /= updated.sum(axis=1, keepdims=True)
    deltas = updated - model.mean_rows(rows_state, rows_action, columns)
    targets = np.flatnonzero(added.any(axis=0))
    mean, start, rows_state, deltas, kept = model.channel_model(
        state,
        settings.horizon,
        targets if columns is None else columns[targets],
        rows_state,
        deltas,
        local=columns is not None,
    )
    settings.check_work(model.n_actions, mean.shape[1])
    changes = RowChanges(rows_candidate[kept], rows_state, rows_action[kept], deltas)
    # Candidate C (the last) is the current model, unchanged: the baseline E^T(s).
    channels = compose_channels(mean, start, settings.horizon, n_candidates + 1, changes)
    init = None
    if initial_source is not None and settings.stopping == "gap":
        # A little of the uniform source keeps every sequence alive: BA's multiplicative update
        # cannot revive an input whose mass has underflowed to zero.
        share = WARM_START_UNIFORM_SHARE
        init = np.broadcast_to(
            (1.0 - share) * initial_source + share / len(initial_source), channels.shape[:2]
        )
    neg_entropy = None  # the rows' sum P log P, where Blahut-Arimoto's batch has them
    if settings.stopping == "change":
        # The paper's rule: every channel from the uniform source until I changes by < tolerance.
        result = blahut_arimoto(
            channels,
            settings.tolerance,
            iteration_budget(settings.max_iterations, channels.shape),
            None,
            "change",
        )
        certified = False
    elif settings.batches > 1:
        return _mean_gains(settings, channels, init, n_candidates)
    else:
        batch, budget, baseline = _certifying(settings, channels, init, n_candidates)
        choice = certify_near_best(
            batch,
            np.arange(n_candidates),
            settings.tie_tolerance,
            settings.tolerance,
            budget,
            baseline,
        )
        result, certified = choice.result, choice.certified
        neg_entropy = batch.neg_entropy
    empowerment_now = result.capacity[-1]
    gains = result.capacity[:-1] - empowerment_now
    if not certified and settings.stopping == "gap":
        # The bounds could not settle the near-best set within the budget (BA converges
        # sublinearly on degenerate channels): the candidates they cannot tell from the best are
        # tied at the certified precision, and the seeded tie-break chooses among them.
        gains[choice.tied] = gains[choice.tied].max()
    return GainResult(
        gains,
        float(empowerment_now),
        int(result.iterations.max()),
        float(result.gap.max()),
        result.source[-1],
        certified,
        result.gap[:-1],
        float(result.gap[-1]),
        Decomposer(channels, result.source, neg_entropy),
    )


def _certifying(
    settings: GainSettings, channels: np.ndarray, init: np.ndarray | None, n_channels: int
) -> tuple[BlahutArimotoBatch, int, Companion]:
    """What certifies a request's near-best set: the BA batch of its ``n_channels`` candidate
    channels and (last) baseline, the iteration budget, and the baseline's companion. The baseline
    shifts every gain equally, so it is needed only to the reporting precision; the decision
    depends on the candidates alone, which run until the near-best set is proven."""
    batch = _candidates_batch(channels, init)
    budget = iteration_budget(settings.max_iterations, channels.shape)
    baseline = Companion(
        n_channels, settings.report_tolerance, min(budget, BASELINE_MAX_ITERATIONS)
    )
    return batch, budget, baseline


def _candidates_batch(channels: np.ndarray, init: np.ndarray | None) -> BlahutArimotoBatch:
    """The BA batch of a request's candidates and (last) baseline, whose channels share most rows:
    their entropies are computed once."""
    channels = np.ascontiguousarray(channels, dtype=np.float64)
    return BlahutArimotoBatch(channels, init, neg_entropy_beside_last(channels))


def _mean_gains(
    settings: GainSettings, channels: np.ndarray, init: np.ndarray | None, n_channels: int
) -> GainResult:
    """The GainResult of C candidates whose K batches are the first C K of ``channels`` (batch k
    of candidate c at c K + k) and whose baseline is the last: the gains are the means of the K,
    decided by :func:`certify_near_best_means`. Candidates tied at the certified precision get
    the best's gain, so that the seeded tie-break chooses among them."""
    batches = settings.batches
    n_candidates = n_channels // batches
    batch, budget, baseline = _certifying(settings, channels, init, n_channels)
    choice = certify_near_best_means(
        batch,
        np.arange(n_channels).reshape(n_candidates, batches),
        settings.tie_tolerance,
        settings.tolerance,
        budget,
        baseline,
    )
    result = choice.result
    empowerment_now = result.capacity[-1]
    gains = choice.lower - empowerment_now
    gains[choice.tied] = gains[choice.tied].max()
    return GainResult(
        gains,
        float(empowerment_now),
        int(result.iterations.max()),
        float(result.gap.max()),
        result.source[-1],
        choice.certified,
        choice.gap,
        float(result.gap[-1]),
        BatchMeans(
            Decomposer(channels, result.source, batch.neg_entropy), n_candidates, batches
        ),
    )


@dataclass(frozen=True)
class BatchMeans:
    """The eqs. (10)-(12) terms of C candidates as the means of their K batches' terms."""

    decomposer: Decomposer
    n_candidates: int
    batches: int

    def __call__(self, candidates: np.ndarray | None = None) -> GainDecomposition:
        chosen = np.arange(self.n_candidates) if candidates is None else np.asarray(candidates)
        expanded = (chosen[:, None] * self.batches + np.arange(self.batches)).ravel()
        parts = self.decomposer(expanded)
        return GainDecomposition(
            *(
                getattr(parts, name).reshape(len(chosen), self.batches).mean(axis=1)
                for name in ("gain", "novelty", "progress", "residual")
            )
        )


GainFunction = Callable[
    [ForwardModel, int, GainSettings, np.ndarray, "np.ndarray | None", "np.ndarray | None"],
    GainResult,
]


def candidate_length(settings: GainSettings) -> int:
    """Steps of one hypothetical trajectory: a candidate's length, T for the sequence objective
    and 1 for the action objective."""
    return settings.horizon if settings.objective == "sequence" else 1


@dataclass(frozen=True)
class Criterion:
    """One exploration criterion, as everything that serves it reads it.

    ``server``: the node whose ``compute_gains`` answers it (``empowerment`` or ``model``), or None
    when the explorer computes it itself, with no model. ``needs_samples``: whether its gains need
    hypothetical try-outs (oracle probes or predictive draws). ``gains(model, state, settings,
    sequences, samples, initial_source)``: its gain function, (C,) gains in nats of the (C, L)
    candidate ``sequences`` from (C, K n, L) ``samples``. ``builds_channels``: whether a request
    composes T-step channels, whose memory ``GainSettings.check_work`` bounds and whose cost grows
    as A**T per candidate. ``trajectory_length``: the steps of one hypothetical trajectory."""

    name: str
    server: str | None
    needs_samples: bool
    gains: GainFunction
    builds_channels: bool = False
    trajectory_length: Callable[[GainSettings], int] = candidate_length


#: Every criterion, once: a new one is an entry here plus its gain function (and its name in
#: the ``criterion`` setting's choices, which ``eg_ros.settings`` holds without importing the
#: core; a test checks that the two agree).
CRITERION_TABLE: dict[str, Criterion] = {
    entry.name: entry
    for entry in (
        Criterion("eg", "empowerment", True, empowerment_gains, builds_channels=True),
        Criterion("ig", "model", True, information_gain_gains),
        Criterion("pe", "model", True, prediction_error_gains),
        Criterion("novelty", "model", True, novelty_gains),
        Criterion("random", None, False, random_gains),
    )
}


def criterion_named(name: str) -> Criterion:
    """The table entry of ``name``; ValueError naming the criteria otherwise."""
    if name not in CRITERION_TABLE:
        raise ValueError(
            f"unknown criterion '{name}'; the criteria are {', '.join(CRITERION_TABLE)}"
        )
    return CRITERION_TABLE[name]


def served_by(server: str) -> tuple[str, ...]:
    """The names of the criteria that ``server``'s compute_gains answers."""
    return tuple(name for name, entry in CRITERION_TABLE.items() if entry.server == server)


def gain_servers() -> tuple[str, ...]:
    """The nodes whose compute_gains serve some criterion, in table order."""
    return tuple(dict.fromkeys(e.server for e in CRITERION_TABLE.values() if e.server))


def check_served(name: str, server: str) -> Criterion:
    """The entry of ``name`` where ``server``'s compute_gains answers it; ValueError naming who
    does otherwise."""
    entry = criterion_named(name)
    if entry.server != server:
        where = f"{entry.server}/compute_gains" if entry.server else "the explorer itself"
        raise ValueError(
            f"criterion '{name}' is not served by {server}/compute_gains, which serves "
            f"{', '.join(served_by(server))}; {name} is answered by {where}"
        )
    return entry


def choose(
    gains: np.ndarray, tie_break: Callable[[], np.random.Generator], tie_tolerance: float = 1e-8
) -> int:
    """Index of the largest gain; gains within ``tie_tolerance`` nats of the largest tie, broken by
    one draw from the generator ``tie_break()`` makes. It is made only when there is a tie:
    building a seeded generator costs more than the rest of the choice, and one made for this draw
    is used for nothing else."""
    best = gains.max()
    ties = np.flatnonzero(gains >= best - tie_tolerance)
    if len(ties) == 1:
        return int(ties[0])
    return int(ties[tie_break().integers(len(ties))])


class WarmStarts:
    """The last converged source of E^T(s) per (state, horizon): warm starts for the next request
    there. Only speed depends on it: under the ``gap`` rule every answer is certified whatever the
    start."""

    def __init__(self) -> None:
        self._sources: dict[tuple[int, int], np.ndarray] = {}

    def get(self, state: int, horizon: int) -> np.ndarray | None:
        return self._sources.get((state, horizon))

    def put(self, state: int, horizon: int, result: GainResult) -> None:
        if result.source is not None:
            self._sources[state, horizon] = result.source


def compile_kernels() -> None:
    """Compile (or load from numba's cache beside the sources) every numba kernel a gains request
    uses, so that no request pays for it: compiling takes tens of seconds, loading the cache well
    under one. Set-up runs this once after the build, and the empowerment node before it serves."""
    compile_ba_kernels()
    compile_sparse_kernels()
    decompose_gain(np.full((2, 2, 2), 0.5), np.full((2, 2), 0.5))
    compose_channels(
        np.full((5, 2, 2), 0.5),
        0,
        1,
        2,
        RowChanges(np.array([0]), np.array([0]), np.array([0]), np.array([[0.1, -0.1]])),
    )
