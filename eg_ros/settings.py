"""Every setting of eg_ros, defined once: type, default, range, description and whether it is live.

The core's dataclasses take their defaults and their checks from here, the nodes declare their
parameters from here (`eg_ros.nodes.parameters`), `run_experiment.py` builds its options from here,
and docs/PARAMETERS.md is generated from here (`python3 -m eg_ros.parameters_doc`).
`test/test_settings.py` fails if any of them disagree. Pure Python, no ROS import: the core uses it
too.

Kept outside ``eg_ros.core`` on purpose: every run's cache key holds its full configuration, so a
default changed here changes the keys of exactly the runs that use it, and editing a description
keeps them all."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Union

Value = Union[bool, int, float, str]

CRITERIA = ("eg", "ig", "pe", "novelty", "random")
OBJECTIVES = ("action", "sequence")
GAIN_MODES = ("oracle", "predictive")
SEQUENCE_EXECUTIONS = ("whole", "first")
SUPPORTS = ("all", "neighbours")
UPDATES = ("transition", "try_outs", "fresh_try_outs")
STOPPING_RULES = ("gap", "change")
UNITS = ("nats", "bits")
TIE_BREAKS = ("draw", "first")
MODEL_STORAGES = ("auto", "dense", "sparse")
#: Most hypothetical samples per candidate a request may ask for, from the world or from the model.
MAX_SAMPLES = 10_000
#: The most action sequences anything enumerates (A**T): the candidates of the sequence objective,
#: the rows of a T-step channel (eg_ros.core.work_bounds holds the other work bounds).
MAX_SEQUENCES = 1 << 22
#: The longest horizon: beyond it even a world of two actions has more than MAX_SEQUENCES
#: sequences (a world of more actions meets the sequence and channel bounds sooner).
MAX_HORIZON = MAX_SEQUENCES.bit_length() - 1


@dataclass(frozen=True)
class Setting:
    """One setting. ``low``/``high`` bound it inclusively; ``positive`` asks for a finite value >
    0. ``live``: a running node takes a change at its next decision or request; otherwise it is
    read-only."""

    name: str
    default: Value
    description: str
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None
    positive: bool = False
    live: bool = False
    unit: str = ""

    @property
    def type(self) -> type:
        return type(self.default)

    def rule(self) -> str:
        """The allowed values in words, e.g. 'a whole number from 1 to 10000'."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        kind = {bool: "true or false", int: "a whole number", float: "a number", str: "text"}[
            self.type
        ]
        if self.positive:
            return f"{kind} > 0"
        if self.low is not None and self.high is not None:
            return f"{kind} from {self.low:g} to {self.high:g}"
        if self.low is not None:
            return f"{kind} >= {self.low:g}"
        return kind

    def check(self, value) -> Value:
        """``value`` converted to the setting's type; ValueError naming the setting and what it
        must be."""
        if self.choices:
            if value not in self.choices:
                raise ValueError(
                    f"unknown {self.name} '{value}'; use one of {', '.join(self.choices)}"
                )
            return value
        kind = self.type
        if kind is bool or isinstance(value, bool):
            if not isinstance(value, bool) or kind is not bool:
                raise ValueError(f"{self.name} = {value!r} must be {self.rule()}")
            return value
        if kind is str:
            if not isinstance(value, str):
                raise ValueError(f"{self.name} = {value!r} must be text")
            return value
        # Finite: an infinite tolerance or timeout is no setting (a hostile value's favourite).
        if not isinstance(value, numbers.Real) or not math.isfinite(value) or (
            kind is int and int(value) != value
        ):
            raise ValueError(f"{self.name} = {value!r} must be {self.rule()}")
        value = kind(value)
        if (
            (self.positive and not (value > 0 and math.isfinite(value)))
            or (self.low is not None and not value >= self.low)
            or (self.high is not None and not value <= self.high)
        ):
            raise ValueError(f"{self.name} = {value} must be {self.rule()}")
        return value


def _settings(*settings: Setting) -> dict[str, Setting]:
    return {setting.name: setting for setting in settings}


