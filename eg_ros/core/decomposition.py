"""The decomposition of empowerment gain of eqs. (10)-(12) and Appendix C of the paper.

For a candidate update (model xi -> xi', capacity-achieving sources omega* -> omega'*), with q the
final-state marginal of a source over a channel and P_x the channel row of input (action sequence)
x:

    E' - E = [H(q') - H(q)]              novelty: reachable-state entropy, eq. (11)
           + sum_x omega'*(x) KL(P'_x || P_x)  learning progress weighted by the source, eq. (12)
           + residual                     E[(1 - alpha) log p], which Appendix C drops

with alpha = omega* p / (omega'* p'). (Appendix C's last lines print (alpha - 1); its line before
them gives 1 - alpha.) The residual is computed as what is left, so the three terms add up to the
gain exactly. Appendix C calls the approximation tight for small updates; the KL term is second
order in the update but the residual first order, so it is not (the tests measure both)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .blahut_arimoto import row_neg_entropy
from .lazy_jit import njit


@dataclass(frozen=True)
class GainDecomposition:
    """(C,) arrays in nats: the gain I(omega'_c, P'_c) - I(omega, P) and its three terms."""

    gain: np.ndarray
    novelty: np.ndarray
    progress: np.ndarray
    residual: np.ndarray


def _entropy(distributions: np.ndarray) -> np.ndarray:
    """(...,) entropy in nats over the last axis, 0 log 0 = 0."""
    logs = np.log(distributions, out=np.zeros_like(distributions), where=distributions > 0)
    return -(distributions * logs).sum(axis=-1)


def mutual_information(channels: np.ndarray, sources: np.ndarray) -> np.ndarray:
    """(C,) I(X; Y) in nats of each (X, Y) channel of a (C, X, Y) batch under its (C, X) source."""
    marginals = np.einsum("cx,cxy->cy", sources, channels)
    return _entropy(marginals) - np.einsum("cx,cx->c", sources, _entropy(channels))


@njit(cache=True)
def _output_entropy(source: np.ndarray, channel: np.ndarray) -> float:
    output = source @ channel
    total = 0.0
    for value in output:
        if value > 0.0:
            total -= value * np.log(value)
    return total


@njit(cache=True)
def _terms(
    updated: np.ndarray,
    baseline: np.ndarray,
    updated_source: np.ndarray,
    base_source: np.ndarray,
    updated_neg_entropy: np.ndarray,
    base_neg_entropy: np.ndarray,
) -> tuple[float, float, float]:
    """(gain, novelty, progress) in nats of one candidate's (X, Y) channel against the baseline's,
    from their sources (X,) and rows' sum P log P (X,). Compiled: one pass, and logs of the
    changed rows alone (a candidate changes only the rows of the sequences that pass its updated
    (s, a))."""
    marginal = _output_entropy(updated_source, updated)
    base_marginal = _output_entropy(base_source, baseline)
    progress = 0.0
    n_inputs, n_outputs = updated.shape
    for x in range(n_inputs):
        if updated_source[x] == 0.0:
            continue
        kl = 0.0
        for y in range(n_outputs):
            after = updated[x, y]
            # P' puts mass only where P does (an update adds counts inside the model's support,
            # where the prior already gives P mass), so the ratio is finite wherever P' > 0.
            if after > 0.0 and after != baseline[x, y]:
                kl += after * np.log(after / baseline[x, y])
        progress += updated_source[x] * kl
    information = marginal + updated_source @ updated_neg_entropy
    base_information = base_marginal + base_source @ base_neg_entropy
    return information - base_information, marginal - base_marginal, progress


@njit(cache=True)
def _terms_of(
    channels: np.ndarray, sources: np.ndarray, neg_entropy: np.ndarray, chosen: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(gain, novelty, progress), each (n,), of the ``chosen`` (n,) candidates by :func:`_terms`:
    one compiled loop, as a gains service decomposes every candidate of every request."""
    gain, novelty, progress = np.empty(len(chosen)), np.empty(len(chosen)), np.empty(len(chosen))
    for i in range(len(chosen)):
        c = chosen[i]
        gain[i], novelty[i], progress[i] = _terms(
            channels[c], channels[-1], sources[c], sources[-1], neg_entropy[c], neg_entropy[-1]
        )
    return gain, novelty, progress


def decompose_gain(
    channels: np.ndarray,
    sources: np.ndarray,
    candidates: np.ndarray | None = None,
    neg_entropy: np.ndarray | None = None,
) -> GainDecomposition:
    """Decompose the gains of ``candidates`` (default: all of 0..C-1) against the baseline, the
    last of (C+1, X, Y) ``channels`` with their (C+1, X) ``sources`` (the capacity-achieving
    sources Blahut-Arimoto found); the arrays returned follow the order of ``candidates``.
    ``neg_entropy`` (C+1, X), the rows' sum_y P log P, saves taking their logs again."""
    channels = np.ascontiguousarray(channels, dtype=np.float64)
    sources = np.ascontiguousarray(sources, dtype=np.float64)
    if neg_entropy is None:
        neg_entropy = row_neg_entropy(channels)
    chosen = np.arange(len(channels) - 1) if candidates is None else np.asarray(candidates)
    neg_entropy = np.ascontiguousarray(neg_entropy, dtype=np.float64)
    gain, novelty, progress = _terms_of(channels, sources, neg_entropy, chosen.astype(np.int64))
    return GainDecomposition(gain, novelty, progress, gain - novelty - progress)


@dataclass(frozen=True)
class Decomposer:
    """The channels and sources of one gains request, decomposed on demand: an explorer needs only
    its chosen candidate, a gains service every candidate. ``neg_entropy``: the rows' sum P log P
    where the request computed them."""

    channels: np.ndarray
    sources: np.ndarray
    neg_entropy: np.ndarray | None = None

    def __call__(self, candidates: np.ndarray | None = None) -> GainDecomposition:
        return decompose_gain(self.channels, self.sources, candidates, self.neg_entropy)
