"""Blahut-Arimoto against channels whose capacity is known in closed form, and against a generic
optimiser."""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

import reference_impl
from eg_ros.core.blahut_arimoto import (
    POLISH_AFTER,
    BlahutArimotoBatch,
    blahut_arimoto,
    certify_near_best,
    neg_entropy_beside_last,
    row_neg_entropy,
    to_units,
)
from eg_ros.core.channel import compose_channels
from eg_ros.core import criteria
from eg_ros.core.criteria import (
    CHANNEL_WORK_BUDGET,
    GainSettings,
    compute_gains,
    iteration_budget,
)
from eg_ros.core.dirichlet import DirichletModel
from eg_ros.core.explorer import Explorer, ExplorerConfig
from eg_ros.core.world import GridWorld


def binary_entropy(p: float) -> float:
    return -p * np.log(p) - (1 - p) * np.log(1 - p)


@pytest.mark.parametrize("p", [0.01, 0.1, 0.25, 0.4])
def test_binary_symmetric_channel_capacity_is_ln2_minus_entropy(p):
    channel = np.array([[[1 - p, p], [p, 1 - p]]])
    result = blahut_arimoto(channel)
    assert result.capacity[0] == pytest.approx(np.log(2) - binary_entropy(p), abs=1e-10)
    assert result.gap[0] <= 1e-10


@pytest.mark.parametrize("p", [0.1, 0.5, 0.9])
def test_z_channel_capacity_matches_closed_form(p):
    # Input 0 always arrives; input 1 flips to 0 with probability p.
    channel = np.array([[[1.0, 0.0], [p, 1 - p]]])
    closed_form = np.log(1 + (1 - p) * p ** (p / (1 - p)))
    result = blahut_arimoto(channel, tolerance=1e-12)
    assert result.capacity[0] == pytest.approx(closed_form, abs=1e-11)


def test_noiseless_channel_capacity_is_ln_of_distinct_outputs():
    # Five inputs onto three distinct outputs: capacity ln 3, reached in the first iterations.
    channel = np.zeros((1, 5, 3))
    for x, y in enumerate([0, 1, 1, 2, 2]):
        channel[0, x, y] = 1.0
    assert blahut_arimoto(channel).capacity[0] == pytest.approx(np.log(3), abs=1e-12)


def test_random_channels_match_a_generic_optimiser_and_the_reference():
    rng = np.random.default_rng(7)
    channels = rng.dirichlet(np.full(6, 0.3), size=(4, 5))  # 4 channels, 5 inputs, 6 outputs

    def negative_information(logits, channel):
        source = np.exp(logits - logits.max())
        source /= source.sum()
        output = source @ channel
        return -np.sum(source[:, None] * channel * np.log(channel / output))

    result = blahut_arimoto(channels, tolerance=1e-11)
    for c, channel in enumerate(channels):
        best = min(
            (
                minimize(
                    negative_information,
                    rng.normal(size=5),
                    args=(channel,),
                    method="Nelder-Mead",
                    options={"xatol": 1e-10, "fatol": 1e-13, "maxiter": 20000},
                )
                for _ in range(3)
            ),
            key=lambda r: r.fun,
        )
        assert result.capacity[c] == pytest.approx(-best.fun, abs=1e-7)
        reference, gap, _ = reference_impl.capacity(channel, 1e-11, 100000, "gap")
        assert result.capacity[c] == pytest.approx(reference, abs=1e-10)
        assert 0 <= result.gap[c] <= 1e-11


def test_gap_certifies_the_capacity_from_any_start():
    rng = np.random.default_rng(3)
    channels = rng.dirichlet(np.full(8, 0.2), size=(3, 12))
    exact = blahut_arimoto(channels, tolerance=1e-13, max_iterations=200000).capacity
    for _ in range(5):
        start = rng.dirichlet(np.ones(12), size=3)
        coarse = blahut_arimoto(channels, tolerance=1e-4, initial_source=start)
        assert np.all(coarse.capacity <= exact + 1e-12)
        assert np.all(coarse.capacity + coarse.gap >= exact - 1e-12)
        assert np.all(coarse.gap <= 1e-4)


