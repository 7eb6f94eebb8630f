"""The compiled Newton polish: its building blocks against closed forms, and its answer against
plain BA."""

from pathlib import Path

import numpy as np
import pytest

from eg_ros.core.blahut_arimoto import BlahutArimotoBatch, blahut_arimoto
from eg_ros.core.newton_polish import (
    RANK_TOLERANCE,
    _curvature,
    _distinct_rows,
    _independent_by_qr,
    _kkt_step,
    _surely_independent,
    _without_dependent_rows,
    information,
    polish_source,
)


def neg_entropy(channel: np.ndarray) -> np.ndarray:
    logs = np.log(channel, out=np.zeros_like(channel), where=channel > 0)
    return (channel * logs).sum(axis=1)


@pytest.mark.parametrize("p", [0.0, 0.1, 0.3])
def test_information_of_the_binary_symmetric_channel_with_a_uniform_source(p):
    channel = np.array([[1 - p, p], [p, 1 - p]])
    value, divergence = information(channel, neg_entropy(channel), np.array([0.5, 0.5]))
    entropy = 0.0 if p == 0 else -p * np.log(p) - (1 - p) * np.log(1 - p)
    assert value == pytest.approx(np.log(2) - entropy, abs=1e-15)
    # Uniform is capacity-achieving here: every input's divergence equals the capacity.
    assert divergence == pytest.approx([np.log(2) - entropy] * 2, abs=1e-15)


def test_an_unused_input_reaching_an_output_nobody_uses_diverges():
    # I counts only the used inputs; the third input's KL(p(.|x) || q) is infinite (q = 0 where it
    # has mass), and so must be the upper bound max_x KL, or ln 2 would be "certified" for a
    # capacity of ln 3.
    channel = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    value, divergence = information(channel, neg_entropy(channel), np.array([0.5, 0.5, 0.0]))
    assert value == pytest.approx(np.log(2), abs=1e-15)
    assert divergence[:2] == pytest.approx([np.log(2)] * 2, abs=1e-15)
    assert divergence[2] == np.inf


def test_a_source_with_zeros_still_gives_a_valid_upper_bound_and_converges():
    channel = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    start = np.array([[0.5, 0.5, 0.0], [0.5, 0.25, 0.25]])
    result = blahut_arimoto(np.stack([channel, channel]), 1e-12, 1000, start)
    # From the first source BA cannot revive the third input: its I stays ln 2, but it is not
    # certified.
    assert result.capacity[0] == pytest.approx(np.log(2), abs=1e-15)
    assert result.gap[0] == np.inf and result.iterations[0] == 1000
    assert result.capacity[1] == pytest.approx(np.log(3), abs=1e-12) and result.gap[1] <= 1e-12


def test_distinct_rows_groups_exactly_equal_rows_in_order_of_first_appearance():
    # Row 3 differs from row 0 in the last bit only: equal rows share a group, nearly equal ones do
    # not.
    rows = np.array([[0.5, 0.5], [1.0, 0.0], [0.5, 0.5], [0.5, 0.5 + 2.0**-53], [1.0, 0.0]])
    first, group = _distinct_rows(rows)
    assert first.tolist() == [0, 1, 3]
    assert group.tolist() == [0, 1, 0, 2, 1]


def test_dependent_rows_are_dropped_keeping_the_output_and_information():
    rng = np.random.default_rng(3)
    base = rng.dirichlet(np.ones(6), size=3)
    channel = np.vstack([base, rng.dirichlet(np.ones(3), size=4) @ base])  # 7 inputs of rank 3
    source = rng.dirichlet(np.ones(7))
    active, kept = _without_dependent_rows(channel, neg_entropy(channel), np.arange(7), source)
    assert len(active) == 3  # 3 rows on the simplex of 6 outputs: independent
    moved = np.zeros(7)
    moved[active] = kept
    assert moved @ channel == pytest.approx(source @ channel, abs=1e-12)
    before, _ = information(channel, neg_entropy(channel), source)
    after, _ = information(channel, neg_entropy(channel), moved)
    assert after >= before - 1e-15


@pytest.mark.parametrize("proof", [_surely_independent, _independent_by_qr])
def test_independence_is_proven_only_where_the_svd_finds_full_rank(proof):
    rng = np.random.default_rng(8)
    proven = 0
    for trial in range(300):
        matrix = rng.random((30, 12))
        if trial % 3 == 1:  # exactly dependent: a column mixing two others
            matrix[:, 4] = 0.3 * matrix[:, 1] + 0.7 * matrix[:, 2]
        if trial % 3 == 2:  # nearly dependent, at every scale down to 1e-14
            matrix[:, 4] = matrix[:, 1] + 10.0 ** -rng.uniform(1, 14) * rng.random(30)
        singular = np.linalg.svd(matrix, compute_uv=False)
        if proof(matrix):
            proven += 1
            assert singular[-1] > RANK_TOLERANCE * singular[0]
        if trial % 3 == 1:
            assert not proof(matrix)
    assert proven >= 100  # the well-conditioned third at least


def test_the_qr_proof_reaches_near_dependent_columns_the_gram_proof_cannot():
    # The Gram matrix squares the condition number, so its proof stops near a singular-value
    # ratio of 1e-5; Householder's works on the matrix itself, down to about 1e-9. The SVD is
    # left only for the columns neither proves.
    rng = np.random.default_rng(5)
    for ratio, by_qr in ((1e-3, True), (1e-7, True), (1e-13, False)):
        matrix = rng.random((22, 16))
        matrix[:, 4] = matrix[:, 1] + ratio * rng.random(22)
        singular = np.linalg.svd(matrix, compute_uv=False)
        assert singular[-1] / singular[0] < 10 * ratio
        assert _independent_by_qr(matrix) is by_qr
        assert _surely_independent(matrix) is (ratio > 1e-4)


