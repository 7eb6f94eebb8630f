"""A deliberately simple reference of Blahut-Arimoto and Algorithm 1: loops, no caching.

It copies the whole model for every candidate, recomputes every mean from the counts, composes each
channel sequence by sequence and runs plain Blahut-Arimoto from the uniform source on every channel
of a decision, each stopped by its own rule (element by element, compiled: no Newton polish, no
certified triage, no warm start). It shares with the fast path only the
world and the random draws (probes, predictive samples, tie-break streams), so that both face the
same experience; everything computed from it is written again here. The fast path in
``eg_ros.core`` must make the same decisions."""

from __future__ import annotations

import time

import numpy as np
from numba import njit
from scipy.special import digamma, gammaln

from eg_ros.settings import default
from eg_ros.core.criteria import predictive_samples
from eg_ros.core.rng import Stream, generator
from eg_ros.core.world import GridWorld, action_sequences


def capacities(
    channels: np.ndarray, tolerance: float, max_iterations: int, stopping: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C,) capacity lower bounds, gaps and iterations of (C, X, Y) channels, nats, each from the
    uniform source and stopped by its own rule."""
    channels = np.ascontiguousarray(channels, dtype=np.float64)
    n_channels = len(channels)
    information, gap = np.zeros(n_channels), np.zeros(n_channels)
    iterations = np.zeros(n_channels, dtype=np.int64)
    for c in range(n_channels):
        information[c], gap[c], iterations[c] = _capacity(
            channels[c], float(tolerance), int(max_iterations), stopping == "gap"
        )
    return information, gap, iterations


@njit(cache=True)
def _capacity(
    channel: np.ndarray, tolerance: float, max_iterations: int, gap_rule: bool
) -> tuple[float, float, int]:
    """Plain Blahut-Arimoto on one (X, Y) channel, element by element: compiled, because the
    flat channels of a fresh model take the whole budget, and numpy's per-call cost on these
    small arrays made the long comparisons the suite's largest share."""
    n_inputs, n_outputs = channel.shape
    source = np.full(n_inputs, 1.0 / n_inputs)
    output = np.zeros(n_outputs)
    divergence = np.zeros(n_inputs)
    log_output = np.zeros(n_outputs)
    # KL(p(.|x) || q) = sum_y p log p - sum_y p log q: the first sum once per row.
    neg_entropy = np.zeros(n_inputs)
    for x in range(n_inputs):
        for y in range(n_outputs):
            if channel[x, y] > 0.0:
                neg_entropy[x] += channel[x, y] * np.log(channel[x, y])
    information, best_upper, previous = 0.0, np.inf, np.nan
    iteration = 0
    for iteration in range(1, max_iterations + 1):
        output[:] = 0.0
        for x in range(n_inputs):
            for y in range(n_outputs):
                output[y] += source[x] * channel[x, y]
        for y in range(n_outputs):
            log_output[y] = np.log(output[y]) if output[y] > 0.0 else 0.0
        for x in range(n_inputs):
            value = neg_entropy[x]
            for y in range(n_outputs):
                if channel[x, y] > 0.0:
                    # Infinite where no used input reaches y.
                    value -= channel[x, y] * log_output[y] if output[y] > 0.0 else -np.inf
            divergence[x] = value
        now = 0.0
        for x in range(n_inputs):
            if source[x] > 0:
                now += source[x] * divergence[x]
        top = divergence.max()
        best_upper = min(best_upper, top)
        information = now
        if gap_rule and best_upper - now <= tolerance:
            break
        if not gap_rule and abs(now - previous) < tolerance:  # False while previous is nan
            break
        previous = now
        largest = -np.inf
        for x in range(n_inputs):
            if source[x] > 0 and divergence[x] > largest:
                largest = divergence[x]
        total = 0.0
        for x in range(n_inputs):
            source[x] = source[x] * np.exp(divergence[x] - largest) if source[x] > 0 else 0.0
            total += source[x]
        source /= total
    return information, max(best_upper - information, 0.0), iteration


