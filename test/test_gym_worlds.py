"""Worlds of exact tables and from Gymnasium environments: the empowerment of an env's table, a
model that learns the table, a terminal state reset as lava is, MiniGrid's (cell, direction)
table, an env without a table stepped through copies, and every refusal with its reason."""

from __future__ import annotations

import json

import numpy as np
import pytest

from eg_ros.core.blahut_arimoto import blahut_arimoto
from eg_ros.core.empowerment import empowerment
from eg_ros.core.explorer import Explorer, ExplorerConfig
from eg_ros.core.tabular_world import TabularWorld
from eg_ros.core.world import GridWorld, action_sequences
from eg_ros.gym_worlds import WorldError
from eg_ros.measures import learning
from eg_ros.worlds import make_world

gymnasium = pytest.importorskip("gymnasium", reason="set up by scripts/bootstrap.py")

BASE = {"cell_size": 0.5, "max_free_cells": 100_000}


def world_of(name: str, options: str = "", seed: int = 0, lava_reset_after: int = 1):
    values = {**BASE, "world": f"gymnasium:{name}", "world_options": options}
    return make_world(values, "", lava_reset_after, seed)


def plain_channel(table: np.ndarray, state: int, horizon: int) -> np.ndarray:
    """(A**T, S) the T-step channel of (A, S, S) ``table``, one sequence at a time."""
    rows = []
    for sequence in action_sequences(horizon, table.shape[0]):
        row = np.eye(table.shape[1])[state]
        for action in sequence:
            row = row @ table[action]
        rows.append(row)
    return np.array(rows)


@pytest.mark.parametrize(
    "name, options",
    [("FrozenLake-v1", '{"is_slippery": true}'), ("CliffWalking-v1", ""), ("Taxi-v4", "")],
)
def test_the_exact_empowerment_of_an_envs_table_is_blahut_arimoto_on_its_matrices(name, options):
    world = world_of(name, options)
    table = world.transition_matrices()
    # The env's own P, summed: the table the world samples from (its traps made sinks).
    raw, table_of_env = np.zeros_like(table), world_env_p(name, options)
    for s in range(world.n_states):
        for a in range(world.n_actions):
            for p, t, _, _ in table_of_env[s][a]:
                raw[a, s, t] += p
    untouched = ~world.shape.traps
    assert np.allclose(table[:, untouched], raw[:, untouched])
    assert (table[:, world.shape.traps].argmax(axis=2) == np.flatnonzero(world.shape.traps)).all()
    horizon = 2
    for state in np.linspace(0, world.n_states - 1, 6).astype(int):
        exact = empowerment(table, state, horizon, tolerance=1e-9, max_iterations=5_000)
        direct = blahut_arimoto(plain_channel(table, state, horizon)[None], 1e-9, 5_000)
        # Both certified (the capacity lies within each one's gap): the same capacity.
        assert exact.gap[0] <= 1e-7 and direct.gap[0] <= 1e-7
        assert abs(exact.capacity[0] - direct.capacity[0]) <= exact.gap[0] + direct.gap[0] + 1e-12


def world_env_p(name: str, options: str):
    return gymnasium.make(name, **(json.loads(options) if options else {})).unwrapped.P


def model_error(explorer: Explorer, table: np.ndarray, pairs: np.ndarray) -> float:
    """Mean total variation between the model's mean rows and the table over ``pairs`` (s, a)."""
    states, actions = pairs[:, 0], pairs[:, 1]
    learnt = explorer.model.mean_rows(states, actions)
    return float(0.5 * np.abs(learnt - table[actions, states]).sum(axis=1).mean())


@pytest.mark.parametrize("criterion", ["ig", "random"])
def test_a_learnt_model_converges_to_the_table(criterion):
    world = world_of("FrozenLake-v1", '{"is_slippery": true}', seed=2)
    table = world.transition_matrices()
    explorer = Explorer(world, ExplorerConfig(criterion=criterion, seed=2))
    errors = []
    for _ in range(4):
        for _ in range(600):
            explorer.step()
        seen = np.argwhere(explorer.result.state_action_counts > 0)
        errors.append(model_error(explorer, table, seen))
    counts = explorer.result.state_action_counts[explorer.result.state_action_counts > 0]
    # Every visited row, learnt from at least ten try-outs a visit, is near the table, and the
    # error falls as the visits grow (a row learnt from n draws is off by about 1/sqrt(n)).
    assert errors[-1] < errors[0] and errors[-1] < 0.15, errors
    assert counts.sum() == 2400