def test_paper_rule_stops_on_small_change_and_reports_its_gap():
    rng = np.random.default_rng(5)
    channels = rng.dirichlet(np.full(10, 0.5), size=(2, 30))
    paper = blahut_arimoto(channels, tolerance=1e-6, max_iterations=1000, stopping="change")
    exact = blahut_arimoto(channels, tolerance=1e-13, max_iterations=200000).capacity
    assert np.all(paper.iterations < 1000)
    assert np.all(paper.capacity <= exact + 1e-12)
    assert np.all(paper.capacity + paper.gap >= exact - 1e-12)
    for c in range(2):
        reference, _, iterations = reference_impl.capacity(channels[c], 1e-6, 1000, "change")
        assert paper.iterations[c] == iterations
        assert paper.capacity[c] == pytest.approx(reference, abs=1e-12)


def test_max_iterations_bounds_the_work():
    rng = np.random.default_rng(1)
    channels = rng.dirichlet(np.full(10, 0.5), size=(2, 30))
    result = blahut_arimoto(channels, tolerance=1e-15, max_iterations=3)
    assert list(result.iterations) == [3, 3]
    assert np.all(result.gap > 1e-15)


def test_certified_near_best_set_equals_the_exact_one():
    rng = np.random.default_rng(11)
    base = rng.dirichlet(np.full(6, 0.4), size=9)
    # Candidates: two identical channels (an exact tie), one clearly worse, one slightly different.
    worse = base.copy()
    worse[:, :] = 0.7 * base + 0.3 / 6
    nudged = base.copy()
    nudged[0] = 0.999 * base[0] + 0.001 * base[1]
    channels = np.stack([base, base, worse, nudged])
    exact = blahut_arimoto(channels, tolerance=1e-13, max_iterations=500000).capacity
    expected = exact >= exact.max() - 1e-8
    choice = certify_near_best(BlahutArimotoBatch(channels), np.arange(4), 1e-8, 1e-12, 500000)
    assert choice.certified
    assert list(choice.tied) == list(expected)


def test_tied_candidates_on_a_slow_channel_are_polished_early():
    # Two perfect symbols and an input near the middle: plain BA needs about 140 iterations to a
    # gap of 1e-10. Two identical candidates can only be settled by that precision; BA's stalling
    # rate is seen after a few iterations and the polish comes then, not after POLISH_AFTER.
    channel = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.45, 0.45, 0.1]])
    plain = blahut_arimoto(channel[None], tolerance=1e-10, max_iterations=10_000)
    assert plain.iterations[0] > POLISH_AFTER
    batch = BlahutArimotoBatch(np.stack([channel, channel]))
    choice = certify_near_best(batch, np.arange(2), 1e-8, 1e-10, 10_000)
    assert choice.certified and list(choice.tied) == [True, True]
    assert batch.iterations.max() < POLISH_AFTER
    assert np.all(batch.gap <= 1e-10)
    assert batch.lower == pytest.approx(plain.capacity[0], abs=1e-10)


def test_units_convert_nats_to_bits():
    assert to_units(np.log(2), "bits") == pytest.approx(1.0)
    assert to_units(1.5, "nats") == 1.5
    with pytest.raises(ValueError, match="unknown units 'furlongs'"):
        to_units(1.0, "furlongs")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"tolerance": 0}, "tolerance = 0"),
        ({"tolerance": float("nan")}, "tolerance = nan"),
        ({"max_iterations": 0}, "max_iterations = 0"),
        ({"stopping": "sometime"}, "unknown stopping 'sometime'"),
    ],
)
def test_bad_settings_are_refused_with_the_reason(kwargs, message):
    with pytest.raises(ValueError, match=message):
        blahut_arimoto(np.eye(2)[None], **kwargs)


