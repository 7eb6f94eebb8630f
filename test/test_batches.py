"""K independent try-out batches per candidate (``batches``): the decision rule on mean
capacities, the estimator, and the noise study's measures; analytic cases first."""

import numpy as np
import pytest

from eg_ros.core.blahut_arimoto import BlahutArimotoBatch, Companion
from eg_ros.core.certify_means import certify_near_best_means
from eg_ros.core.criteria import GainSettings, compute_gains, split_batches
from eg_ros.core.explorer import Explorer, ExplorerConfig, explore
from eg_ros.core.gridmap import open_room_text, parse_map
from eg_ros.core.world import GridWorld
from eg_ros.reproduction import noise_measures


def bsc(p: float) -> np.ndarray:
    return np.array([[1 - p, p], [p, 1 - p]])


def bsc_capacity(p: float) -> float:
    entropy = 0.0 if p in (0.0, 1.0) else -(p * np.log(p) + (1 - p) * np.log(1 - p))
    return np.log(2.0) - entropy


def test_the_near_best_mean_is_the_exact_one():
    crossovers = [(0.1, 0.3), (0.2, 0.2), (0.0, 0.45)]
    channels = np.array([bsc(p) for pair in crossovers for p in pair] + [bsc(0.25)])
    exact = np.array([np.mean([bsc_capacity(p) for p in pair]) for pair in crossovers])
    choice = certify_near_best_means(
        BlahutArimotoBatch(channels),
        np.arange(6).reshape(3, 2),
        1e-8,
        1e-10,
        10_000,
        Companion(6, 1e-9, 1000),
    )
    assert choice.certified
    assert choice.tied.tolist() == (exact >= exact.max() - 1e-8).tolist()
    best = int(np.argmax(exact))
    assert abs(choice.lower[best] - exact[best]) <= choice.gap[best] + 1e-12
    # The baseline rode along to its own tolerance.
    assert choice.result.gap[6] <= 1e-9


def test_candidates_the_bounds_cannot_separate_are_tied_at_the_certified_precision():
    # Two candidates whose means differ by 1e-6 on Z channels (whose optimal source is not the
    # uniform start), and one iteration: their intervals overlap.
    def z(p):
        return np.array([[1.0, 0.0], [p, 1 - p]])

    channels = np.array([z(0.3), z(0.3), z(0.3 + 1e-6), z(0.3), bsc(0.49), bsc(0.49)])
    choice = certify_near_best_means(
        BlahutArimotoBatch(channels), np.arange(6).reshape(3, 2), 1e-8, 1e-10, 1
    )
    assert not choice.certified
    assert choice.tied.tolist() == [True, True, False]


def _noiseless_room():
    return GridWorld(parse_map(open_room_text(5), "room_5"), seed=2)


def test_identical_batches_give_the_single_batchs_gains():
    # A noiseless world: every batch of try-outs is the same, so their mean is the one batch's.
    explorer = Explorer(_noiseless_room(), ExplorerConfig(criterion="eg", horizon=2, seed=2))
    for _ in range(30):
        explorer.step()
    model, state = explorer.model, explorer.world.state
    one = explorer.world.probe(10)[:, :, None]
    single = compute_gains(model, state, GainSettings("eg", 2), one)
    tripled = compute_gains(
        model, state, GainSettings("eg", 2, batches=3), np.concatenate([one] * 3, axis=1)
    )
    bound = single.candidate_gaps + tripled.candidate_gaps + 1e-9
    assert np.all(np.abs(single.gains - tripled.gains) <= bound)


def test_in_a_noiseless_world_the_batches_change_no_decision():
    runs = [
        explore(
            _noiseless_room(), ExplorerConfig(criterion="eg", horizon=2, batches=k, seed=2), 150
        )
        for k in (1, 4)
    ]
    assert runs[0].actions == runs[1].actions


def test_the_model_learns_one_batch_of_the_worlds_try_outs():
    world = GridWorld(parse_map(open_room_text(5), "room_5"), noise={"up": 0.5}, seed=4)
    config = ExplorerConfig(criterion="eg", horizon=1, batches=3, model_storage="dense", seed=4)
    explorer = Explorer(world, config)
    before = explorer.model.counts[:, world.state].copy()
    expected = world.probe(10)
    transition = explorer.step()
    learnt = explorer.model.counts[:, transition.state] - before
    assert learnt[transition.action].sum() == 10
    assert np.array_equal(
        learnt[transition.action],
        np.bincount(expected[transition.action], minlength=world.n_states),
    )


def test_samples_that_do_not_split_into_the_batches_are_refused():
    with pytest.raises(ValueError, match="do not split into 3 equal batches"):
        split_batches(np.zeros((5, 10, 1), dtype=int), np.arange(5)[:, None], 3)


