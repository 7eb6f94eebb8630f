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
    channels = np.asarray(channels, dtype=float)
    sources = np.asarray(sources, dtype=float)
    if candidates is not None:
        keep = np.append(np.asarray(candidates, dtype=np.int64), len(channels) - 1)
        channels, sources = channels[keep], sources[keep]
        if neg_entropy is not None:
            neg_entropy = neg_entropy[keep]
    baseline, base_source = channels[-1], sources[-1]
    updated, updated_sources = channels[:-1], sources[:-1]
    base_marginal = _entropy(base_source @ baseline)
    marginals = _entropy(np.einsum("cx,cxy->cy", updated_sources, updated))
    # A candidate changes only the rows of the sequences that pass its updated (s, a); every other
    # row's entropy is the baseline's and its KL is 0, so logs are taken of the changed rows alone.
    candidate, sequence = np.nonzero((updated != baseline).any(axis=2))
    rows, before = updated[candidate, sequence], baseline[sequence]
    if neg_entropy is None:
        base_rows = _entropy(baseline)  # (X,)
        row_entropy = np.broadcast_to(base_rows, updated.shape[:2]).copy()
        row_entropy[candidate, sequence] = _entropy(rows)
    else:
        base_rows, row_entropy = -neg_entropy[-1], -neg_entropy[:-1]
    # P' puts mass only where P does (an update adds counts inside the model's support, where the
    # prior already gives P mass), so the ratio is finite wherever P' > 0.
    present = rows > 0
    ratio = np.divide(rows, before, out=np.ones_like(rows), where=present)
    kl = np.zeros(updated.shape[:2])
    kl[candidate, sequence] = (rows * np.log(ratio, out=np.zeros_like(rows), where=present)).sum(
        axis=-1
    )
    information = marginals - np.einsum("cx,cx->c", updated_sources, row_entropy)
    gain = information - (base_marginal - base_source @ base_rows)
    novelty = marginals - base_marginal
    progress = np.einsum("cx,cx->c", updated_sources, kl)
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