def test_newton_polish_certifies_a_degenerate_channel_that_ba_converges_on_slowly():
    # Two noiseless symbols (capacity ln 2), a duplicate of the first, and inputs that are mixtures
    # of the two: identical rows, affinely dependent rows and inactive inputs whose divergence is
    # close to the capacity.
    rows = [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]] + [[w, 1 - w] for w in (0.5, 0.02, 0.98)]
    channel = np.array(rows)[None]
    batch = BlahutArimotoBatch(channel)
    for _ in range(60):
        batch.iterate(np.array([0]))
    assert batch.gap[0] > 1e-5  # plain BA is far from certified here
    batch.polish(np.array([0]))
    assert batch.gap[0] <= 1e-13
    assert batch.lower[0] == pytest.approx(np.log(2), abs=1e-13)


def test_newton_polish_agrees_with_long_ba_on_random_low_rank_channels():
    rng = np.random.default_rng(5)
    for _ in range(5):
        base = rng.dirichlet(np.full(12, 0.3), size=4)
        mixing = rng.dirichlet(np.full(4, 0.2), size=40)  # 40 inputs, rank 4: massively dependent
        channel = (mixing @ base)[None]
        long_run = blahut_arimoto(channel, 1e-12, 200_000)
        batch = BlahutArimotoBatch(channel)
        for _ in range(60):
            batch.iterate(np.array([0]))
        batch.polish(np.array([0]))
        assert batch.gap[0] <= 1e-12
        # The polished value lies inside the bracket that 200,000 BA iterations reach, and is far
        # tighter.
        assert (
            long_run.capacity[0] - 1e-12
            <= batch.lower[0]
            <= long_run.capacity[0] + long_run.gap[0] + 1e-12
        )


def test_polish_keeps_a_joining_input_that_newton_alone_throws_out():
    # A learnt model of the open room after 30,600 steps of EG at T = 3 (seed 0), saved as sparse
    # counts: at state 38 the capacity-achieving source has 23 inputs, one of them with mass ~3e-5
    # whose row is nearly a mixture of the others. Undamped Newton zeroed that input whenever it
    # joined, so the polish returned BA's source unchanged, certification ran out of iterations and
    # the step took over a second.
    data = np.load(Path(__file__).parent / "data" / "late_run_stall.npz")
    counts = np.zeros(int(np.prod(data["shape"])))
    counts[data["indices"]] = data["counts"]
    model = DirichletModel.from_counts(counts.reshape(data["shape"]), float(data["alpha"]))
    state, horizon = int(data["state"]), int(data["horizon"])
    channel = compose_channels(model.mean(), state, horizon, 1)
    batch = BlahutArimotoBatch(channel, data["warm_start"][None])
    for _ in range(30):
        batch.iterate(np.array([0]))
    assert batch.gap[0] > 1e-3  # BA from the stale warm start is far off
    batch.polish(np.array([0]))
    assert batch.gap[0] <= 1e-12
    long_run = blahut_arimoto(channel, 1e-12, 40_000)
    assert (
        long_run.capacity[0] - 1e-12
        <= batch.lower[0]
        <= long_run.capacity[0] + long_run.gap[0] + 1e-12
    )
    settings = GainSettings(criterion="eg", horizon=horizon)
    result = compute_gains(model, state, settings, data["samples"], data["warm_start"])
    assert result.certified and result.candidate_gaps.max() <= settings.tolerance


def z_channel(p: float) -> np.ndarray:
    return np.array([[1.0, 0.0], [p, 1 - p]])


def test_candidates_the_bounds_cannot_separate_within_the_budget_are_tied():
    # Capacities 1e-6 apart on Z channels (whose optimal source is not the uniform start), a
    # clearly worse binary symmetric channel, and one iteration: the first two intervals overlap.
    channels = np.array([z_channel(0.3), z_channel(0.3 + 1e-6), [[0.51, 0.49], [0.49, 0.51]]])
    choice = certify_near_best(BlahutArimotoBatch(channels), np.arange(3), 1e-8, 1e-10, 1)
    assert not choice.certified
    assert choice.tied.tolist() == [True, True, False]
    # With the budget to settle them, the better one alone is near-best.
    choice = certify_near_best(BlahutArimotoBatch(channels), np.arange(3), 1e-8, 1e-10, 10_000)
    assert choice.certified and choice.tied.tolist() == [True, False, False]


