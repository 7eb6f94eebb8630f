"""Empowerment in deterministic worlds is ln of the number of cells reachable in T steps."""

import numpy as np
import pytest

from eg_ros.core.channel import (
    ChannelTooLargeError,
    channel_bytes,
    check_channel_fits,
    compose_channels,
    RowChanges,
)
from eg_ros.core.empowerment import empowerment, empowerment_landscape
from eg_ros.core.world import GridWorld

import reference_impl


def reachable(world: GridWorld, state: int, horizon: int) -> int:
    cells = {state}
    for _ in range(horizon):
        cells = {int(world.next_state_table[c, a]) for c in cells for a in range(5)}
    return len(cells)


@pytest.mark.parametrize(
    "horizon, corner, edge, centre", [(1, 3, 4, 5), (2, 6, 9, 13), (3, 10, 16, 25)]
)
def test_open_room_empowerment_is_ln_reachable_cells(horizon, corner, edge, centre):
    world = GridWorld.from_preset("open_room")
    transitions = world.transition_matrices()
    for (x, y), count in [((1, 1), corner), ((5, 1), edge), ((5, 5), centre)]:
        state = world.grid.state_of(x, y)
        assert reachable(world, state, horizon) == count
        result = empowerment(transitions, state, horizon)
        assert result.capacity[0] == pytest.approx(np.log(count), abs=1e-10)


def test_walled_and_lava_worlds_match_reachable_counts():
    for name in ("four_rooms", "two_rooms", "lava_room"):
        world = GridWorld.from_preset(name)
        landscape = empowerment_landscape(world.transition_matrices(), 2)
        expected = [np.log(reachable(world, s, 2)) for s in range(world.n_states)]
        assert np.allclose(landscape.capacity, expected, atol=1e-9)
        assert np.allclose(landscape.capacity[world.grid.lava], 0.0, atol=1e-12)


def test_fast_channel_equals_the_sequence_by_sequence_reference():
    rng = np.random.default_rng(0)
    counts = rng.integers(0, 3, size=(5, 6, 6)).astype(float)
    mean = (counts + 0.01) / (counts.sum(axis=2, keepdims=True) + 0.06)
    for horizon in (1, 2, 3):
        assert np.allclose(
            compose_channels(mean, 2, horizon, 1)[0],
            reference_impl.channel_of(counts, np.full(counts.shape[1:], 0.01), 2, horizon),
            atol=1e-14,
        )


def test_row_changes_equal_composing_the_changed_model():
    rng = np.random.default_rng(1)
    mean = rng.dirichlet(np.ones(6), size=(5, 6))
    new_rows = rng.dirichlet(np.ones(6), size=3)
    changes = RowChanges(
        np.array([0, 0, 1]),
        np.array([2, 4, 2]),
        np.array([1, 3, 1]),
        new_rows - mean[[1, 3, 1], [2, 4, 2]],
    )
    channels = compose_channels(mean, 2, 3, 3, changes)
    for candidate in range(3):
        changed = mean.copy()
        for j in np.flatnonzero(changes.candidate == candidate):
            changed[changes.action[j], changes.state[j]] = new_rows[j]
        assert np.allclose(channels[candidate], compose_channels(changed, 2, 3, 1)[0], atol=1e-14)


def test_a_horizon_too_large_for_memory_is_refused_with_the_size():
    with pytest.raises(
        ChannelTooLargeError, match=r"horizon 12 needs .* GiB, more than the 2.00 GiB allowed"
    ):
        check_channel_fits(5, 81, 12)
    assert channel_bytes(5, 81, 3) == 3 * 8 * 125 * 81
    with pytest.raises(ValueError, match="horizon = 0"):
        check_channel_fits(5, 81, 0)


def test_candidates_with_their_own_start_states_equal_composing_each_alone():
    rng = np.random.default_rng(2)
    counts = rng.integers(0, 4, size=(5, 7, 7)).astype(float) * (rng.random((5, 7, 7)) < 0.3)
    mean = (counts + 0.01) / (counts.sum(axis=2, keepdims=True) + 0.07)
    starts = np.array([0, 3, 3, 6])
    for horizon in (1, 2, 4):
        together = compose_channels(mean, starts, horizon, len(starts))
        for c, start in enumerate(starts):
            assert np.array_equal(together[c], compose_channels(mean, int(start), horizon, 1)[0])


def learnt_model(world: GridWorld, storage: str, steps: int, seed: int):
    """A neighbours-support model of ``world`` taught ``steps`` random transitions."""
    from eg_ros.core.models import forward_model

    model = forward_model(world.shape, 0.01, "neighbours", storage)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        transition = world.step(int(rng.integers(5)))
        model.update(transition.state, transition.action, transition.next_state)
    return model


@pytest.mark.parametrize("horizon", [1, 2, 3])
def test_channels_on_the_cells_within_reach_give_the_capacities_of_those_on_every_state(horizon):
    from eg_ros.core.blahut_arimoto import blahut_arimoto
    from eg_ros.core.channel import batched_channels, local_channels

    world = GridWorld.from_preset("lava_room", noise={"up": 0.2, "left": 0.1}, seed=4)
    model = learnt_model(world, "dense", 600, 4)
    local, every = (
        np.concatenate([blahut_arimoto(c, 1e-9, 2000).capacity for c in channels])
        for channels in (
            local_channels(model.mean(), horizon, lambda s: model.local_states(s, horizon)),
            batched_channels(model.mean(), horizon, 1 << 30),
        )
    )
    assert np.allclose(local, every, atol=1e-12)


def test_the_exact_landscape_of_a_room_too_large_for_every_state_is_ln_reachable_cells():
    from eg_ros.core.gridmap import open_room_text, parse_map
    from eg_ros.core.work_bounds import fits_every_state

    world = GridWorld(parse_map(open_room_text(41)))
    assert not fits_every_state(world.n_states, 5, 2)  # composed on the cells each reaches
    landscape = empowerment_landscape(world.transition_matrices(), 2).capacity
    expected = [np.log(reachable(world, s, 2)) for s in range(world.n_states)]
    assert np.allclose(landscape, expected, atol=1e-9)


@pytest.mark.parametrize("storage", ["dense", "sparse"])
def test_a_landscape_of_1500_states_at_horizon_2_is_within_its_bound(storage):
    from eg_ros.core.empowerment import model_landscape
    from eg_ros.core.gridmap import open_room_text, parse_map

    world = GridWorld(parse_map(open_room_text(41)), seed=2)
    assert world.n_states >= 1500
    model = learnt_model(world, storage, 300, 2)
    # A channel at T = 2 reaches the 13 cells of a diamond, not every state.
    assert model.landscape_outputs(2) == 13
    landscape = model_landscape(model, 2).capacity
    assert landscape.shape == (world.n_states,) and np.isfinite(landscape).all()
