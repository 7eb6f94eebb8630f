"""The exploration loop of Algorithm 1 (one long rollout), in process.

Per step: observe the state, get hypothetical experience for every candidate (oracle probe of the
world or the model's predictive), compute the criterion's gains, choose the best with a seeded
tie-break, execute, and update the model with one of three readings: the executed action's
try-outs of the decision's probe (``update='try_outs'``, Algorithm 1's m' of the chosen action,
literally), a fresh batch of as many try-outs drawn from a stream no decision saw
(``'fresh_try_outs'``: the decision's batch won the argmax, so it is a selected sample), or the
executed transition only (``'transition'``). Every criterion, random included, learns the same
number of observations a step under each. With the sequence
objective the explorer chooses a whole action sequence; ``sequence_execution='whole'`` executes all
of it before choosing again (a lava reset cuts it short), ``'first'`` executes its first action and
chooses again."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from functools import cached_property
from typing import Callable

import numpy as np

from eg_ros.settings import check, default

from .allocator import reuse_freed_memory
from .blahut_arimoto import PAPER_MAX_ITERATIONS
from .criteria import (
    CRITERION_TABLE,
    GainResult,
    GainSettings,
    WarmStarts,
    choose,
    compute_gains,
    draw_predictive,
)
from .forward_model import ForwardModel
from .models import forward_model
from .empowerment import model_landscape
from .rng import Stream, generator
from .world import Transition, World

#: The update readings under which an executed step teaches the model try-outs of its action.
TRY_OUT_UPDATES = ("try_outs", "fresh_try_outs")
#: The landscape is for display: the paper's budget per state, so that the flat channels of
#: unvisited states do not take the whole max_iterations.
LANDSCAPE_MAX_ITERATIONS = PAPER_MAX_ITERATIONS


@dataclass(frozen=True)
class ExplorerConfig:
    """Everything that decides a run besides the world. Gains in nats."""

    criterion: str = default("criterion")
    horizon: int = default("horizon")
    objective: str = default("objective")
    samples: int = default("samples")
    batches: int = default("batches")
    gain_mode: str = default("gain_mode")
    sequence_execution: str = default("sequence_execution")
    alpha: float = default("alpha")
    model_storage: str = default("model_storage")
    support: str = default("support")
    update: str = default("update")
    tolerance: float = default("tolerance")
    max_iterations: int = default("max_iterations")
    stopping: str = default("stopping")
    warm_start: bool = default("warm_start")
    tie_tolerance: float = default("tie_tolerance")
    tie_break: str = default("tie_break")
    seed: int = default("seed")

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            check(name, getattr(self, name))

    def gain_settings(self) -> GainSettings:
        """What a decision computes: built once per configuration, as validating it is not free
        at every step."""
        return self._gain_settings

    @cached_property
    def _gain_settings(self) -> GainSettings:
        return GainSettings(
            self.criterion,
            self.horizon,
            self.objective,
            self.samples,
            self.gain_mode,
            self.tolerance,
            self.max_iterations,
            self.stopping,
            self.tie_tolerance,
            batches=self.batches,
        )

    def to_dict(self) -> dict:
        return asdict(self)

    @property
    def learns_try_outs(self) -> bool:
        """Whether executed steps teach the model ``samples`` try-outs of the executed action (a
        try-out reading, where the explorer tries its actions out in the world: the oracle mode),
        whatever the criterion, so that every explorer of a comparison learns as much data;
        otherwise it learns the transition."""
        return self.update in TRY_OUT_UPDATES and self.gain_mode == "oracle"

    @property
    def needs_samples(self) -> bool:
        """Whether the criterion's gains need hypothetical try-outs (its CRITERION_TABLE entry)."""
        return CRITERION_TABLE[self.criterion].needs_samples


def plan_from_gains(
    config: ExplorerConfig, gains: np.ndarray, step: int, n_actions: int
) -> list[int]:
    """The actions to execute next, from the gains of the candidates chosen at ``step``."""
    return plan_of_choice(config, choice_at(config, gains, step), n_actions)