def test_a_runs_learning_curve_replays_its_record_into_the_model_the_run_learnt(monkeypatch):
    # What the model of a run learnt, transition by transition or try-out by try-out, is what
    # the graph's record holds; replayed, it gives the model the explorer had at the end.
    import eg_ros.core.explorer as core_explorer

    record, learn = [], core_explorer.learn

    def recorded_learn(model, transition, try_outs=None):
        step = (transition.state, transition.action, transition.next_state, transition.reset_to)
        record.append((step, () if try_outs is None else tuple(int(s) for s in try_outs)))
        learn(model, transition, try_outs)

    monkeypatch.setattr(core_explorer, "learn", recorded_learn)
    # IG learns the try-outs of every step, the random walk its transitions.
    for config in (ExplorerConfig(criterion="ig", seed=4), ExplorerConfig(criterion="random")):
        record.clear()
        world = world_of("FrozenLake-v1", '{"is_slippery": true}', seed=4)
        explorer = Explorer(world, config)
        for _ in range(500):
            explorer.step()
        fresh = world_of("FrozenLake-v1", '{"is_slippery": true}', seed=4)
        steps = np.array([step for step, _ in record])
        curve = learning.run_curve(fresh, config, steps, [outs for _, outs in record])
        table = fresh.transition_matrices()
        reach = learning.reachable(table, fresh.initial)
        counts = explorer.result.state_action_counts
        at_end = learning.checkpoint(explorer.model, table, reach, counts, with_empowerment=True)
        assert all(len(outs) == config.samples * config.learns_try_outs for _, outs in record)
        assert curve["steps"] == [10, 20, 50, 100, 200, 500]
        assert curve["empowerment_error"] == pytest.approx(at_end.pop("empowerment_error"))
        assert {name: curve[name][-1] for name in at_end} == pytest.approx(at_end)
        assert curve["model_error"][-1] < curve["model_error"][0]
        assert curve["state_coverage"] == sorted(curve["state_coverage"])


def test_a_terminal_state_is_a_sink_left_by_an_unobserved_reset_as_lava_is():
    # A corridor 0 - 1 - 2 whose right end (2) is terminal; actions: left, right.
    table = np.zeros((2, 3, 3))
    table[0, [0, 1, 2], [0, 0, 1]] = 1.0
    table[1, [0, 1, 2], [1, 2, 2]] = 1.0
    for after in (0, 1, 2):
        world = TabularWorld(
            "corridor", table, ("left", "right"), [1, 0, 0], [False, False, True],
            lava_reset_after=after, seed=5,
        )
        steps = [world.step(1) for _ in range(2 + after)]
        entered = steps[1]
        assert (entered.state, entered.next_state) == (1, 2)  # observed, as entering lava
        inside = steps[2:]
        # Inside the trap every action keeps the agent there (observed), and the reset comes
        # after lava_reset_after of them: to the initial state, never observed.
        assert all((s.state, s.next_state) == (2, 2) for s in inside)
        reset = steps[-1].reset_to
        assert reset == 0 and all(s.reset_to == -1 for s in steps[:-1])
        assert world.state == 0
    # The grid world's lava counts the same way.
    lava = GridWorld.from_preset("lava_room", seed=1, lava_reset_after=2)
    assert lava.lava_reset_after == world.lava_reset_after


def test_a_tabular_world_resumes_where_its_record_ends():
    world = world_of("FrozenLake-v1", '{"is_slippery": true}', seed=4)
    history = [world.step(a % 4) for a in range(300)]
    again = world_of("FrozenLake-v1", '{"is_slippery": true}', seed=4)
    again.resume(history)
    assert (again.state, again.step_count) == (world.state, world.step_count)
    assert [again.step(a % 4) for a in range(50)] == [world.step(a % 4) for a in range(50)]


def test_a_minigrid_navigation_env_is_its_agents_cell_and_direction():
    world = world_of("MiniGrid-Empty-8x8-v0")
    shape, table = world.shape, world.transition_matrices()
    assert shape.action_names == ("left", "right", "forward")
    assert world.n_states == 4 * shape.grid.n_states == 4 * 36
    assert np.allclose(table.sum(axis=2), 1.0) and set(np.unique(table)) <= {0.0, 1.0}
    env = gymnasium.make("MiniGrid-Empty-8x8-v0").unwrapped
    env.reset(seed=0)
    start = 4 * shape.grid.state_of(*env.agent_pos) + env.agent_dir
    assert world.state == start
    # Turning left four times comes back; forward into the border wall stays.
    state = start
    for _ in range(4):
        state = int(table[0, state].argmax())
        assert shape.state_cells[state] == shape.state_cells[start]
    assert state == start
    corner = 4 * shape.grid.state_of(1, 1) + 2  # facing west, at the wall
    assert int(table[2, corner].argmax()) == corner
    # The goal is a trap, on the map as lava.
    assert shape.traps.sum() == 4 and shape.grid.lava.sum() == 1


