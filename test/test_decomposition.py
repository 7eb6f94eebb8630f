"""The EG decomposition of eqs. (10)-(12): each term against its definition, and how good Appendix
C's approximation is for small updates."""

import numpy as np
import pytest

from eg_ros.core.blahut_arimoto import blahut_arimoto
from eg_ros.core.criteria import GainSettings, compute_gains
from eg_ros.core.blahut_arimoto import neg_entropy_beside_last, row_neg_entropy
from eg_ros.core.decomposition import decompose_gain, mutual_information
from eg_ros.core.dirichlet import DirichletModel


def entropy(p):
    p = p[p > 0]
    return float(-(p * np.log(p)).sum())


def direct_terms(updated, baseline, source_updated, source):
    """The terms written out with loops: novelty, progress and the exact gain."""
    q_new = sum(source_updated[x] * updated[x] for x in range(len(updated)))
    q_old = sum(source[x] * baseline[x] for x in range(len(baseline)))
    novelty = entropy(q_new) - entropy(q_old)
    progress = 0.0
    for x in range(len(updated)):
        for y in range(updated.shape[1]):
            if updated[x, y] > 0:
                progress += (
                    source_updated[x] * updated[x, y] * np.log(updated[x, y] / baseline[x, y])
                )
    info_new = entropy(q_new) - sum(
        source_updated[x] * entropy(updated[x]) for x in range(len(updated))
    )
    info_old = entropy(q_old) - sum(source[x] * entropy(baseline[x]) for x in range(len(baseline)))
    return novelty, progress, info_new - info_old


def test_terms_equal_their_definitions_and_add_up_to_the_gain():
    rng = np.random.default_rng(4)
    baseline = rng.dirichlet(np.ones(5), size=4)
    candidates = [rng.dirichlet(np.ones(5), size=4) for _ in range(3)]
    candidates[1][2] = [0.0, 0.0, 1.0, 0.0, 0.0]  # a deterministic row: 0 log 0 terms
    channels = np.stack([*candidates, baseline])
    sources = rng.dirichlet(np.ones(4), size=4)
    parts = decompose_gain(channels, sources)
    for c in range(3):
        novelty, progress, gain = direct_terms(channels[c], baseline, sources[c], sources[-1])
        assert parts.novelty[c] == pytest.approx(novelty, abs=1e-12)
        assert parts.progress[c] == pytest.approx(progress, abs=1e-12)
        assert parts.gain[c] == pytest.approx(gain, abs=1e-12)
    np.testing.assert_allclose(
        parts.novelty + parts.progress + parts.residual, parts.gain, atol=1e-14
    )


def test_mutual_information_of_noiseless_and_useless_channels():
    identity = np.eye(4)[None]
    useless = np.full((1, 4, 4), 0.25)
    uniform = np.full((1, 4), 0.25)
    assert mutual_information(identity, uniform)[0] == pytest.approx(np.log(4))
    assert mutual_information(useless, uniform)[0] == pytest.approx(0.0, abs=1e-15)


def test_learning_a_deterministic_move_from_the_uniform_prior_is_all_novelty_minus_residual():
    """One action at T = 1: unknown rows are uniform; learning that action maps to its own state
    makes the final-state entropy H(S') unchanged (BA still reaches all states) but the channel
    better."""
    model = DirichletModel(3, 2, alpha=0.01)
    samples = np.array([[[1]] * 10, [[2]] * 10])  # action 0 -> state 1, action 1 -> state 2
    result = compute_gains(model, 0, GainSettings("eg", 1), samples)
    parts = result.decomposition()
    np.testing.assert_allclose(parts.gain, result.gains, atol=1e-9)
    chosen = result.decomposition([1])  # one candidate, as the explorer asks
    assert chosen.novelty[0] == pytest.approx(parts.novelty[1]) and chosen.progress[
        0
    ] == pytest.approx(parts.progress[1])
    assert (parts.progress > 0).all()  # the model moved: KL > 0 where the source acts
    assert (parts.gain > 0).all()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_appendix_c_small_updates_kl_is_second_order_but_the_dropped_term_is_first_order(seed):
    """Appendix C calls eqs. (11) + (12) tight for small updates. Measured on random channels: the
    dropped term (alpha - 1) log p shrinks with the update (first order), the KL term faster
    (second order), so the dropped term does not become small against the gain."""
    rng = np.random.default_rng(seed)
    channel = rng.dirichlet(np.ones(6), size=4)
    direction = rng.dirichlet(np.ones(6), size=4) - channel
    rows = []
    for epsilon in (1e-3, 1e-4, 1e-5):
        channels = np.stack([channel + epsilon * direction, channel])
        capacity = blahut_arimoto(channels, 1e-15, 500_000)
        parts = decompose_gain(channels, capacity.source)
        np.testing.assert_allclose(
            parts.gain, capacity.capacity[0] - capacity.capacity[1], atol=1e-9
        )
        rows.append((abs(parts.gain[0]), abs(parts.progress[0]), abs(parts.residual[0])))
    rows = np.array(rows)
    # Each tenfold smaller update: the residual about tenfold smaller, the KL term about a
    # hundredfold.
    residual_ratio = rows[:-1, 2] / rows[1:, 2]
    progress_ratio = rows[:-1, 1] / rows[1:, 1]
    assert ((residual_ratio > 5) & (residual_ratio < 20)).all()
    assert ((progress_ratio > 40) & (progress_ratio < 250)).all()
    assert rows[-1, 2] / rows[-1, 0] > 0.05  # still a sizeable share of the gain


def test_the_request_s_row_entropies_give_the_same_terms():
    # The gains request hands the decomposition the rows' sum P log P it computed for BA.
    rng = np.random.default_rng(3)
    baseline = rng.dirichlet(np.full(5, 0.5), size=8)
    channels = np.stack([baseline, baseline.copy(), baseline.copy()])
    channels[0, 2] = rng.dirichlet(np.full(5, 0.5))
    channels[1, 5] = np.eye(5)[1]  # a row with zeros
    sources = rng.dirichlet(np.ones(8), size=3)
    neg_entropy = neg_entropy_beside_last(channels)
    np.testing.assert_array_equal(neg_entropy, row_neg_entropy(channels))
    plain = decompose_gain(channels, sources, [1])
    given = decompose_gain(channels, sources, [1], neg_entropy)
    for name in ("gain", "novelty", "progress", "residual"):
        np.testing.assert_allclose(getattr(given, name), getattr(plain, name), atol=1e-14)