SETTINGS: dict[str, Setting] = _settings(
    # -- the world (gridworld)
    # ------------------------------------------------------------------------
    Setting(
        "world",
        "open_room",
        "a built-in world (run_experiment.py --help), a text map, a map_server .yaml or"
        " gymnasium:<env id>",
    ),
    Setting(
        "world_options",
        "",
        "JSON: the make keyword arguments of a world gymnasium:<env id>, e.g."
        ' {"map_name": "8x8"}',
    ),
    Setting(
        "cell_size",
        0.5,
        "cell side for a map_server map; a multiple of its resolution",
        positive=True,
        unit="m",
    ),
    Setting("max_free_cells", 100_000, "largest number of free cells a world may have", low=1),
    Setting(
        "map_topic",
        "",
        "latched OccupancyGrid topic to take the world from ('' = world)",
    ),
    Setting(
        "occupied_thresh",
        0.65,
        "a live map's cell is occupied above this probability",
        low=0,
        high=1,
    ),
    Setting(
        "free_thresh",
        0.196,
        "a live map's cell is free below this probability",
        low=0,
        high=1,
    ),
    Setting(
        "noise",
        "",
        "'' (the world's own), a preset, or JSON per-action probabilities p_a; an action is"
        " replaced w.p. p_a by one drawn from all five (itself included), so another is taken"
        " w.p. 4/5 p_a",
    ),
    Setting("lava_reset_after", 1, "actions inside lava before a reset to a random cell", low=0),
    Setting("seed", 0, "seed of every random draw of the run", low=0),
    # -- the explorer's choice (Algorithm 1)
    # ----------------------------------------------------------
    Setting("criterion", "eg", "exploration criterion", choices=CRITERIA, live=True),
    Setting(
        "horizon",
        3,
        "empowerment horizon T (and the sequence objective's length)",
        low=1,
        high=MAX_HORIZON,
        live=True,
        unit="steps",
    ),
    Setting(
        "objective",
        "action",
        "choose single actions, or sequences of T (Appendix B)",
        choices=OBJECTIVES,
        live=True,
    ),
    Setting(
        "samples",
        10,
        "try-outs (hypothetical samples) per candidate",
        low=1,
        high=MAX_SAMPLES,
        live=True,
    ),
    Setting(
        "batches",
        1,
        "independent batches of samples per candidate; their gains are averaged",
        low=1,
        high=64,
        live=True,
    ),
    Setting(
        "gain_mode",
        "oracle",
        "samples from the world, or the model's predictive",
        choices=GAIN_MODES,
        live=True,
    ),
    Setting(
        "sequence_execution",
        "whole",
        "execute the whole chosen sequence, or its first action",
        choices=SEQUENCE_EXECUTIONS,
        live=True,
    ),
    # The fidelity study (scripts/study_fidelity.py, reports/fidelity/REPORT.md) settles these two
    # defaults: the reading of the paper that reproduces the most claims across room sizes and
    # seeds.
    Setting(
        "update",
        "fresh_try_outs",
        "a step teaches the model its transition, the decision's try-outs of its action"
        " (Algorithm 1 read literally: a selected sample), or as many fresh ones",
        choices=UPDATES,
        live=True,
    ),
    Setting(
        "support",
        "neighbours",
        "next states a row may reach: all, or the local successors (a grid: the cell and its"
        " neighbours)",
        choices=SUPPORTS,
    ),
    Setting(
        "tie_tolerance",
        1e-8,
        "gains this close to the best tie (seeded draw)",
        low=0,
        live=True,
        unit="nats",
    ),
    Setting(
        "tie_break",
        "draw",
        "among tied gains: a seeded draw, or the first in action order",
        choices=TIE_BREAKS,
        live=True,
    ),
    Setting("steps", 50_000, "steps to execute", low=0),
    # -- the model and Blahut-Arimoto
    # -----------------------------------------------------------------
    Setting("alpha", 0.01, "Dirichlet prior concentration", positive=True),
    Setting(
        "model_storage",
        "auto",
        "counts in one (A, S, S) array, or per visited (s, a); auto: dense to 4096 states",
        choices=MODEL_STORAGES,
    ),
    Setting(
        "tolerance",
        1e-10,
        "Blahut-Arimoto tolerance (gap or change)",
        positive=True,
        live=True,
        unit="nats",
    ),
    Setting(
        "max_iterations",
        10_000,
        "Blahut-Arimoto iterations per channel, at most (fewer on channels so large that the"
        " certified rule's work budget binds: T = 5)",
        low=1,
        live=True,
    ),
    Setting(
        "stopping",
        "gap",
        "stop BA on a certified gap, or on the paper's change rule",
        choices=STOPPING_RULES,
        live=True,
    ),
    Setting(
        "warm_start", True, "start Blahut-Arimoto from the source of the last request at the state"
    ),
    Setting(
        "report_tolerance",
        1e-6,
        "precision of the reported empowerment E^T(s)",
        positive=True,
        unit="nats",
    ),
    Setting(
        "max_channel_bytes",
        2 << 30,
        "largest composed channel an eg request may build",
        positive=True,
        unit="bytes",
    ),
    # -- the nodes
    # ------------------------------------------------------------------------------------
    Setting("world_record", "", "SQLite record of every step ('' = none); a restart resumes it"),
    Setting(
        "model_record", "", "SQLite record of every transition ('' = none); a restart replays it"
    ),
    Setting(
        "wait_timeout",
        10.0,
        "a gains request's wait for its transitions",
        positive=True,
        live=True,
        unit="s",
    ),
    Setting("units", "nats", "units of empowerment in answers", choices=UNITS, live=True),
    Setting(
        "anticipate",
        True,
        "compute a decision's gains once its transition and probe arrive, before the request",
        live=True,
    ),
    Setting(
        "landscape_horizon", 1, "horizon of the landscape", low=1, high=MAX_HORIZON, live=True
    ),
    Setting(
        "landscape_every",
        0,
        "publish the landscape every N updates (0: on request)",
        low=0,
        live=True,
    ),
    Setting(
        "exit_when_done",
        False,
        "end the explorer's process after its last step (a launch file then shuts the graph down)",
    ),
    Setting("progress_every", 100, "steps between progress messages", low=1, live=True),
    Setting(
        "service_timeout",
        30.0,
        "one attempt's wait for an answer",
        positive=True,
        live=True,
        unit="s",
    ),
    Setting(
        "resend_after",
        1.0,
        "resend an unanswered request after this (doubling)",
        positive=True,
        live=True,
        unit="s",
    ),
    Setting(
        "max_backoff", 5.0, "longest wait between attempts", positive=True, live=True, unit="s"
    ),
    Setting("max_attempts", 20, "attempts at an absent service", low=1, live=True),
    Setting("call_log", "", "CSV of every call's latency ('' = none)"),
)