def choice_at(config: ExplorerConfig, gains: np.ndarray, step: int) -> int:
    """The candidate chosen at ``step``: the best gain, ties broken by the step's seeded draw or,
    with tie_break 'first', by action order."""
    if config.tie_break == "first":
        return int(np.flatnonzero(gains >= gains.max() - config.tie_tolerance)[0])
    return choose(
        gains, lambda: generator(config.seed, Stream.TIE_BREAK, step), config.tie_tolerance
    )


def plan_of_choice(config: ExplorerConfig, choice: int, n_actions: int) -> list[int]:
    """The actions to execute for candidate ``choice`` of a world of ``n_actions`` actions."""
    sequence = (
        config.gain_settings().candidates(n_actions)[choice]
        if config.objective == "sequence"
        else [choice]
    )
    if config.objective == "sequence" and config.sequence_execution == "first":
        sequence = sequence[:1]
    return [int(a) for a in sequence]


@dataclass(frozen=True)
class Move:
    """A decided action, the (n,) try-outs the model will learn of it (None: its transition), and
    the decision's gains where this step decided (None within a plan)."""

    action: int
    try_outs: np.ndarray | None
    gains: GainResult | None


@dataclass
class ExplorationResult:
    """What a run records. Arrays: visits (S,) steps started in each state; action_counts (A,);
    state_action_counts (S, A); states and actions (steps,) per step; novelty and progress (steps,)
    the eq. (11) and (12) terms of the chosen candidate's EG at each decision (NaN where no EG
    decision was made), nats; landscape (S,) nats or None."""

    config: dict
    world: str
    n_states: int
    steps: int = 0
    visits: np.ndarray = field(default=None)
    action_counts: np.ndarray = field(default=None)
    state_action_counts: np.ndarray = field(default=None)
    states: list = field(default_factory=list)
    actions: list = field(default_factory=list)
    novelty: list = field(default_factory=list)
    progress: list = field(default_factory=list)
    lava_entries: int = 0
    resets: int = 0
    #: EG decisions whose near-best set the bounds left open within max_iterations (candidates
    #: tied at the certified precision).
    unsettled: int = 0
    seconds: float = 0.0
    landscape: np.ndarray | None = None


