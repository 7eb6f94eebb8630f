"""The exploration loop: the fast path decides exactly as the plain reference, seeding, bad
input."""

import numpy as np
import pytest

import reference_impl
from eg_ros.core.channel import ChannelTooLargeError
from eg_ros.core.criteria import GainSettings, choose, compute_gains
from eg_ros.core.dirichlet import DirichletModel
from eg_ros.core.explorer import Explorer, ExplorerConfig, explore
from eg_ros.core.gridmap import parse_map
from eg_ros.core.world import GridWorld

SMALL_ROOM = """
######
#S...#
#..L.#
#....#
######
"""


def small_world(seed=0, noise="none"):
    return GridWorld(parse_map(SMALL_ROOM, "small_room"), noise=noise, seed=seed)


CASES = [
    dict(criterion="eg", horizon=1),
    dict(criterion="eg", horizon=2),
    dict(criterion="eg", horizon=3, noise={"up": 0.2, "left": 0.4}),
    dict(criterion="eg", horizon=2, objective="sequence"),
    dict(criterion="eg", horizon=2, objective="sequence", sequence_execution="first"),
    dict(criterion="eg", horizon=2, gain_mode="predictive"),
    dict(criterion="eg", horizon=2, stopping="change", tolerance=1e-6, max_iterations=1000),
    dict(criterion="ig", horizon=1, noise={"up": 0.2}),
    dict(criterion="ig", horizon=2, objective="sequence"),
    dict(criterion="ig", horizon=1, gain_mode="predictive"),
    dict(criterion="pe", horizon=1, noise={"left": 0.3}),
    dict(criterion="pe", horizon=1, gain_mode="predictive"),
    dict(criterion="novelty", horizon=1),
    dict(criterion="novelty", horizon=2, objective="sequence"),
    dict(criterion="random", horizon=1),
    dict(criterion="eg", horizon=3, support="neighbours"),
    dict(criterion="eg", horizon=2, objective="sequence", support="neighbours", noise={"up": 0.2}),
    dict(criterion="eg", horizon=2, gain_mode="predictive", support="neighbours"),
    dict(
        criterion="ig",
        horizon=1,
        gain_mode="predictive",
        support="neighbours",
        noise={"left": 0.3},
    ),
    dict(criterion="pe", horizon=1, support="neighbours", noise={"left": 0.3}),
    dict(criterion="eg", horizon=2, update="try_outs", noise={"up": 0.2, "left": 0.4}),
    dict(
        criterion="eg",
        horizon=2,
        update="transition",
        support="all",
        noise={"up": 0.2, "left": 0.4},
    ),
    dict(criterion="eg", horizon=3, update="transition", support="all"),
    dict(criterion="eg", horizon=2, objective="sequence", update="transition", support="all"),
    dict(criterion="ig", horizon=1, update="transition", support="all", noise={"up": 0.2}),
    dict(criterion="eg", horizon=2, objective="sequence", update="try_outs", noise={"up": 0.2}),
    dict(criterion="ig", horizon=1, update="try_outs", support="neighbours", noise={"left": 0.3}),
    # K batches of try-outs per candidate, gains averaged.
    dict(criterion="eg", horizon=1, batches=4, noise={"up": 0.2, "left": 0.4}),
    dict(criterion="eg", horizon=2, batches=2, noise={"up": 0.2, "left": 0.4}),
    # The reference runs 25 sequences x K capacities a decision in plain Python: fewer steps.
    dict(criterion="eg", horizon=2, batches=2, objective="sequence", noise={"up": 0.3}, steps=16),
    dict(criterion="eg", horizon=2, batches=2, gain_mode="predictive"),
    dict(
        criterion="eg", horizon=2, batches=2, update="transition", support="all", noise={"up": 0.2}
    ),
    dict(criterion="ig", horizon=1, batches=3, noise={"left": 0.3}),
    dict(criterion="pe", horizon=1, batches=2, noise={"left": 0.3}),
]


def _marked(case: dict):
    """EG beyond one step: the reference runs plain Blahut-Arimoto on A**T candidates, up to its
    budget on the flat channels of a fresh model."""
    slow = case["criterion"] == "eg" and case["horizon"] >= 2
    return pytest.param(case, marks=pytest.mark.slow) if slow else case