def test_a_discrete_env_without_a_table_is_stepped_through_copies():
    from eg_ros.gym_worlds import CopiedEnvWorld

    world = world_of("FrozenLake-v1", '{"is_slippery": true}', seed=3)
    env = gymnasium.make("FrozenLake-v1", is_slippery=True)
    copied = CopiedEnvWorld(env, "no table", ("left", "down", "right", "up"), 1, 3)
    # The copies' try-outs follow the env's own dynamics: the table's rows.
    counts = np.zeros((4, 16))
    for step in range(40):
        copied.step_count = step
        for a, outcomes in enumerate(copied.probe(15)):
            counts[a] += np.bincount(outcomes, minlength=16)
    observed = counts / counts.sum(axis=1, keepdims=True)
    assert np.abs(observed - world.transition_matrices()[:, copied.state]).max() < 0.1
    # A run replays from its record; its support is every state, its truth unknown.
    copied = CopiedEnvWorld(env, "no table", ("left", "down", "right", "up"), 1, 3)
    history = [copied.step(a % 4) for a in range(200)]
    assert any(t.reset_to >= 0 for t in history)
    copied.resume(history)
    assert copied.step_count == 200 and copied.transition_matrices() is None
    # With no table there is no truth to learn against: a run's summary has no learning curve.
    steps = np.array([(t.state, t.action, t.next_state, t.reset_to) for t in history])
    assert learning.run_curve(copied, ExplorerConfig(), steps, [()] * len(steps)) is None
    assert all(len(s) == 16 for s in copied.shape.successors)


@pytest.mark.parametrize(
    "name, options, message",
    [
        ("Nope-v0", "", "cannot be made: NameNotFound: Environment `Nope` doesn't exist"),
        ("Blackjack-v1", "", "must both be Discrete"),
        ("FrozenLake-v1", '{"map_nam": "8x8"}', "unexpected keyword argument 'map_nam'"),
        ("FrozenLake-v1", "[1]", "must be a JSON object of keyword arguments"),
        ("FrozenLake-v1", "{map_name: 8x8}", "is not valid JSON"),
        ("MiniGrid-DoorKey-5x5-v0", "", "holds door, key: its state is more than the agent's"),
        ("Taxi-v4", '{"fickle_passenger": true}', "fickle_passenger = true: Taxi's passenger"),
    ],
)
def test_an_env_that_cannot_be_a_world_is_refused_with_the_reason(name, options, message):
    with pytest.raises(WorldError, match=message.replace("(", r"\(").replace("?", r"\?")):
        world_of(name, options)


@pytest.mark.parametrize(
    "name, options",
    [
        ("Taxi-v4", '{"is_rainy": true}'),
        ("CliffWalking-v1", '{"is_slippery": true}'),
        ("FrozenLake-v1", '{"map_name": "4x4", "is_slippery": true, "success_rate": 0.5}'),
    ],
)
def test_an_env_taken_by_its_table_steps_as_its_table_says(name, options):
    # The table is the truth only if the env's own step() follows it: 4,000 of its steps, each
    # next state one the table gives a positive probability from the state and action taken.
    world = world_of(name, options)
    table = world.transition_matrices()
    env = gymnasium.make(name, **json.loads(options))
    rng = np.random.default_rng(3)
    state, _ = env.reset(seed=3)
    for _ in range(4000):
        action = int(rng.integers(world.n_actions))
        next_state, _, terminated, truncated, _ = env.step(action)
        assert table[action, state, next_state] > 0, (state, action, next_state)
        state = env.reset()[0] if terminated or truncated else next_state


def test_world_options_and_noise_belong_to_their_kinds_of_world():
    with pytest.raises(ValueError, match="world_options apply to a world 'gymnasium:<env id>'"):
        make_world({**BASE, "world": "open_room", "world_options": '{"a": 1}'})
    with pytest.raises(ValueError, match="noise 'action_small' is the grid world's"):
        make_world({**BASE, "world": "gymnasium:Taxi-v4", "world_options": ""}, "action_small")


@pytest.mark.parametrize(
    "name", ["Taxi-v4", "CliffWalking-v1", "MiniGrid-FourRooms-v0", "MiniGrid-LavaGapS7-v0"]
)
def test_a_deterministic_envs_empowerment_is_the_log_of_the_states_it_reaches(name):
    # The capacity of a deterministic channel is log of its distinct outputs.
    world = world_of(name)
    table = world.transition_matrices()
    assert set(np.unique(table)) <= {0.0, 1.0}
    for state in np.linspace(0, world.n_states - 1, 8).astype(int):
        reached = {int(np.argmax(row)) for row in plain_channel(table, state, 3)}
        exact = empowerment(table, state, 3, tolerance=1e-12)
        assert exact.capacity[0] == pytest.approx(np.log(len(reached)), abs=1e-9)