def capacity(
    channel: np.ndarray, tolerance: float, max_iterations: int, stopping: str
) -> tuple[float, float, int]:
    """(capacity lower bound, gap, iterations) of one (X, Y) channel, nats, from the uniform
    source."""
    information, gap, iterations = capacities(
        channel[None], tolerance, max_iterations, stopping
    )
    return float(information[0]), float(gap[0]), int(iterations[0])


def prior_of(world: GridWorld, alpha: float, support: str) -> np.ndarray:
    """(S, S) Dirichlet prior of every row: alpha on every state, or on s and the cells next to
    it."""
    n_states = world.n_states
    if support == "all":
        return np.full((n_states, n_states), alpha)
    prior = np.zeros((n_states, n_states))
    for s, (x, y) in enumerate(world.grid.cells):
        for t, (u, v) in enumerate(world.grid.cells):
            if abs(int(x) - int(u)) + abs(int(y) - int(v)) <= 1:
                prior[s, t] = alpha
    return prior


def mean_of(counts: np.ndarray, prior: np.ndarray) -> np.ndarray:
    return (counts + prior) / (counts.sum(axis=2, keepdims=True) + prior.sum(axis=1)[:, None])


def channel_of(counts: np.ndarray, prior: np.ndarray, state: int, horizon: int) -> np.ndarray:
    """(A**T, S) channel of the posterior mean of (A, S, S) counts, one sequence at a time."""
    n_states = counts.shape[1]
    mean = mean_of(counts, prior)
    rows = []
    for sequence in action_sequences(horizon, counts.shape[0]):
        distribution = np.zeros(n_states)
        distribution[state] = 1.0
        for action in sequence:
            distribution = distribution @ mean[action]
        rows.append(distribution)
    return np.array(rows)


def dirichlet_kl(posterior: np.ndarray, prior: np.ndarray) -> float:
    """KL(Dir(posterior) || Dir(prior)), written out term by term over the prior's support."""
    value = gammaln(posterior.sum()) - gammaln(prior.sum())
    for a, b in zip(posterior, prior):
        if b == 0:
            continue
        value += gammaln(b) - gammaln(a) + (a - b) * (digamma(a) - digamma(posterior.sum()))
    return float(value)


def gains(
    counts: np.ndarray,
    prior: np.ndarray,
    state: int,
    criterion: str,
    horizon: int,
    objective: str,
    samples: np.ndarray | None,
    tolerance: float,
    max_iterations: int,
    stopping: str,
) -> np.ndarray:
    """Gains of every candidate (actions, or action sequences of length T), nats."""
    n_actions, n_states, _ = counts.shape
    sequences = (
        action_sequences(horizon, n_actions)
        if objective == "sequence"
        else np.arange(n_actions)[:, None]
    )
    if criterion == "random":
        return np.zeros(len(sequences))
    mean = mean_of(counts, prior)
    arrivals = counts.sum(axis=(0, 1))
    result, channels = [], []
    for c, sequence in enumerate(sequences):
        updated = counts.copy()
        value = 0.0
        for trajectory in samples[c]:
            here = state
            for action, there in zip(sequence, trajectory):
                if criterion == "pe":
                    value += -np.log(mean[action, here, there]) / len(samples[c])
                elif criterion == "novelty":
                    value += -np.log((arrivals[there] + 1) / (arrivals.sum() + n_states)) / len(
                        samples[c]
                    )
                updated[action, here, there] += 1
                here = there
        if criterion == "ig":
            for a in range(n_actions):
                for s in range(n_states):
                    if not np.array_equal(updated[a, s], counts[a, s]):
                        value += dirichlet_kl(updated[a, s] + prior[s], counts[a, s] + prior[s])
        if criterion == "eg":
            channels.append(channel_of(updated, prior, state, horizon))
        result.append(value)
    if criterion == "eg":
        # Every candidate's channel and, last, the current model's: E^T(s) now.
        channels.append(channel_of(counts, prior, state, horizon))
        empowerment = capacities(np.array(channels), tolerance, max_iterations, stopping)[0]
        return empowerment[:-1] - empowerment[-1]
    return np.array(result)