@pytest.mark.parametrize(
    "case", [_marked(c) for c in CASES], ids=lambda c: "-".join(str(v) for v in c.values())
)
def test_fast_path_decides_exactly_as_the_reference(case):
    case = dict(case)
    noise = case.pop("noise", "none")
    steps = case.pop("steps", 40)
    # The fast path's budget; the reference, the oracle, gets twice as much: its plain BA must
    # resolve the ties the fast path certifies (a symmetric pair of moves, 1e-8 apart at most),
    # and more would cost the suite seconds on flat channels, where the cap binds.
    case.setdefault("max_iterations", 2000)
    config = ExplorerConfig(seed=3, **case)
    fast = explore(small_world(5, noise), config, steps)
    oracle = {**case, "max_iterations": 2 * case["max_iterations"]}
    plain = reference_impl.explore(small_world(5, noise), steps=steps, seed=3, **oracle)
    # The claim: a decision the bounds settle is the exact one, which the reference's long plain
    # BA reaches. (Where they cannot settle it, the fast path ties at the certified precision.)
    assert fast.unsettled == 0
    assert fast.actions == plain["actions"]
    assert np.array_equal(fast.visits, plain["visits"])
    assert fast.visits.sum() == steps


@pytest.mark.parametrize("support", ["all", "neighbours"])
def test_fast_gains_equal_reference_gains_where_converged(support):
    world = small_world(2, {"up": 0.1})
    explorer = Explorer(world, ExplorerConfig(criterion="eg", horizon=2, support=support, seed=1))
    explorer.run(30)
    samples = world.probe(10)[:, :, None]
    settings = GainSettings(criterion="eg", horizon=2, report_tolerance=1e-11)
    fast = compute_gains(explorer.model, world.state, settings, samples)
    plain = reference_impl.gains(
        explorer.model.counts,
        explorer.model.prior,
        world.state,
        "eg",
        2,
        "action",
        samples,
        1e-11,
        100_000,
        "gap",
    )
    # Each fast gain is certified only as far as the decision needs: the reference lies in its
    # interval.
    slack = fast.candidate_gaps + fast.empowerment_gap + 1e-9
    assert np.all(np.abs(fast.gains - plain) <= slack)
    best = int(np.argmax(plain))
    assert np.argmax(fast.gains) == best
    for criterion in ("ig", "pe", "novelty"):
        fast = compute_gains(
            explorer.model, world.state, GainSettings(criterion=criterion), samples
        )
        plain = reference_impl.gains(
            explorer.model.counts,
            explorer.model.prior,
            world.state,
            criterion,
            1,
            "action",
            samples,
            1e-10,
            1000,
            "gap",
        )
        assert np.allclose(fast.gains, plain, atol=1e-12)


def test_same_seed_same_run_bit_for_bit():
    config = ExplorerConfig(criterion="eg", horizon=2, seed=11)
    first = explore(GridWorld.from_preset("action_noise_medium", seed=4), config, 150)
    second = explore(GridWorld.from_preset("action_noise_medium", seed=4), config, 150)
    assert first.actions == second.actions and first.states == second.states
    other = explore(GridWorld.from_preset("action_noise_medium", seed=5), config, 150)
    assert other.actions != first.actions


def test_only_executed_transitions_reach_the_model_and_resets_are_unseen():
    world = GridWorld.from_preset("lava_room", seed=2)
    explorer = Explorer(world, ExplorerConfig(criterion="random", seed=2))
    result = explorer.run(3000)
    assert explorer.model.n_updates == 3000 == result.steps
    assert result.resets > 0 and result.lava_entries >= result.resets
    lava = np.flatnonzero(world.grid.lava)
    # From lava the model only ever saw lava -> same lava cell: the reset jump is never a
    # transition.
    for cell in lava:
        seen = explorer.model.counts[:, cell].sum(axis=0)
        assert seen.sum() > 0 and seen[cell] == seen.sum()
    # Every recorded step continues from where the previous one left the agent, or from a reset
    # cell.
    assert result.visits.sum() == 3000


def test_eg_at_the_start_is_equal_for_every_action():
    # Under the uniform prior it does not matter which state a sharpened row points to: all gains
    # tie, and the tie-break spreads the first choices.
    # Every row of the start: the same support
    for support, least in (("all", 0.5), ("neighbours", 0.1)):
        world = GridWorld.from_preset("open_room", seed=0)
        explorer = Explorer(
            world, ExplorerConfig(criterion="eg", horizon=1, support=support, seed=0)
        )
        explorer.step()
        gains = explorer.last_gains.gains
        assert gains.min() > least and np.allclose(gains, gains[0], atol=1e-9), (support, gains)


