"""A team of agents exploring one world, stepped in a fixed order, learning one shared model (or,
as the control, one model each).

Each agent has a world of its own: its own state, step counter and seed (so its own noise, probes
and tie-breaks), with the world's dynamics; agents never block or meet each other. A team step is
lockstep: every agent decides on the posterior that holds every agent's transitions up to the
step before, then every agent executes, then the model learns each agent's step in agent order."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .explorer import ExplorationResult, Explorer, ExplorerConfig
from .forward_model import ForwardModel
from .world import World

#: How agents learn: one posterior for the team, or one each (the control).
MODELS = ("shared", "independent")
#: The most agents of one team: a bound on the work a team step sizes.
MAX_AGENTS = 64


@dataclass
class TeamResult:
    """Each agent's ExplorationResult (its own visits, actions, ...), the team's (S,) visits,
    and the model(s): one shared, or one per agent."""

    agents: list[ExplorationResult]
    visits: np.ndarray
    models: list[ForwardModel]


class Team:
    """N explorers in N copies of one world (``world_of(agent)`` builds agent k's, seeded as that
    agent's configuration says), stepped in lockstep over a shared model or independent ones."""

    def __init__(
        self,
        world_of: Callable[[int], World],
        configs: list[ExplorerConfig],
        models: str = "shared",
    ):
        if models not in MODELS:
            raise ValueError(f"models {models!r} must be one of {', '.join(MODELS)}")
        if not 1 <= len(configs) <= MAX_AGENTS:
            raise ValueError(
                f"a team has 1 to {MAX_AGENTS} agents, got {len(configs)}; give fewer configs"
            )
        self.explorers = [Explorer(world_of(k), config) for k, config in enumerate(configs)]
        shapes = {explorer.world.shape.digest() for explorer in self.explorers}
        if len(shapes) != 1:
            raise ValueError("every agent of a team must explore the same world (shapes differ)")
        self.shared = models == "shared"
        if self.shared:
            first = self.explorers[0]
            if len({(c.alpha, c.support, c.model_storage) for c in configs}) != 1:
                raise ValueError(
                    "agents sharing one model need the same alpha, support and model_storage"
                )
            for explorer in self.explorers[1:]:
                explorer.model = first.model

    def step(self) -> None:
        """One team step: every agent decides, then executes, then the model(s) learn."""
        moves = [explorer.decide() for explorer in self.explorers]
        transitions = [explorer.execute(move) for explorer, move in zip(self.explorers, moves)]
        for explorer, move, transition in zip(self.explorers, moves, transitions):
            explorer.learn(move, transition)

    def run(self, steps: int) -> TeamResult:
        """``steps`` team steps (each agent takes ``steps`` steps)."""
        for _ in range(int(steps)):
            self.step()
        return self.result()

    def result(self) -> TeamResult:
        agents = [explorer.result for explorer in self.explorers]
        models = [self.explorers[0].model] if self.shared else [e.model for e in self.explorers]
        return TeamResult(agents, np.sum([a.visits for a in agents], axis=0), models)


def explore_team(
    world_of: Callable[[int], World],
    configs: list[ExplorerConfig],
    steps: int,
    models: str = "shared",
) -> TeamResult:
    """A team run: ``steps`` lockstep steps of the agents of ``configs`` (one world each, from
    ``world_of(agent index)``) over one shared model or independent ones."""
    return Team(world_of, configs, models).run(steps)