def explore(
    world: GridWorld,
    criterion: str,
    steps: int,
    horizon: int = 1,
    objective: str = "action",
    samples: int = 10,
    gain_mode: str = "oracle",
    sequence_execution: str = "whole",
    alpha: float = 0.01,
    support: str = default("support"),
    tolerance: float = 1e-10,
    max_iterations: int = 10_000,
    stopping: str = "gap",
    tie_tolerance: float = 1e-8,
    seed: int = 0,
    update: str = default("update"),
    batches: int = 1,
) -> dict:
    """Algorithm 1 written plainly: returns the visits per state, the executed actions, the counts
    and the seconds each step took."""
    n_states, n_actions = world.n_states, world.n_actions
    counts = np.zeros((n_actions, n_states, n_states))
    prior = prior_of(world, alpha, support)
    visits = np.zeros(n_states, dtype=np.int64)
    actions: list[int] = []
    plan: list[int] = []
    step_seconds: list[float] = []
    sequences = (
        action_sequences(horizon, n_actions)
        if objective == "sequence"
        else np.arange(n_actions)[:, None]
    )
    for _ in range(steps):
        started = time.perf_counter()
        step, state = world.step_count, world.state
        if not plan:
            values = np.zeros(len(sequences))
            experience = None
            if criterion != "random":
                draws = samples * batches
                if gain_mode == "predictive":
                    from eg_ros.core.dirichlet import DirichletModel

                    model = DirichletModel.from_counts(counts, alpha, prior > 0)
                    # Every batch of a candidate draws its own thetas: the candidate repeated.
                    experience = predictive_samples(
                        model,
                        state,
                        np.repeat(sequences, batches, axis=0),
                        samples,
                        generator(seed, Stream.PREDICTIVE, step),
                    ).reshape(len(sequences), draws, -1)
                elif objective == "sequence":
                    experience = world.probe_sequences(horizon, draws)
                else:
                    experience = world.probe(draws)[:, :, None]
            for k in range(batches):
                batch = (
                    None if experience is None else experience[:, k * samples:(k + 1) * samples]
                )
                values = values + gains(
                    counts,
                    prior,
                    state,
                    criterion,
                    horizon,
                    objective,
                    batch,
                    tolerance,
                    max_iterations,
                    stopping,
                ) / batches
            best = max(values)
            ties = [c for c, v in enumerate(values) if v >= best - tie_tolerance]
            choice = ties[generator(seed, Stream.TIE_BREAK, step).integers(len(ties))]
            plan = [int(a) for a in sequences[choice]]
            if objective == "sequence" and sequence_execution == "first":
                plan = plan[:1]
        action = plan.pop(0)
        # A try-out reading: the model learns `samples` try-outs of the executed action from this
        # state, not its one step, whatever the criterion: the decision's probe of this step
        # ("try_outs"), or a fresh batch from the update stream ("fresh_try_outs").
        learns_try_outs = update in ("try_outs", "fresh_try_outs") and gain_mode == "oracle"
        try_outs = None
        if learns_try_outs:
            try_outs = (
                world.try_outs(action, samples)
                if update == "fresh_try_outs"
                else world.probe(samples)[action]
            )
        transition = world.step(action)
        if try_outs is None:
            counts[transition.action, transition.state, transition.next_state] += 1
        else:
            for next_state in try_outs:
                counts[transition.action, transition.state, next_state] += 1
        visits[transition.state] += 1
        actions.append(transition.action)
        if transition.reset_to >= 0:
            plan = []
        step_seconds.append(time.perf_counter() - started)
    return {"visits": visits, "actions": actions, "counts": counts, "step_seconds": step_seconds}