@pytest.mark.parametrize(
    "update, prefers_reliable", [("try_outs", True), ("fresh_try_outs", False)]
)
def test_eg_prefers_the_reliable_action_only_when_it_learns_its_decisions_own_try_outs(
    update, prefers_reliable
):
    """The action up is replaced w.p. 0.8. Learning the batch that won the argmax, the model
    believes up more reliable than it is, and a try-out showing its noise would lower E^1: EG
    avoids it (the paper's Fig. 3). Learning fresh batches, the model knows the noise, and each
    new batch of up still moves its posterior (eq. 12's progress) where a learnt reliable move
    gains nothing: EG takes up more."""
    world = GridWorld.from_preset("open_room", noise={"up": 0.8}, seed=1)
    explorer = Explorer(world, ExplorerConfig(criterion="eg", horizon=1, seed=1, update=update))
    explorer.run(3000)
    up, down = explorer.result.action_counts[2], explorer.result.action_counts[3]
    assert (up < down) == prefers_reliable


def test_landscape_of_the_final_model():
    result = explore(
        small_world(1), ExplorerConfig(criterion="eg", horizon=1, seed=1), 300, landscape=True
    )
    assert result.landscape.shape == (small_world().n_states,)
    lava_state = int(np.flatnonzero(small_world().grid.lava)[0])
    others = np.delete(result.landscape, lava_state)
    assert result.landscape[lava_state] < others.min()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            dict(criterion="curiosity"),
            "unknown criterion 'curiosity'; use one of eg, ig, pe, novelty, random",
        ),
        (dict(horizon=0), "horizon = 0 must be a whole number from 1 to 22"),
        (dict(horizon=1.5), "horizon = 1.5"),
        (dict(objective="plan"), "unknown objective 'plan'"),
        (dict(gain_mode="psychic"), "unknown gain_mode 'psychic'"),
        (dict(samples=0), "samples = 0"),
        (dict(alpha=0), "alpha = 0.0 must be a number > 0"),
        (dict(alpha=-0.5), "alpha = -0.5"),
        (dict(tolerance=-1), "tolerance = -1"),
        (dict(stopping="never"), "unknown stopping 'never'"),
        (dict(sequence_execution="half"), "unknown sequence_execution 'half'"),
        (dict(tie_tolerance=-1), "tie_tolerance = -1"),
        (dict(seed=-1), "seed = -1"),
    ],
)
def test_bad_configuration_is_refused_naming_the_problem(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ExplorerConfig(**kwargs)


def test_bad_runs_and_requests_are_refused():
    world = small_world()
    with pytest.raises(ChannelTooLargeError, match="horizon 14 needs"):
        Explorer(world, ExplorerConfig(horizon=14))
    with pytest.raises(ValueError, match="steps = -5"):
        explore(world, ExplorerConfig(), -5)
    model = DirichletModel(world.n_states, 5)
    with pytest.raises(ValueError, match="state 99 out of range"):
        compute_gains(model, 99, GainSettings(), np.zeros((5, 10, 1), dtype=int))
    with pytest.raises(ValueError, match=r"samples have shape \(4, 10, 1\), expected"):
        compute_gains(model, 0, GainSettings(), np.zeros((4, 10, 1), dtype=int))
    with pytest.raises(ValueError, match="samples name states outside"):
        compute_gains(model, 0, GainSettings(), np.full((5, 10, 1), 50))


def test_choose_breaks_only_real_ties_and_builds_the_tie_break_generator_only_for_them():
    built = []

    def tie_break():
        built.append(True)
        return np.random.default_rng(0)

    assert choose(np.array([0.1, 0.5, 0.2]), tie_break) == 1 and not built
    gains = np.array([0.5, 0.1, 0.5 - 1e-10, 0.5])  # three within 1e-8 nats of the best
    assert (
        {choose(gains, lambda seed=seed: np.random.default_rng(seed)) for seed in range(40)}
        == {0, 2, 3}
    )


def test_tie_break_first_takes_the_first_tied_action_at_every_step_and_seed():
    from eg_ros.core.explorer import choice_at

    gains = np.array([0.5 - 1e-10, 0.1, 0.5, 0.5])
    first = {choice_at(ExplorerConfig(tie_break="first", seed=s), gains, t)
             for s in range(5) for t in range(8)}
    drawn = {choice_at(ExplorerConfig(seed=s), gains, t) for s in range(5) for t in range(8)}
    assert first == {0} and drawn == {0, 2, 3}
    with pytest.raises(ValueError, match="tie_break"):
        ExplorerConfig(tie_break="last")


def test_try_outs_update_makes_the_model_m_prime_of_the_chosen_action():
    """update='try_outs': the model after a step is the hypothetical model its chosen action's gain
    was computed on (Algorithm 1's m' of line 9), so it holds `samples` observations per executed
    step."""
    world = small_world(2, noise={"up": 0.5, "left": 0.5})
    explorer = Explorer(
        world, ExplorerConfig(criterion="eg", horizon=1, update="try_outs", samples=7, seed=2)
    )
    for _ in range(6):
        state = world.state
        probe = world.probe(7)
        transition = explorer.step()
        expected = np.bincount(probe[transition.action], minlength=world.n_states)
        assert (explorer.model.counts[transition.action, state] >= expected).all()
    assert explorer.model.counts.sum() == 6 * 7
    transitions_only = Explorer(
        small_world(2), ExplorerConfig(criterion="eg", horizon=1, update="transition", seed=2)
    )
    transitions_only.run(6)
    assert transitions_only.model.counts.sum() == 6


@pytest.mark.parametrize("update", ["try_outs", "fresh_try_outs", "transition"])
@pytest.mark.parametrize("gain_mode", ["oracle", "predictive"])
def test_every_explorer_of_a_comparison_learns_as_many_observations_a_step(update, gain_mode):
    """The learning comparisons compare exploration, not data: under a try-out reading (where the
    explorer tries actions out in the world) every criterion, random included, learns `samples`
    try-outs of its executed action a step; otherwise each learns its transition."""
    learnt = {}
    for criterion in ("eg", "ig", "pe", "novelty", "random"):
        config = ExplorerConfig(
            criterion=criterion, horizon=1, update=update, gain_mode=gain_mode, samples=6, seed=3
        )
        explorer = Explorer(small_world(3, noise={"up": 0.3}), config)
        explorer.run(12)
        learnt[criterion] = explorer.model.counts.sum()
    per_step = 6 if update != "transition" and gain_mode == "oracle" else 1
    assert learnt == dict.fromkeys(learnt, 12 * per_step)
    with pytest.raises(ValueError, match="unknown update 'all'"):
        ExplorerConfig(update="all")


def test_the_fresh_batch_is_drawn_apart_from_the_decisions_probe():
    """update='fresh_try_outs': the batch the model learns comes from the update stream, so a
    decision's probe (whose batch won the argmax) never enters the model, and the batch a state
    and step get is the same whatever the probe drew."""
    noise = dict.fromkeys(("left", "right", "up", "down", "stay"), 0.5)
    world = small_world(2, noise=noise)
    config = ExplorerConfig(criterion="eg", horizon=1, update="fresh_try_outs", samples=40, seed=2)
    explorer, probed = Explorer(world, config), []
    for _ in range(5):
        state, step = world.state, world.step_count
        twin = small_world(2, noise=noise)
        twin.restore(state, step)
        probe, counts_before = twin.probe(40), explorer.model.counts.copy()
        transition = explorer.step()
        learnt = explorer.model.counts[transition.action, state] - counts_before[
            transition.action, state
        ]
        expected = np.bincount(twin.try_outs(transition.action, 40), minlength=world.n_states)
        assert (learnt == expected).all()
        in_probe = np.bincount(probe[transition.action], minlength=len(learnt))
        probed.append((learnt == in_probe).all())
    assert not all(probed)  # the probe's batches were other draws


def test_the_fresh_batch_is_unbiased_where_the_decisions_own_batch_is_selected():
    """A decision picks the action whose probe looked most surprising (here: the most distinct
    next states). Its own batch then under-counts the intended successor (the winner's curse);
    a fresh batch of the same action, from the update stream, does not (400 decisions, each
    mean's standard error about 0.006)."""
    world = small_world(4, noise={"up": 0.4, "left": 0.4})
    truth = world.transition_matrices()
    selected, fresh = [], []
    for step in range(400):
        world.restore(int(step % world.n_states), step)
        probe = world.probe(10)
        winner = int(np.argmax([len(set(row)) for row in probe]))
        state = world.state
        intended = world.next_state_table[state, winner]
        share = truth[winner, state, intended]
        selected.append(np.mean(probe[winner] == intended) - share)
        fresh.append(np.mean(world.try_outs(winner, 10) == intended) - share)
    assert np.mean(selected) < -0.025
    assert abs(np.mean(fresh)) < 0.02


def test_the_chosen_candidates_decomposition_is_recorded_per_step():
    eg = explore(small_world(1), ExplorerConfig(criterion="eg", horizon=2, seed=1), 30)
    assert len(eg.novelty) == len(eg.progress) == 30
    assert np.isfinite(eg.novelty).all() and np.isfinite(eg.progress).all()
    assert (np.asarray(eg.progress) >= -1e-12).all()  # a source-weighted KL is never negative
    sequence = explore(
        small_world(1), ExplorerConfig(criterion="eg", horizon=2, objective="sequence", seed=1), 30
    )
    decided = np.isfinite(sequence.novelty)
    assert 0 < decided.sum() < 30  # one decision per executed sequence
    ig = explore(small_world(1), ExplorerConfig(criterion="ig", seed=1), 10)
    assert np.isnan(ig.novelty).all()
