"""Maps, noise models, lava and seeding of the grid world."""

import numpy as np
import pytest

from eg_ros.core.gridmap import MapError, open_room_text, parse_map, with_start
from eg_ros.core.map_loader import builtin_map_names, load_map
from eg_ros.core.world import ACTIONS, WORLD_PRESETS, GridWorld, action_sequences, noise_matrix


def test_map_parses_cells_start_and_lava():
    grid = parse_map("#####\n#S.L#\n#...#\n#####\n", name="tiny")
    assert grid.n_states == 6
    assert tuple(grid.cells[grid.start]) == (1, 1)
    assert [tuple(c) for c in grid.cells[grid.lava]] == [(3, 1)]
    assert grid.state_of(2, 2) == 4


def test_comments_and_blank_lines_are_ignored():
    grid = parse_map("; a comment\n\n###\n#.#\n###\n")
    assert grid.n_states == 1 and grid.start is None


@pytest.mark.parametrize(
    "text, message",
    [
        ("####\n#..#\n#.#\n####\n", "ragged row of length 3, expected 4"),
        ("####\n#.x#\n####\n", "unknown character 'x'"),
        ("####\n####\n", "no free cell"),
        ("", "has no rows"),
        ("###\n#L#\n###\n", "only lava"),
        ("#.##\n#..#\n####\n", "free cell '.' on the border"),
        ("#####\n#S.S#\n#####\n", "second start cell"),
    ],
)
def test_malformed_maps_are_refused_naming_the_problem(text, message):
    with pytest.raises(MapError, match=message):
        parse_map(text, name="bad")


def test_maps_over_the_size_limit_are_refused():
    text = open_room_text(12)
    with pytest.raises(MapError, match="144 free cells, more than max_free_cells = 143"):
        parse_map(text, max_free_cells=143)
    assert parse_map(text, max_free_cells=144).n_states == 144


def test_start_in_a_wall_or_in_lava_is_refused():
    grid = load_map("lava_room")
    with pytest.raises(MapError, match="inside a wall"):
        with_start(grid, 0, 0)
    x, y = grid.cells[grid.lava][0]
    with pytest.raises(MapError, match="is a lava cell"):
        with_start(grid, int(x), int(y))
    assert with_start(grid, 1, 1).start == grid.state_of(1, 1)


def test_unknown_map_names_the_choices():
    with pytest.raises(MapError, match="built-in maps: .*open_room"):
        load_map("atlantis")


def test_every_builtin_map_and_world_loads(tmp_path):
    assert {"open_room", "two_rooms", "four_rooms", "lava_room"} <= set(builtin_map_names())
    for name in WORLD_PRESETS:
        world = GridWorld.from_preset(name)
        assert world.n_states > 0
    path = tmp_path / "mine.txt"
    path.write_text("####\n#S.#\n####\n")
    assert GridWorld.from_preset(str(path)).n_states == 2


def test_walls_leave_the_agent_in_place():
    world = GridWorld.from_preset("open_room")
    corner = world.grid.state_of(1, 1)
    table = world.next_state_table
    assert table[corner, ACTIONS.index("left")] == corner
    assert table[corner, ACTIONS.index("up")] == corner
    assert table[corner, ACTIONS.index("right")] == world.grid.state_of(2, 1)
    assert table[corner, ACTIONS.index("down")] == world.grid.state_of(1, 2)
    assert table[corner, ACTIONS.index("stay")] == corner


def test_a_noiseless_world_without_lava_steps_and_probes_by_its_table_alone():
    # Such a world draws nothing (it skips building generators); its moves are the deterministic
    # table's.
    for seed in (0, 7):
        world = GridWorld.from_preset("four_rooms", seed=seed)
        table, actions = world.next_state_table, np.random.default_rng(seed).integers(
            0, 5, size=300
        )
        for action in actions:
            state = world.state
            assert (world.probe(3) == table[state][:, None]).all()
            visited = world.probe_sequences(2, 2)
            first = table[state][action_sequences(2)[:, 0]]
            assert (visited[:, :, 0] == first[:, None]).all()
            assert (visited[:, :, 1] == table[first, action_sequences(2)[:, 1]][:, None]).all()
            transition = world.step(int(action))
            assert (transition.next_state, transition.reset_to) == (table[state, action], -1)


def test_paper_noise_presets():
    grid = load_map("open_room")
    for preset, p_a in [("action_small", 0.05), ("action_medium", 0.1), ("action_large", 0.2)]:
        noise = noise_matrix(grid, preset)
        assert np.allclose(noise[:, ACTIONS.index("up")], p_a)
        assert np.allclose(noise[:, ACTIONS.index("left")], 2 * p_a)
        assert np.allclose(noise[:, [1, 3, 4]], 0.0)
    noise = noise_matrix(grid, "state_dependent")
    by_column = {int(x): noise[grid.cells[:, 0] == x, 0][0] for x in np.unique(grid.cells[:, 0])}
    assert all(by_column[x] == 0.0 for x in range(1, 6))  # columns 1..5: left half and centre line
    assert np.allclose([by_column[x] for x in range(6, 10)], [0.1, 0.2, 0.3, 0.4])


@pytest.mark.parametrize(
    "noise, message",
    [
        ({"up": 1.5}, "is not a probability"),
        ({"up": -0.1}, "is not a probability"),
        ({"jump": 0.1}, "unknown action 'jump'"),
        ("thunder", "unknown noise preset 'thunder'"),
    ],
)
def test_bad_noise_is_refused(noise, message):
    with pytest.raises(ValueError, match=message):
        noise_matrix(load_map("open_room"), noise)