def unsettled_request():
    """(model, state, samples) of a learnt model's request at T = 2 that one iteration cannot
    settle (action_noise_medium, seed 4, after 60 steps)."""
    explorer = Explorer(
        GridWorld.from_preset("action_noise_medium", seed=4),
        ExplorerConfig(criterion="eg", horizon=2, seed=4),
    )
    explorer.run(60)
    return explorer.model, explorer.world.state, explorer.world.probe(10)[:, :, None]


def test_unsettled_gains_give_the_tied_candidates_the_best_gain():
    # A learnt model where one iteration cannot settle the near-best set: the candidates the
    # bounds cannot tell apart get the best gain, so that the seeded tie-break chooses among them,
    # and every other gain is left as it is. No plain-BA fallback runs (iterations stay at 1).
    model, state, samples = unsettled_request()
    settled = compute_gains(model, state, GainSettings("eg", 2), samples)
    unsettled = compute_gains(model, state, GainSettings("eg", 2, max_iterations=1), samples)
    assert settled.certified and not unsettled.certified
    assert unsettled.iterations == 1
    best = unsettled.gains.max()
    tied = unsettled.gains == best
    upper = unsettled.gains + unsettled.candidate_gaps
    assert tied.sum() >= 2
    assert np.all(upper[~tied] < best - 1e-8)
    # The true best candidate is among the tied.
    assert tied[np.argmax(settled.gains)]


def test_the_work_budget_binds_only_on_channels_beyond_t_4():
    """The certified rule's effort is bounded in work (iterations x inputs x outputs): at T <= 4
    on open ground (5**T sequences over the 2T(T+1)+1 cells within T steps) the iteration
    setting binds; at T = 5 the work does."""
    for horizon in (1, 2, 3, 4):
        cells = 2 * horizon * (horizon + 1) + 1
        assert iteration_budget(10_000, (6, 5**horizon, cells)) == 10_000
    at_five = iteration_budget(10_000, (6, 5**5, 61))
    assert at_five == int(CHANNEL_WORK_BUDGET // (5**5 * 61)) < 10_000
    assert iteration_budget(3, (6, 5**5, 61)) == 3  # a smaller setting still binds
    assert iteration_budget(10_000, (1, 10**6, 10**6)) == 1  # never none at all


def test_a_request_stops_at_the_work_budget_and_ties_what_it_cannot_separate(monkeypatch):
    # The same unsettled request as above, with the budget (not max_iterations) cut to one
    # iteration of its channels.
    model, state, samples = unsettled_request()
    by_iterations = compute_gains(model, state, GainSettings("eg", 2, max_iterations=1), samples)
    cells = model.local_states(state, 2)
    monkeypatch.setattr(criteria, "CHANNEL_WORK_BUDGET", 25 * len(cells))
    by_work = compute_gains(model, state, GainSettings("eg", 2), samples)
    assert not by_work.certified and by_work.iterations == 1
    np.testing.assert_array_equal(by_work.gains, by_iterations.gains)


@pytest.mark.parametrize("width", [1, 7, 8, 9, 16, 21, 127, 128, 129, 300])
def test_row_entropies_beside_the_baseline_equal_numpy_s_to_the_bit(width):
    # Compiled up to 128 outputs and in numpy beyond: either way, the sums numpy's row_neg_entropy
    # gives, so that BA's bounds do not move by a rounding.
    rng = np.random.default_rng(width)
    channels = rng.dirichlet(np.full(width, 0.3), size=(3, 5))
    channels[0, 1] = channels[2, 1]  # a row equal to the baseline's
    channels[1, 2, : (width + 1) // 2] = 0.0  # zeros, 0 log 0 = 0
    channels[1, 2, -1] = 1.0 - channels[1, 2, :-1].sum()
    np.testing.assert_array_equal(neg_entropy_beside_last(channels), row_neg_entropy(channels))
