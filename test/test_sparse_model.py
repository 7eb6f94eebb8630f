"""The sparse model: the dense model's numbers, and the dense path's decisions, step for step."""

from __future__ import annotations

import numpy as np
import pytest

from eg_ros.core import Explorer, ExplorerConfig, GridWorld
from eg_ros.core.blahut_arimoto import blahut_arimoto
from eg_ros.core.channel import compose_channels
from eg_ros.core.dirichlet import DirichletModel
from eg_ros.core.models import forward_model, model_from_counts
from eg_ros.core.gridmap import MAX_DENSE_STATES, open_room_text, parse_map
from eg_ros.core.map_loader import load_map
from eg_ros.core.sparse_model import SparseDirichletModel
from eg_ros.core.shape import grid_shape
from eg_ros.core.world import ACTIONS


def learnt_pair(support: str, seed: int = 0):
    """A dense and a sparse model of the lava room, taught the same 400 random transitions."""
    world = GridWorld.from_preset("lava_room", seed=seed)
    dense = forward_model(world.shape, 0.01, support, "dense")
    sparse = forward_model(world.shape, 0.01, support, "sparse")
    rng = np.random.default_rng(seed)
    for _ in range(400):
        transition = world.step(int(rng.integers(5)))
        for model in (dense, sparse):
            model.update(transition.state, transition.action, transition.next_state)
    return world, dense, sparse


@pytest.mark.parametrize("support", ["neighbours", "all"])
def test_the_sparse_model_gives_the_dense_models_numbers_to_the_bit(support):
    world, dense, sparse = learnt_pair(support)
    states = np.repeat(np.arange(world.n_states), 5)
    actions = np.tile(np.arange(5), world.n_states)
    assert (sparse.posterior(states, actions) == dense.posterior(states, actions)).all()
    assert (sparse.mean_rows(states, actions) == dense.mean_rows(states, actions)).all()
    targets = np.arange(world.n_states)
    assert (
        sparse.mean_at(actions[:, None], states[:, None], targets[None, :])
        == dense.mean()[actions, states]
    ).all()
    assert (sparse.arrival_counts() == dense.arrival_counts()).all()
    for got, expected in zip(sparse.nonzero_counts(), dense.nonzero_counts()):
        assert (got == expected).all()
    rng_dense, rng_sparse = np.random.default_rng(5), np.random.default_rng(5)
    assert (
        sparse.draw_rows(states[:20], actions[:20], rng_sparse)
        == dense.draw_rows(states[:20], actions[:20], rng_dense)
    ).all()


def test_a_snapshot_rebuilds_either_model():
    world, dense, sparse = learnt_pair("neighbours", seed=2)
    indices, values = dense.nonzero_counts()
    rebuilt = model_from_counts(world.shape, indices, values, 0.01, "neighbours", "sparse")
    assert (rebuilt.posterior(3, 1) == dense.posterior(3, 1)).all()
    assert rebuilt.n_updates == dense.n_updates
    again = model_from_counts(
        world.shape, *rebuilt.nonzero_counts(), 0.01, "neighbours", "dense"
    )
    assert (again.mean() == dense.mean()).all()


