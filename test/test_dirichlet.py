"""The Dirichlet forward model: updates, closed-form KL against Monte Carlo, predictive."""

import numpy as np
import pytest
from scipy import stats

from eg_ros.core.channel import reachable_states
from eg_ros.core.criteria import predictive_samples
from eg_ros.core.dirichlet import DirichletModel, dirichlet_kl, support_mask
from eg_ros.core.gridmap import parse_map


def test_kl_matches_monte_carlo_from_scipy():
    rng = np.random.default_rng(0)
    posterior, prior = np.array([3.0, 1.5, 0.7, 2.2]), np.array([1.0, 1.0, 0.5, 0.8])
    theta = stats.dirichlet(posterior).rvs(size=400_000, random_state=rng)
    log_ratio = stats.dirichlet(posterior).logpdf(theta.T) - stats.dirichlet(prior).logpdf(theta.T)
    estimate, error = log_ratio.mean(), log_ratio.std() / np.sqrt(len(theta))
    assert dirichlet_kl(posterior, prior) == pytest.approx(estimate, abs=5 * error)
    assert dirichlet_kl(prior, prior) == pytest.approx(0.0, abs=1e-12)


def test_updates_match_hand_counts():
    model = DirichletModel(n_states=3, n_actions=2, alpha=0.5)
    for s, a, s_next in [(0, 1, 2), (0, 1, 2), (0, 1, 0), (2, 0, 1)]:
        model.update(s, a, s_next)
    assert model.counts[1, 0].tolist() == [1, 0, 2]
    # mean = (counts + alpha) / (n + S alpha) = ([1, 0, 2] + 0.5) / (3 + 1.5)
    assert np.allclose(model.mean()[1, 0], [1.5 / 4.5, 0.5 / 4.5, 2.5 / 4.5])
    assert np.allclose(model.mean()[0, 1], [1 / 3] * 3)  # untouched row: the prior mean
    assert model.n_updates == 4
    assert model.arrival_counts().tolist() == [1, 1, 2]
    assert model.surprise(0, 1, np.array([2]))[0] == pytest.approx(-np.log(2.5 / 4.5))
    snapshot = DirichletModel.from_counts(model.counts, alpha=0.5)
    assert np.array_equal(snapshot.mean(), model.mean())


def test_hypothetical_rows_leave_the_model_unchanged():
    model = DirichletModel(4, 5)
    model.update(1, 2, 3)
    before = model.counts.copy()
    added = np.array([0.0, 0.0, 0.0, 10.0])
    row = model.mean_row(1, 2, added)
    assert row[3] == pytest.approx((11 + 0.01) / (11 + 0.04))
    assert model.information_gain(1, 2, added) > 0
    assert np.array_equal(model.counts, before)


def test_predictive_samples_follow_the_posterior():
    model = DirichletModel(3, 1, alpha=1.0)
    for _ in range(50):
        model.update(0, 0, 1)
    rng = np.random.default_rng(2)
    draws = np.concatenate([model.sample_predictive(0, 0, 1, rng) for _ in range(4000)])
    assert np.mean(draws == 1) == pytest.approx(51 / 53, abs=0.02)


def test_hypothetical_predictive_trajectories_have_the_posterior_predictive_marginal():
    model = DirichletModel(4, 1, alpha=1.0)
    for next_state in (0, 0, 0, 2):
        model.update(1, 0, next_state)
    rng = np.random.default_rng(4)
    draws = np.concatenate(
        [predictive_samples(model, 1, np.array([[0]]), 1, rng).ravel() for _ in range(8000)]
    )
    expected = (model.counts[0, 1] + 1.0) / (4 + 4.0)  # the Dirichlet-multinomial marginal
    observed = np.bincount(draws, minlength=4)
    assert stats.chisquare(observed, expected * len(draws)).pvalue > 0.001


def test_predictive_trajectories_share_one_theta_per_candidate_and_row():
    # Dir(0.01, 0.01) puts almost all of a theta's mass on one of the two states: trajectories that
    # share a theta agree, trajectories with thetas of their own agree about half the time.
    model = DirichletModel(2, 1, alpha=0.01)
    rng = np.random.default_rng(6)
    calls = [predictive_samples(model, 0, np.array([[0, 0], [0, 0]]), 10, rng) for _ in range(400)]
    same_candidate = np.mean([(c[0, :, 0] == c[0, 0, 0]).all() for c in calls])
    across_candidates = np.mean([c[0, 0, 0] == c[1, 0, 0] for c in calls])
    assert same_candidate > 0.95
    assert 0.35 < across_candidates < 0.65
    # A trajectory that stays in state 0 meets row (0, 0) again at its second step: the same theta.
    stayed = [c[0, j] for c in calls for j in range(10) if c[0, j, 0] == 0]
    assert len(stayed) > 100 and np.mean([t[1] == 0 for t in stayed]) > 0.95