def test_a_single_visit_measures_its_cell():
    world = GridWorld(parse_map(open_room_text(9), "room_9"))
    corner = world.grid.state_of(*world.grid.cells.max(axis=0))
    middle = (world.grid.cells.min(axis=0) + world.grid.cells.max(axis=0)) // 2
    centre = world.grid.state_of(*middle)
    visits = np.bincount([corner], minlength=world.n_states)
    # The bottom-right corner: all the way right and down, in halves of the room.
    assert noise_measures.skews(world, visits) == (1.0, 1.0)
    top_right = world.grid.state_of(int(world.grid.cells[:, 0].max()), 1)
    top = np.bincount([top_right], minlength=world.n_states)
    assert noise_measures.skews(world, top) == (1.0, -1.0)  # apart, not cancelled in a sum
    assert noise_measures.wall_distance(world, visits) == 0.0
    at_centre = np.bincount([centre], minlength=world.n_states)
    assert noise_measures.wall_distance(world, at_centre) == 1.0  # the centre's, 4 steps
    assert noise_measures.largest_cell_share(visits) == 1.0


def test_the_share_residual_takes_the_noise_term_off():
    # Left chosen half the time, replaced with probability 0.2: the noise term is -0.1, so an
    # agent whose shares balance (difference 0) has the residual +0.1 of its pressing on the right.
    world = GridWorld(parse_map(open_room_text(3), "room_3"), noise={"left": 0.2})
    counts = np.zeros((world.n_states, 5), dtype=np.int64)
    counts[:, 0] = counts[:, 1] = 10  # left, right
    assert noise_measures.share_residual(world, counts) == pytest.approx(0.1)
    noiseless = GridWorld(parse_map(open_room_text(3), "room_3"))
    assert noise_measures.share_residual(noiseless, counts) == pytest.approx(0.0)


def test_the_noise_study_reads_every_preference_against_the_random_explorer(tmp_path):
    from eg_ros.reproduction import noise_report, noise_study
    from eg_ros.reproduction.runner import run_all

    world = noise_study.World("3", "fig3_p0.2_7", 7, "action_large")
    labels = {
        "random": {"criterion": "random"},
        "EG T=1 K=1": {"criterion": "eg", "horizon": 1, "batches": 1},
        "EG T=1 K=2": {"criterion": "eg", "horizon": 1, "batches": 2},
    }
    specs = [
        noise_study.RunSpec(
            world.name, "open_room_7", label, settings, seed, 150, noise=world.noise
        )
        for label, settings in labels.items()
        for seed in (1, 2)
    ]
    records = run_all(specs, tmp_path / "cache", 1)
    rows = noise_study.evaluate(records, 150, [world])
    whole = {row["explorer"]: row for row in rows if row["window"] == "whole"}
    assert set(whole) == set(labels)
    assert "rightward_skew_vs_null" not in whole["random"]
    eg = whole["EG T=1 K=2"]
    null_skew = whole["random"]["rightward_skew"]
    assert eg["rightward_skew_vs_null"] == pytest.approx(eg["rightward_skew"] - null_skew)
    assert 0 <= eg["rightward_skew_p"] <= 1
    noise_report.write(
        tmp_path / "report",
        rows,
        {
            "runs": 2,
            "steps": 150,
            "sizes": [7],
            "batches": [1, 2],
            "core_version": "test",
            "seconds_per_step": noise_study.seconds_per_step(records),
        },
    )
    report = (tmp_path / "report" / "REPORT.md").read_text()
    assert "| fig3_p0.2 | EG T=1 K=2 |" in report
    assert (tmp_path / "report" / "tradeoff.png").stat().st_size > 0


def test_the_winners_curse_is_measured_on_independent_batches():
    from eg_ros.reproduction import noise_study

    found = noise_study.winners_curse(7, "action_large", (1,), 120, draws=6, states=3)
    assert found["states"] == 3 and found["draws"] == 6
    for choice in ("one_batch", "mean_gain"):
        reliable, noisy = found[f"{choice}_picks_reliable"], found[f"{choice}_picks_noisy"]
        assert 0 <= reliable and 0 <= noisy and reliable + noisy <= 1
    # Noise spreads a noisy action's try-outs, so its batches' gains vary; a reliable action's
    # try-outs are all the same in a learnt cell.
    assert found["noisy"]["sd_gain"] > found["reliable"]["sd_gain"]


def test_the_verdict_runs_judge_the_default_beside_the_readings_it_may_hinge_on():
    from eg_ros.reproduction import noise_study

    specs = noise_study.long_specifications(10, 50_000, (7, 9))
    labels: dict[str, set] = {}
    for spec in specs:
        labels.setdefault(spec.experiment.split("_")[0], set()).add(spec.label)
    assert labels["fig3"] == {"random", "EG T=1 K=1", "EG T=1 K=4", "EG T=2 K=1", "EG T=3 K=1"}
    assert labels["fig4"] == {
        "random",
        "EG T=2 seq K=1",
        "EG T=2 seq K=4",
        "EG T=2 seq K=1 sequence_execution=first",
    }
    assert len(specs) == (5 + 4) * 2 * 10 and {s.seed for s in specs} == set(range(1, 11))
    assert {s.experiment for s in specs} == {"fig3_p0.05_7", "fig3_p0.05_9", "fig4_7", "fig4_9"}
    assert all(s.steps == 50_000 for s in specs)
