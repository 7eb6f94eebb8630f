"""The near-best set of candidates whose value is the mean capacity of K channels each.

With K try-out batches per candidate (``GainSettings.batches``) a candidate's gain is the mean of
K capacities, so its certified interval is [mean of the lower bounds, mean of the upper bounds].
The rule is :func:`eg_ros.core.blahut_arimoto.certify_near_best`'s on those intervals: iterate the
open candidates' channels until each candidate is proven within ``tie_tolerance`` of the best,
proven below it, or its interval is at most ``tolerance`` wide. A candidate still open when its
channels have run ``max_iterations`` is *tied at the certified precision*: its interval overlaps
the best's, the bounds cannot tell them apart, and the seeded tie-break chooses among them. No
fallback reruns a channel from the uniform source."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blahut_arimoto import (
    EARLY_LOOK,
    POLISH_AFTER,
    POLISH_COST_ITERATIONS,
    POLISH_EVERY,
    BlahutArimotoBatch,
    CapacityResult,
    Companion,
    _iterations_to,
)


@dataclass(frozen=True)
class MeansChoice:
    """(C,) mean lower bounds and mean gaps of each candidate's K channels, the (C,) bool
    candidates tied with the best at the certified precision, whether every question was settled
    by the bounds, and the batch's per-channel result."""

    lower: np.ndarray
    gap: np.ndarray
    tied: np.ndarray
    certified: bool
    result: CapacityResult


def _slow(batch: BlahutArimotoBatch, channels: np.ndarray, tolerance: float) -> np.ndarray:
    """The ``channels`` due a Newton polish: on certify_near_best's schedule (after POLISH_AFTER,
    then every POLISH_EVERY iterations), or at an early look (EARLY_LOOK times a power of 2) where
    BA's own rate predicts more than POLISH_COST_ITERATIONS to ``tolerance``."""
    done = batch.iterations[channels]
    scheduled = (done >= POLISH_AFTER) & ((done - POLISH_AFTER) % POLISH_EVERY == 0)
    multiple = done // EARLY_LOOK
    early = (
        (done >= EARLY_LOOK)
        & (done < POLISH_AFTER)
        & (done % EARLY_LOOK == 0)
        & ((multiple & (multiple - 1)) == 0)
    )
    if early.any():
        gaps = batch.gap[channels]
        for i in np.flatnonzero(early):
            c = channels[i]
            early[i] = (
                _iterations_to(gaps[i], batch.previous_gap[c], tolerance)
                > POLISH_COST_ITERATIONS
            )
    return channels[scheduled | early]


def certify_near_best_means(
    batch: BlahutArimotoBatch,
    groups: np.ndarray,
    tie_tolerance: float,
    tolerance: float,
    max_iterations: int,
    companion: Companion | None = None,
) -> MeansChoice:
    """Iterate the (C, K) ``groups`` of channels of ``batch`` until the near-best set of their
    means is settled (see the module docstring); a ``companion`` channel rides along until its gap
    is at most its tolerance or it has run its iterations."""
    groups = np.asarray(groups, dtype=np.int64)
    n_groups = len(groups)
    certified = True
    while True:
        lower = batch.lower[groups].mean(axis=1)
        upper = batch.upper[groups].mean(axis=1)
        order = np.argsort(upper)
        top, runner_up = upper[order[-1]], upper[order[-2]] if n_groups > 1 else -np.inf
        others_best = np.where(np.arange(n_groups) == order[-1], runner_up, top)
        best_lower = lower.max()
        surely_in = lower >= others_best - tie_tolerance
        surely_out = upper < best_lower - tie_tolerance
        precise = upper - lower <= tolerance
        open_groups = ~(surely_in | surely_out | precise)
        members = groups[open_groups].ravel()
        members = members[
            (batch.upper[members] - batch.lower[members] > tolerance)
            & (batch.iterations[members] < max_iterations)
        ]
        if companion is not None and _companion_open(batch, companion):
            members = np.append(members, companion.channel)
        if not open_groups.any() and (companion is None or not _companion_open(batch, companion)):
            break
        if not len(members):
            certified = not open_groups.any()
            break
        slow = _slow(batch, members, tolerance)
        if len(slow):
            batch.polish(slow)
        batch.iterate(members)
    lower = batch.lower[groups].mean(axis=1)
    upper = batch.upper[groups].mean(axis=1)
    best = int(np.argmax(lower))
    # Tied at the certified precision: within tie_tolerance of the best's lower bound, or (where
    # the bounds ran out) an interval that still reaches the best's.
    tied = lower >= lower[best] - tie_tolerance
    if not certified:
        tied |= upper >= lower[best] - tie_tolerance
    return MeansChoice(lower, np.maximum(upper - lower, 0.0), tied, certified, batch.result())


def _companion_open(batch: BlahutArimotoBatch, companion: Companion) -> bool:
    c = companion.channel
    return not (
        batch.upper[c] - batch.lower[c] <= companion.tolerance
        or batch.iterations[c] >= companion.max_iterations
    )