def test_newton_s_step_solves_the_kkt_system_of_the_simplex():
    # By Cholesky, (M + d I) s = divergence - lambda with sum s = 0: the bordered system the
    # polish would otherwise hand to LAPACK.
    rng = np.random.default_rng(6)
    rows = rng.dirichlet(np.full(9, 0.5), size=6)
    source = rng.dirichlet(np.ones(6))
    curvature, scale = _curvature(rows, source)
    output = source @ rows
    np.testing.assert_allclose(curvature, (rows / output) @ rows.T, rtol=1e-13)
    assert scale == curvature.diagonal().max()
    divergence = rng.random(6)
    for damping in (0.0, 1e-3):
        step, solved = _kkt_step(curvature, divergence, damping)
        system = np.zeros((7, 7))
        system[:6, :6] = -curvature - damping * np.eye(6)
        system[:6, 6], system[6, :6] = -1.0, 1.0
        expected = np.linalg.solve(system, np.append(-divergence, 0.0))[:6]
        assert solved
        np.testing.assert_allclose(step, expected, rtol=1e-9, atol=1e-12)
        assert abs(step.sum()) < 1e-12
    # A singular M (two equal inputs) is reported, so that the polish damps it; damping solves it.
    singular = np.ones((2, 2))
    assert not _kkt_step(singular, np.array([0.3, 0.1]), 0.0)[1]
    assert _kkt_step(singular, np.array([0.3, 0.1]), 1e-6)[1]


def test_dependent_rows_found_with_or_without_the_svd_are_the_same():
    # Well-conditioned rows skip the SVD; the result must be what the SVD path gives: every row
    # kept, the source only normalised.
    rng = np.random.default_rng(4)
    channel = rng.dirichlet(np.ones(8), size=5)
    source = rng.dirichlet(np.ones(5)) * 3.0
    active, kept = _without_dependent_rows(channel, neg_entropy(channel), np.arange(5), source)
    assert active.tolist() == [0, 1, 2, 3, 4]
    assert kept == pytest.approx(source / source.sum(), abs=1e-15)


def test_polish_accepts_any_array_layout_and_certifies_like_long_ba():
    rng = np.random.default_rng(11)
    channel = rng.dirichlet(np.full(9, 0.4), size=20)
    source = blahut_arimoto(channel[None], 1e-3, 50).source[0]
    contiguous = polish_source(channel, neg_entropy(channel), source)
    strided = polish_source(
        np.asfortranarray(channel), neg_entropy(channel)[::-1][::-1], source.astype(np.float32)
    )
    long_run = blahut_arimoto(channel[None], 1e-12, 100_000)
    for polished in (contiguous, strided):
        value, divergence = information(channel, neg_entropy(channel), polished)
        assert divergence.max() - value <= 1e-12
        assert (
            long_run.capacity[0] - 1e-12 <= value <= long_run.capacity[0] + long_run.gap[0] + 1e-12
        )


@pytest.mark.parametrize(
    "case, iterations", [("a", 30), ("b", 30), ("c", 4), ("d", 0), ("e", 0)]
)
def test_polish_certifies_channels_whose_source_ba_could_not_repair(case, iterations):
    # Candidates' channels of EG runs, with the sources their requests started from. Newton's
    # step, long along an almost flat direction, would empty an input whose divergence exceeds the
    # capacity: (a) the one that has just joined (open room, T = 3, seed 3, step 230), (b) one
    # that blocks the step after a sliver of its length (the same run, step 579). (c) A stale warm
    # start (100 x 100, T = 3, step 1419) needs 18 inputs to join, more than 8 rounds allow. (d) A
    # source with zeros (open room, T = 2, seed 1, step 122) whose Newton system is singular until
    # damped. (e) At T = 5 two inputs took turns (100 x 100, seed 3, step 2707; the 38 inputs the
    # polish visits): each joined with a fixed share, and Newton's first step emptied the other,
    # for all 32 rounds; a join now bisects its share to where I still rises. BA cannot revive a
    # mass of 0, so from an unfinished polish the gap stayed above 1e-3 for 10,000 iterations.
    data = np.load(Path(__file__).parent / "data" / "polish_joins.npz")
    channel, start = data[f"channel_{case}"], data[f"start_{case}"]
    batch = BlahutArimotoBatch(channel[None], start[None])
    for _ in range(iterations):
        batch.iterate(np.array([0]))
    assert batch.gap[0] > 1e-3
    batch.polish(np.array([0]))
    # Both bounds hold for any source, so a gap this small certifies the capacity.
    assert batch.gap[0] <= 1e-12


def test_a_source_spread_over_more_inputs_than_outputs_starts_from_the_heaviest():
    # 400 distinct inputs above the mass threshold, 6 outputs: at most 7 can be affinely
    # independent, so the polish starts from the 7 heaviest, lets the others join, and still
    # reaches the capacity that long BA finds.
    rng = np.random.default_rng(12)
    channel = rng.dirichlet(np.full(6, 0.7), size=400)
    source = np.full(400, 1 / 400) + rng.uniform(0, 1e-4, 400)
    polished = polish_source(channel, neg_entropy(channel), source / source.sum())
    value, divergence = information(channel, neg_entropy(channel), polished)
    long_run = blahut_arimoto(channel[None], 1e-11, 200_000)
    assert divergence.max() - value <= 1e-12
    assert (polished > 0).sum() <= 7
    assert abs(value - long_run.capacity[0]) <= long_run.gap[0] + 1e-12