#: Each node's parameters, in declaration order.
NODE_SETTINGS: dict[str, tuple[str, ...]] = {
    "gridworld": (
        "world",
        "world_options",
        "cell_size",
        "max_free_cells",
        "map_topic",
        "occupied_thresh",
        "free_thresh",
        "noise",
        "lava_reset_after",
        "seed",
        "world_record",
    ),
    "model": (
        "alpha",
        "support",
        "model_storage",
        "model_record",
        "wait_timeout",
    ),
    "empowerment": (
        "model_storage",
        "tolerance",
        "max_iterations",
        "stopping",
        "warm_start",
        "tie_tolerance",
        "units",
        "anticipate",
        "landscape_horizon",
        "landscape_every",
        "wait_timeout",
    ),
    "explorer": (
        "criterion",
        "horizon",
        "objective",
        "samples",
        "batches",
        "gain_mode",
        "sequence_execution",
        "update",
        "tie_tolerance",
        "tie_break",
        "steps",
        "seed",
        "exit_when_done",
        "progress_every",
        "service_timeout",
        "resend_after",
        "max_backoff",
        "max_attempts",
        "call_log",
    ),
}
#: Settings a run derives from its results folder, never given by hand to run_experiment.py.
RUN_FILES = ("world_record", "model_record", "call_log")


def default(name: str) -> Value:
    """The default of setting ``name``."""
    return SETTINGS[name].default


def check(name: str, value) -> Value:
    """``value`` checked against setting ``name`` (ValueError naming it and what it must be)."""
    return SETTINGS[name].check(value)


def nodes_of(name: str) -> list[str]:
    return [node for node, names in NODE_SETTINGS.items() if name in names]