class Explorer:
    """Runs Algorithm 1 over a world (any kind: :class:`.world.World`) with a forward model
    (:mod:`.models`), step by step."""

    def __init__(self, world: World, config: ExplorerConfig):
        reuse_freed_memory()  # a long loop of large temporaries: see eg_ros.core.allocator
        self.world, self.config = world, config
        self.settings = config.gain_settings()
        shape = world.shape
        self.settings.check_work(
            world.n_actions, shape.channel_states(config.support, config.horizon)
        )
        self.shape = shape
        self.model = forward_model(shape, config.alpha, config.support, config.model_storage)
        self.plan: list[int] = []
        self.last_choice = -1
        self.last_gains: GainResult | None = None
        self.warm_starts = WarmStarts()
        self.result = ExplorationResult(
            config.to_dict(),
            shape.name,
            world.n_states,
            visits=np.zeros(world.n_states, dtype=np.int64),
            action_counts=np.zeros(world.n_actions, dtype=np.int64),
            state_action_counts=np.zeros((world.n_states, world.n_actions), dtype=np.int64),
        )

    def hypothetical_samples(self, step: int) -> np.ndarray | None:
        """(C, n, L) experience for the candidates at the current state, or None if the criterion
        needs none."""
        settings = self.settings
        if not settings.needs_samples():
            return None
        if settings.gain_mode == "predictive":
            return draw_predictive(
                self.model,
                self.world.state,
                settings,
                generator(self.config.seed, Stream.PREDICTIVE, step),
            )
        if settings.objective == "sequence":
            return self.world.probe_sequences(settings.horizon, settings.draws)
        return self.world.probe(settings.draws)[:, :, None]

    def step(self) -> Transition:
        """Choose (if no plan is pending), execute and learn from one action."""
        move = self.decide()
        transition = self.execute(move)
        self.learn(move, transition)
        return transition

    def decide(self) -> "Move":
        """The next action: the plan's next, or a new decision's first at the current state (on
        the model as it is now)."""
        world, step = self.world, self.world.step_count
        state = world.state
        samples = None
        decided = not self.plan
        if decided:
            samples = self.hypothetical_samples(step)
            warm = (
                self.warm_starts.get(state, self.settings.horizon)
                if self.config.warm_start
                else None
            )
            self.last_gains = compute_gains(self.model, state, self.settings, samples, warm)
            self.result.unsettled += int(
                self.settings.stopping == "gap" and not self.last_gains.certified
            )
            self.warm_starts.put(state, self.settings.horizon, self.last_gains)
            self.last_choice = choice_at(self.config, self.last_gains.gains, step)
            self.plan = plan_of_choice(self.config, self.last_choice, world.n_actions)
        action = self.plan.pop(0)
        try_outs = self.update_batch(action, samples) if self.config.learns_try_outs else None
        return Move(action, try_outs, self.last_gains if decided else None)

    def execute(self, move: "Move") -> Transition:
        """Execute a decided move in the world."""
        transition = self.world.step(move.action)
        if transition.reset_to >= 0:
            self.plan.clear()
        return transition

    def learn(self, move: "Move", transition: Transition) -> None:
        """Teach the model the executed ``move`` and record it."""
        learn(self.model, transition, move.try_outs)
        self._record(transition, move.gains)

    def update_batch(self, action: int, samples: np.ndarray | None) -> np.ndarray:
        """(n,) try-outs of ``action`` from the current state that the model learns: a fresh batch
        from the update stream (``fresh_try_outs``: no decision saw it), or the world's probe of n
        at this step (``try_outs``), which is the decision's own probe when that drew n (K = 1,
        ``samples`` given), so it is reused."""
        n = self.settings.samples
        if self.config.update == "fresh_try_outs":
            return self.world.try_outs(action, n)
        reuse = (
            samples is not None
            and self.config.objective == "action"
            and self.settings.batches == 1
        )
        return samples[action, :, 0] if reuse else self.world.probe(n)[action]

    def _record(self, transition: Transition, gains: GainResult | None) -> None:
        result = self.result
        parts = gains.decomposition([self.last_choice]) if gains is not None else None
        if parts is not None:
            result.novelty.append(float(parts.novelty[0]))
            result.progress.append(float(parts.progress[0]))
        else:
            result.novelty.append(float("nan"))
            result.progress.append(float("nan"))
        result.steps += 1
        result.visits[transition.state] += 1
        result.action_counts[transition.action] += 1
        result.state_action_counts[transition.state, transition.action] += 1
        result.states.append(transition.state)
        result.actions.append(transition.action)
        result.lava_entries += self.shape.trap_entries(transition.state, transition.next_state)
        result.resets += int(transition.reset_to >= 0)

    def run(
        self,
        steps: int,
        landscape: bool = False,
        progress: Callable[[int, int], None] | None = None,
    ) -> ExplorationResult:
        """Run ``steps`` steps; ``landscape`` adds the empowerment of every state under the final
        model."""
        check("steps", steps)
        started = time.perf_counter()
        for done in range(1, int(steps) + 1):
            self.step()
            if progress is not None:
                progress(done, int(steps))
        if landscape:
            self.result.landscape = model_landscape(
                self.model,
                self.config.horizon,
                self.config.tolerance,
                min(self.config.max_iterations, LANDSCAPE_MAX_ITERATIONS),
                stopping=self.config.stopping,
            ).capacity
        self.result.seconds += time.perf_counter() - started
        return self.result


def learn(
    model: ForwardModel, transition: Transition, try_outs: np.ndarray | None = None
) -> None:
    """Teach ``model`` one executed step: its transition, or the (n,) next states of its
    try-outs."""
    if try_outs is None:
        model.update(transition.state, transition.action, transition.next_state)
    else:
        model.update_many(transition.state, transition.action, try_outs)


def explore(
    world: World,
    config: ExplorerConfig,
    steps: int = 50_000,
    landscape: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> ExplorationResult:
    """One run of Algorithm 1: ``steps`` steps of ``config`` in ``world`` (50,000 as in the
    paper)."""
    return Explorer(world, config).run(steps, landscape, progress)
