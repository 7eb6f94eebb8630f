"""The decomposition of empowerment gain of eqs. (10)-(12) and Appendix C of the paper.

For a candidate update (model xi -> xi', capacity-achieving sources omega* -> omega'*), with q the final-state
marginal of a source over a channel and P_x the channel row of input (action sequence) x:

    E' - E = [H(q') - H(q)]                                   novelty: reachable-state entropy, eq. (11)
           + sum_x omega'*(x) KL(P'_x || P_x)                  learning progress weighted by the source, eq. (12)
           + residual                                          E[(1 - alpha) log p], which Appendix C drops

with alpha = omega* p / (omega'* p'). (Appendix C's last lines print (alpha - 1); its line before them gives
1 - alpha.) The residual is computed as what is left, so the three terms add up to the gain exactly. Appendix
C calls the approximation tight for small updates; the KL term is second order in the update but the
residual first order, so it is not (the tests measure both).
"""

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


def decompose_gain(channels: np.ndarray, sources: np.ndarray) -> GainDecomposition:
    """Decompose the gains of candidates 0..C-1 against the baseline, the last of (C+1, X, Y) ``channels``
    with their (C+1, X) ``sources`` (the capacity-achieving sources Blahut-Arimoto found)."""
    channels = np.asarray(channels, dtype=float)
    sources = np.asarray(sources, dtype=float)
    baseline, base_source = channels[-1], sources[-1]
    updated, updated_sources = channels[:-1], sources[:-1]
    information = mutual_information(channels, sources)
    gain = information[:-1] - information[-1]
    base_marginal = base_source @ baseline
    marginals = np.einsum("cx,cxy->cy", updated_sources, updated)
    novelty = _entropy(marginals) - _entropy(base_marginal)
    # KL(P'_x || P_x) per candidate and input; P' puts mass only where P does (the update adds counts
    # inside the model's support, where the prior already gives P mass).
    present = updated > 0
    ratio = np.divide(updated, np.broadcast_to(baseline, updated.shape), out=np.ones_like(updated),
                      where=present)
    kl = (updated * np.log(ratio, out=np.zeros_like(updated), where=present)).sum(axis=-1)
    progress = np.einsum("cx,cx->c", updated_sources, kl)
    return GainDecomposition(gain, novelty, progress, gain - novelty - progress)
