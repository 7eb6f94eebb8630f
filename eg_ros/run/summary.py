"""summary.json of a run, typed: what the run did, how long it took, what each measure came to."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class RunTiming:
    """How long the run took (s) and how fast it went; ``step_ms`` the explorer's per-step latency
    (``p50``, ``p99``, ``max``, ms) since its last start."""

    domain_id: int
    seconds_total: float
    #: From the nodes' launch to the explorer's last step: their start-up is in it.
    seconds_exploring: float
    steps_per_second: float
    #: The explorer's own rate from its first step (since its last start, if it was respawned):
    #: the graph's per-step cost with no process start-up in it.
    explorer_steps_per_second: float
    step_ms: dict[str, float]


@dataclass
class RunSummary:
    """A run's summary: its steps, world and explorer, the counts its records agree on, timing,
    each node's respawns (after a death) and restarts (unreachable to newcomers), the model's
    learning curve where the world's table is known, each optional measure's outcome ('written',
    'not made: ...', 'failed: ...') and, with --compare-core, whether the core decided alike."""

    steps: int
    world: str
    criterion: str
    horizon: int
    objective: str
    seed: int
    lava_entries: int
    resets: int
    states_visited: int
    n_states: int
    model_transitions: int
    model_observations: int
    recorded_transitions: int
    timing: RunTiming
    respawns: dict[str, int]
    restarts: dict[str, int]
    learning: dict | None = None
    measures: dict[str, str] = field(default_factory=dict)
    graph_equals_core: bool | None = None
    core_seconds: float | None = None

    def as_json(self) -> dict:
        """The summary.json object: the timing's entries at the top level, as the file has always
        had them, and the core comparison only where it ran."""
        values = asdict(self)
        values.update(values.pop("timing"))
        for name in ("graph_equals_core", "core_seconds"):
            if values[name] is None:
                del values[name]
        return values