def test_noise_produces_the_configured_frequencies():
    # p = 0.3 replacement on "up": the intended move happens with 1 - p + p/5 = 0.76, each other
    # move with p/5 = 0.06. 20,000 samples: a 5-sigma band is about +-0.015 on 0.76.
    world = GridWorld.from_preset("open_room", noise={"up": 0.3}, seed=4)
    world.restore(world.grid.state_of(5, 5), 0)
    n = 20_000
    samples = world.probe(n)[ACTIONS.index("up")]
    frequencies = {
        name: np.mean(samples == world.next_state_table[world.state, a])
        for a, name in enumerate(ACTIONS)
    }
    sigma = np.sqrt(0.76 * 0.24 / n)
    assert abs(frequencies["up"] - 0.76) < 5 * sigma
    for name in ("left", "right", "down", "stay"):
        assert abs(frequencies[name] - 0.06) < 5 * np.sqrt(0.06 * 0.94 / n)
    assert np.allclose(world.transition_matrices()[ACTIONS.index("up"), world.state].max(), 0.76)


def test_lava_is_absorbing_and_the_reset_is_reported_not_observed():
    world = GridWorld.from_preset("lava_room", lava_reset_after=2, seed=1)
    lava_cell = int(np.flatnonzero(world.grid.lava)[0])
    assert np.all(world.next_state_table[lava_cell] == lava_cell)
    x, y = world.grid.cells[lava_cell]
    world.restore(world.grid.state_of(int(x), int(y) - 1), 0)  # the cell above the lava
    entering = world.step("down")
    assert entering.next_state == lava_cell and entering.reset_to == -1
    first = world.step("left")  # one action inside: still stuck
    assert (first.state, first.next_state, first.reset_to) == (lava_cell, lava_cell, -1)
    second = world.step("up")  # the second: reset afterwards
    assert (second.state, second.next_state) == (lava_cell, lava_cell)
    assert second.reset_to >= 0 and not world.grid.lava[second.reset_to]
    assert world.state == second.reset_to


def test_same_seed_same_world_and_restore_continues_exactly():
    a = GridWorld.from_preset("action_noise_large", seed=9)
    b = GridWorld.from_preset("action_noise_large", seed=9)
    moves = [a.step(k % 5) for k in range(200)]
    assert moves == [b.step(k % 5) for k in range(200)]
    c = GridWorld.from_preset("action_noise_large", seed=9)
    c.restore(moves[99].state_after, 100)
    assert [c.step(k % 5) for k in range(100, 200)] == moves[100:]
    d = GridWorld.from_preset("action_noise_large", seed=10)
    assert [d.step(k % 5) for k in range(200)] != moves


def test_action_sequences_order_matches_the_channel_rows():
    sequences = action_sequences(2)
    assert sequences.shape == (25, 2)
    assert list(sequences[1]) == [1, 0] and list(sequences[5]) == [0, 1]
    with pytest.raises(ValueError, match="horizon = 0"):
        action_sequences(0)


def test_bad_world_arguments_are_refused():
    with pytest.raises(ValueError, match="lava_reset_after = -1"):
        GridWorld.from_preset("lava_room", lava_reset_after=-1)
    with pytest.raises(ValueError, match="seed = -3"):
        GridWorld.from_preset("open_room", seed=-3)
    with pytest.raises(ValueError, match="unknown action 'fly'"):
        GridWorld.from_preset("open_room").step("fly")


def test_a_world_resumes_after_its_recorded_steps_exactly_as_if_it_had_run_on():
    uninterrupted = GridWorld.from_preset("lava_room", seed=3, lava_reset_after=2)
    actions = [int(a) for a in np.random.default_rng(0).integers(0, 5, size=600)]
    history = [uninterrupted.step(a) for a in actions]
    lava = uninterrupted.grid.lava
    # Cut right after an entry into lava, where the time spent inside decides the next reset.
    cut = next(
        k + 1
        for k, t in enumerate(history)
        if lava[t.next_state] and not lava[t.state] and t.reset_to < 0
    )
    resumed = GridWorld.from_preset("lava_room", seed=3, lava_reset_after=2)
    resumed.resume(history[:cut])
    assert [resumed.step(a) for a in actions[cut:]] == history[cut:]
    broken = history[:10] + history[11:]
    with pytest.raises(ValueError, match="does not follow step 9"):
        GridWorld.from_preset("lava_room", seed=3).resume(broken)


def test_the_trap_rule_counts_the_steps_inside_and_resets_at_the_bound():
    from eg_ros.core.world import trap_clock

    # Into the trap (count 0), two steps inside (1, 2): the second reaches reset_after = 2.
    assert trap_clock(7, from_trap=False, into_trap=True, reset_after=2) == (0, False)
    assert trap_clock(0, from_trap=True, into_trap=True, reset_after=2) == (1, False)
    assert trap_clock(1, from_trap=True, into_trap=True, reset_after=2) == (0, True)
    # A step outside leaves the count; reset_after 0 resets on entry.
    assert trap_clock(3, from_trap=False, into_trap=False, reset_after=2) == (3, False)
    assert trap_clock(0, from_trap=False, into_trap=True, reset_after=0) == (0, True)