def test_single_action_draws_are_the_first_step_of_trajectories():
    # Single actions take a shortcut past the key bookkeeping of trajectories; from the same
    # generator it must draw exactly what a trajectory's first step draws.
    model = DirichletModel(6, 5, alpha=0.3)
    for s, a, s_next in [(2, 0, 1), (2, 0, 1), (2, 3, 5), (2, 4, 2), (1, 0, 0)]:
        model.update(s, a, s_next)
    single = predictive_samples(model, 2, np.arange(5)[:, None], 7, np.random.default_rng(11))
    trajectories = predictive_samples(
        model, 2, np.array([[a, 1] for a in range(5)]), 7, np.random.default_rng(11)
    )
    assert single.shape == (5, 7, 1)
    assert np.array_equal(single[:, :, 0], trajectories[:, :, 0])
    assert len(np.unique(single)) > 1  # not a degenerate posterior


def test_predictive_trajectories_stay_inside_the_support():
    grid = parse_map("#####\n#S..#\n#...#\n#####", "small")
    model = DirichletModel(grid.n_states, 5, alpha=0.01, support=support_mask(grid, "neighbours"))
    rng = np.random.default_rng(8)
    samples = predictive_samples(
        model, 0, np.array([[a, b] for a in range(5) for b in range(5)]), 20, rng
    )
    starts = np.concatenate(
        [np.zeros(samples.shape[:2] + (1,), dtype=int), samples[:, :, :-1]], axis=2
    )
    assert model.support[starts, samples].all()


@pytest.mark.parametrize("alpha", [0, -1, float("nan"), float("inf")])
def test_alpha_must_be_positive(alpha):
    with pytest.raises(ValueError, match="alpha = .* must be a number > 0"):
        DirichletModel(3, 5, alpha=alpha)


def test_out_of_range_updates_are_refused():
    model = DirichletModel(3, 5)
    with pytest.raises(ValueError, match="state 7 out of range"):
        model.update(7, 0, 1)
    with pytest.raises(ValueError, match="action 5 out of range"):
        model.update(0, 5, 1)
    with pytest.raises(ValueError, match="next state -1 out of range"):
        model.update(0, 0, -1)
    assert model.n_updates == 0


def test_kl_over_a_smaller_support_is_the_kl_of_the_smaller_dirichlet():
    posterior, prior = np.array([3.0, 0.0, 0.7, 0.0]), np.array([1.0, 0.0, 0.5, 0.0])
    assert dirichlet_kl(posterior, prior) == pytest.approx(
        dirichlet_kl(posterior[[0, 2]], prior[[0, 2]]), rel=1e-12
    )
    with pytest.raises(ValueError, match="outside the prior's support"):
        dirichlet_kl(np.array([3.0, 1.0]), np.array([1.0, 0.0]))


def test_neighbour_support_predicts_the_adjacent_cells_and_refuses_jumps():
    grid = parse_map("#####\n#...#\n#.#.#\n#####")  # states 0 1 2 / 3 . 4
    support = support_mask(grid, "neighbours")
    assert support[0].tolist() == [True, True, False, True, False]  # itself, right, down
    assert support[4].tolist() == [
        False,
        False,
        True,
        False,
        True,
    ]  # itself, up (a wall on its left)
    model = DirichletModel(grid.n_states, 5, 0.01, support)
    assert np.allclose(model.mean()[2, 0], [1 / 3, 1 / 3, 0, 1 / 3, 0])
    model.update(0, 1, 1)
    assert model.mean()[1, 0, 1] == pytest.approx(1.01 / 1.03)
    assert model.mean()[1, 0, [2, 4]].tolist() == [0.0, 0.0]
    with pytest.raises(ValueError, match="outside the model's support"):
        model.update(0, 1, 4)
    theta = model.draw_row(0, 1, np.random.default_rng(0))
    assert theta[[2, 4]].tolist() == [0.0, 0.0] and theta.sum() == pytest.approx(1.0)
    assert support_mask(grid, "all") is None
    with pytest.raises(ValueError, match="unknown support 'nearby'"):
        support_mask(grid, "nearby")


def test_channel_columns_are_the_cells_within_reach():
    grid = parse_map("#######\n#.....#\n#######")
    support = support_mask(grid, "neighbours")
    assert reachable_states(support, 0, 2).tolist() == [0, 1, 2]
    assert reachable_states(support, 2, 1).tolist() == [1, 2, 3]
    assert reachable_states(support, 2, 10).tolist() == [0, 1, 2, 3, 4]