def test_the_sparse_model_holds_only_the_observed_rows():
    world, dense, sparse = learnt_pair("all", seed=3)
    assert sparse.observed_rows() == dense.observed_rows()
    assert 0 < sparse.observed_rows() <= 400
    assert sum(len(row) for row in sparse._counts.values()) == len(dense.nonzero_counts()[0])
    with pytest.raises(ValueError, match="outside the model's support"):
        forward_model(world.shape, 0.01, "neighbours", "sparse").update(0, 0, world.n_states - 1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_merging_the_states_no_input_tells_apart_leaves_the_capacity(seed):
    """The lumped channel of the ``all`` support has the capacity of the full channel."""
    world, dense, sparse = learnt_pair("all", seed=seed)
    for state in (0, world.n_states // 2, world.n_states - 1):
        for horizon in (1, 2):
            full = blahut_arimoto(compose_channels(dense.mean(), state, horizon, 1), 1e-12, 20_000)
            mean, start, *_ = sparse.channel_model(
                state, horizon, np.zeros(0, int), np.zeros(0, int), np.zeros((0, world.n_states))
            )
            assert mean.shape[1] < world.n_states  # some states were merged
            lumped = blahut_arimoto(compose_channels(mean, start, horizon, 1), 1e-12, 20_000)
            assert lumped.capacity[0] == pytest.approx(full.capacity[0], abs=1e-9)


def test_rows_on_local_columns_are_the_full_rows_there_and_nothing_is_left_out():
    """A gains request reads rows on the cells within T steps only (its cost must not grow with
    the map): those columns must hold the whole row, in both stores, to the bit."""
    world, dense, sparse = learnt_pair("neighbours")
    state, horizon = 20, 2
    columns = dense.local_states(state, horizon)
    assert (columns == sparse.local_states(state, horizon)).all()
    near = np.flatnonzero(dense.support[state])  # rows within T - 1 steps: here, one
    states, actions = np.repeat(near, 5), np.tile(np.arange(5), len(near))
    outside = np.setdiff1d(np.arange(world.n_states), columns)
    for model in (dense, sparse):
        full = model.posterior(states, actions)
        assert (full[:, outside] == 0).all()
        assert (model.posterior(states, actions, columns) == full[:, columns]).all()
        means = model.mean_rows(states, actions)
        assert (model.mean_rows(states, actions, columns) == means[:, columns]).all()
    with pytest.raises(ValueError, match="columns must hold the supports"):
        sparse.posterior(states, actions, columns[1:])
    assert forward_model(world.shape, 0.01, "all", "sparse").local_states(state, horizon) is None


CONFIGURATIONS = [
    {"criterion": criterion, "support": support}
    for criterion in ("eg", "ig", "pe", "novelty", "random")
    for support in ("neighbours", "all")
] + [
    {"criterion": "eg", "objective": "sequence", "horizon": 2},
    {"criterion": "eg", "objective": "sequence", "horizon": 2, "support": "all"},
    {"criterion": "eg", "gain_mode": "predictive"},
    {"criterion": "eg", "gain_mode": "predictive", "support": "all", "horizon": 1},
    {"criterion": "eg", "update": "transition", "horizon": 1},
]


@pytest.mark.parametrize("settings", CONFIGURATIONS, ids=lambda s: "-".join(map(str, s.values())))
@pytest.mark.parametrize("world", ["four_rooms", "action_noise_large"])
def test_the_sparse_path_makes_the_dense_paths_decisions_step_for_step(world, settings):
    runs = []
    for storage in ("dense", "sparse"):
        config = ExplorerConfig(**{"horizon": 2, **settings}, model_storage=storage, seed=4)
        explorer = Explorer(GridWorld.from_preset(world, seed=4), config)
        runs.append(explorer.run(150))
    dense, sparse = runs
    assert sparse.actions == dense.actions
    assert sparse.states == dense.states
    if settings.get("support", "neighbours") == "neighbours":
        # The same channels: the same decomposition. (Under ``all`` the merged outputs keep I and
        # every gain, but not how eq. (11) and eq. (12) split a gain.)
        np.testing.assert_array_equal(sparse.novelty, dense.novelty)
        np.testing.assert_array_equal(sparse.progress, dense.progress)


def test_auto_storage_is_dense_up_to_the_dense_limit_and_dense_is_refused_beyond():
    small = grid_shape(load_map("open_room"), ACTIONS)
    assert isinstance(forward_model(small, 0.01, "neighbours", "auto"), DirichletModel)
    side = int(MAX_DENSE_STATES**0.5) + 1
    big = grid_shape(parse_map(open_room_text(side), "big"), ACTIONS)
    assert isinstance(forward_model(big, 0.01, "neighbours", "auto"), SparseDirichletModel)
    with pytest.raises(ValueError, match="model_storage 'dense' .* use model_storage 'sparse'"):
        forward_model(big, 0.01, "neighbours", "dense")
