"""The fidelity study: its claim table built from cached runs, its time-resolved measures, the
coverage target on room sizes drawn per run, and the frontier mechanism the study reports."""

import json
import random
import time

import numpy as np
import pytest

from eg_ros.core.criteria import GainSettings, compute_gains
from eg_ros.core.dirichlet import DirichletModel, support_mask
from eg_ros.core.explorer import ExplorerConfig, explore
from eg_ros.core.gridmap import open_room_text, parse_map
from eg_ros.core.world import ACTIONS, GridWorld
from eg_ros.reproduction import fidelity, fidelity_report, metrics
from eg_ros.reproduction.runner import RunRecord, RunSpec, run_all


def open_room(n: int) -> GridWorld:
    return GridWorld(parse_map(open_room_text(n), f"open_{n}"), seed=1)


def test_claim_table_is_built_from_cached_runs(tmp_path):
    readings = {
        name: fidelity.READINGS[name] for name in ("transition, all", "try-outs, neighbours")
    }
    only = ["open_room", "room_7", "action_noise_small", "lava_room"]
    specs = fidelity.specifications(readings, runs=2, steps=60, only=only)
    records = run_all(specs, tmp_path / "cache", workers=1)
    assert not any(r.cached for r in records)
    results = fidelity.evaluate(list(readings), records, 60)
    setup = {
        "runs": 2,
        "steps": 60,
        "readings": readings,
        "core_version": "test",
        "workers": 1,
        "wall_seconds": 1.0,
        "cpu_seconds": 1.0,
    }
    best = fidelity_report.write(tmp_path / "report", results, records, setup, {})
    report = (tmp_path / "report" / "REPORT.md").read_text()
    assert "| Fig. | claim | transition, all | try-outs, neighbours |" in report
    scores = {r.reading: fidelity.robust_count(r) for r in results}
    tie = fidelity_report._tie(best, scores)
    assert best in readings and f"**Best reading: {best}{tie}.**" in report
    for figure in ("coverage_vs_steps", "shares_vs_steps", "decomposition_vs_steps", "heat_maps"):
        assert (tmp_path / "report" / f"{figure}.png").read_bytes()[:4] == b"\x89PNG"
    # The coverage row states the least coverage of the cached runs, per room size.
    claims = json.loads((tmp_path / "report" / "claims.json").read_text())
    row = next(
        c
        for c in claims["readings"]["transition, all"]["rooms"]
        if c["claim"].startswith("EG T=3 visits")
    )
    least = min(
        metrics.coverage(r.visits)
        for r in records
        if r.spec.experiment == "transition, all|room_7" and r.spec.label == "EG T=3"
    )
    assert f"7x7: {least:.3f}" in row["value"]
    # A second study over the same cache runs nothing and reaches the same verdicts.
    again = run_all(specs, tmp_path / "cache", workers=1)
    assert all(r.cached for r in again)
    assert (
        [c.verdict for c in fidelity.evaluate(list(readings), again, 60)[0].whole]
        == [c.verdict for c in results[0].whole]
    )


def record_of(world_name: str, states, actions) -> RunRecord:
    world = GridWorld.from_preset(world_name)
    spec = RunSpec("r|e", world_name, "EG T=1", {}, 1, len(states))
    return RunRecord(
        spec,
        np.bincount(states, minlength=world.n_states),
        np.bincount(actions, minlength=5),
        0,
        0,
        1.0,
        True,
        np.asarray(states),
        np.asarray(actions),
    )


def test_windows_and_coverage_curves_come_from_the_steps():
    run = explore(
        GridWorld.from_preset("open_room", seed=2), ExplorerConfig(criterion="random", seed=2), 500
    )
    record = record_of("open_room", run.states, run.actions)
    part = fidelity.window(record, 100, 300)
    assert part.visits.sum() == part.action_counts.sum() == 200
    assert np.array_equal(part.visits, np.bincount(run.states[100:300], minlength=81))
    curve = fidelity.coverage_curve(record, np.array([1, 100, 500]))
    assert (
        curve[0] == 1 / 81
        and (np.diff(curve) >= 0).all()
        and curve[-1] == metrics.coverage(run.visits)
    )


def test_frontier_choices_count_the_steps_heading_for_unvisited_cells():
    world = GridWorld.from_preset("open_room")
    start = world.state
    right = ACTIONS.index("right")
    states = [start, int(world.next_state_table[start, right])]
    record = record_of("open_room", states, [right, ACTIONS.index("stay")])
    chosen, uniform = fidelity.frontier_choices(record)
    # Step 1: all four moves lead somewhere new and 'right' was one. Step 2: 'stay' was not (3 of 5
    # were).
    assert chosen == pytest.approx(0.5) and uniform == pytest.approx((4 / 5 + 3 / 5) / 2)


def test_eg_beyond_one_step_prefers_learning_moves_into_known_cells():
    """The frontier mechanism: at a fresh cell, learning the move back into a known cell lets the
    known rows there carry T - 1 more steps of control; learning a move into an unvisited cell does
    not. At T = 1 the two moves are worth the same."""
    world = open_room(5)
    centre = world.grid.state_of(3, 3)
    for support in ("all", "neighbours"):
        model = DirichletModel(world.n_states, 5, 0.01, support_mask(world.grid, support))
        for x in range(1, 6):  # every row of the left two columns is learnt
            for y in range(1, 6):
                for x_known in (1, 2):
                    s = world.grid.state_of(x_known, y)
                    for a in range(5):
                        model.update(s, a, int(world.next_state_table[s, a]), 10.0)
        samples = np.repeat(world.next_state_table[centre][:, None, None], 10, axis=1)
        # (2, 3) known, (4, 3) unvisited
        left, right = ACTIONS.index("left"), ACTIONS.index("right")
        one = compute_gains(model, centre, GainSettings("eg", 1), samples).gains
        assert one[left] == pytest.approx(one[right], abs=1e-6)
        for horizon in (2, 3):
            gains = compute_gains(model, centre, GainSettings("eg", horizon), samples).gains
            assert gains[left] > gains[right] + 0.1, (support, horizon, gains)


def test_default_eg_at_t1_visits_every_cell_of_two_room_sizes_drawn_per_run(capsys):
    seed = int(time.time())
    sizes = random.Random(seed).sample(range(7, 16), 2)
    print(f"coverage test: room sizes {sizes} (drawn with seed {seed})")
    for n in sizes:
        world = open_room(n)
        steps = 25 * world.n_states
        run = explore(world, ExplorerConfig(criterion="eg", horizon=1, seed=seed % 1000), steps)
        assert (
            run.visits > 0
        ).all(), f"{n} x {n}: {(run.visits > 0).mean():.3f} of the cells in {steps} steps"


def test_the_cache_key_follows_the_code_not_its_documentation():
    from eg_ros.core.kernel_cache import code_of as _code_of

    documented = (
        '"""A module."""\n\ndef f(x):\n    """Twice x."""\n    return 2 * x  # why: doubling\n'
    )
    assert _code_of(documented) == _code_of("def f(x):\n    return 2 * x\n")
    assert _code_of(documented) != _code_of("def f(x):\n    return 3 * x\n")


def test_a_tie_for_the_best_reading_is_said_not_hidden():
    scores = {"transition, all": 13, "transition, neighbours": 15, "try-outs, neighbours": 15}
    said = fidelity_report._tie("transition, neighbours", scores)
    assert said.startswith(", tied with try-outs, neighbours:")
    scores["try-outs, neighbours"] = 14
    assert fidelity_report._tie("transition, neighbours", scores) == ""
