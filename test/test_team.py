"""A team of agents in one world: lockstep over one shared model, or independent models."""

from __future__ import annotations

import numpy as np
import pytest

from eg_ros.core.explorer import Explorer, ExplorerConfig, explore
from eg_ros.core.team import MAX_AGENTS, Team, explore_team
from eg_ros.core.world import GridWorld

NOISE = {"up": 0.3, "left": 0.2}


def world_of(seeds):
    """Agent k's world: the lava room with agent k's seed (its noise, start and resets)."""
    return lambda k: GridWorld.from_preset("lava_room", noise=NOISE, seed=seeds[k])


def configs(*pairs) -> list[ExplorerConfig]:
    return [
        ExplorerConfig(criterion=criterion, horizon=horizon, seed=seed, samples=5)
        for criterion, horizon, seed in pairs
    ]


def test_a_team_of_one_is_the_single_explorer():
    [config] = configs(("eg", 2, 3))
    team = explore_team(world_of([3]), [config], 60)
    alone = Explorer(world_of([3])(0), config)
    alone.run(60)
    assert team.agents[0].actions == alone.result.actions
    assert np.array_equal(team.models[0].counts, alone.model.counts)


def test_independent_agents_are_separate_runs_each_learning_its_own_data():
    team_configs = configs(("eg", 1, 1), ("ig", 1, 2), ("random", 1, 3))
    team = explore_team(world_of([1, 2, 3]), team_configs, 40, models="independent")
    for k, config in enumerate(team_configs):
        assert team.agents[k].actions == explore(world_of([1, 2, 3])(k), config, 40).actions
        assert team.models[k].counts.sum() == 40 * 5
    assert (team.visits == sum(a.visits for a in team.agents)).all()


def test_a_shared_model_learns_every_agents_steps_and_each_decision_sees_all_of_the_last():
    team = Team(world_of([1, 2, 3]), configs(("eg", 2, 1), ("eg", 1, 2), ("random", 1, 3)))
    seen = []
    for explorer in team.explorers:
        decide = explorer.decide

        def counted(decide=decide, explorer=explorer):
            seen.append((explorer.world.step_count, explorer.model.counts.sum()))
            return decide()

        explorer.decide = counted
    result = team.run(25)
    assert len(result.models) == 1 and result.models[0].counts.sum() == 3 * 25 * 5
    # Lockstep: at its step t every agent decides on all three agents' steps up to t - 1.
    assert seen == [(t, 3 * t * 5) for t in range(25) for _ in range(3)]
    # Sharing changes what the agents do: agent 0 alone decides otherwise.
    alone = explore(world_of([1])(0), configs(("eg", 2, 1))[0], 25)
    assert result.agents[0].actions != alone.actions


def test_a_team_is_refused_past_its_bounds_or_over_models_that_cannot_be_shared():
    with pytest.raises(ValueError, match="1 to 64 agents"):
        Team(world_of([0]), [])
    with pytest.raises(ValueError, match=f"1 to {MAX_AGENTS} agents"):
        Team(world_of([0] * 65), configs(*[("random", 1, 0)] * 65))
    with pytest.raises(ValueError, match="models 'pooled' must be one of shared, independent"):
        Team(world_of([0]), configs(("eg", 1, 0)), models="pooled")
    mixed = [ExplorerConfig(alpha=0.01), ExplorerConfig(alpha=0.1)]
    with pytest.raises(ValueError, match="the same alpha, support and model_storage"):
        Team(world_of([0, 1]), mixed)
    with pytest.raises(ValueError, match="the same world"):
        two_worlds = lambda k: GridWorld.from_preset(["lava_room", "open_room"][k])  # noqa: E731
        Team(two_worlds, configs(*[("eg", 1, 0)] * 2))
