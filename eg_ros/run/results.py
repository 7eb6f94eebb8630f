"""A run's results folder, written from the records of the gridworld and the model (checked
against each other first): its parameters, counts, steps and summary, then the optional measures
(bag, learning curve, figures)."""

from __future__ import annotations

import csv
import json
import os
import sys
from pathlib import Path
from typing import Callable

import numpy as np

from eg_ros.run.errors import ExperimentError
from eg_ros.run.plan import RunPlan
from eg_ros.run.summary import RunSummary, RunTiming
from eg_ros.settings import NODE_SETTINGS, RUN_FILES
from eg_ros.transition_record import read_transitions, read_try_outs

#: The model's durable record of every applied transition, in the results folder.
MODEL_RECORD_NAME = "model_record.sqlite"
#: The gridworld's record of every executed step, so that a restarted gridworld resumes the same
#: world.
WORLD_RECORD_NAME = "world_record.sqlite"
#: The executed steps and states as a rosbag2 bag (sqlite3), written at the end of a run.
BAG_NAME = "bag"


def run_files(plan: RunPlan) -> dict[str, dict]:
    """Per node, the parameters naming files in the results folder (given with -p, never in a
    file)."""
    return {
        "gridworld": {"world_record": str((plan.out / WORLD_RECORD_NAME).resolve())},
        "model": {"model_record": str((plan.out / MODEL_RECORD_NAME).resolve())},
        "empowerment": {},
        "explorer": {},
    }


def node_parameters(plan: RunPlan) -> dict[str, dict]:
    """Every node's effective parameters, by node."""
    files = run_files(plan)
    return {
        node: {
            **{name: plan.settings[name] for name in names if name not in RUN_FILES},
            **files[node],
        }
        for node, names in NODE_SETTINGS.items()
    }


def import_writers() -> None:
    """Import the results' writers, whose libraries (matplotlib, rosbags) take most of a second
    to load: run in a thread while the graph explores, it spares the end of the run that wait."""
    import eg_ros.measures.figures  # noqa: F401
    import eg_ros.run.bag  # noqa: F401


def recorded_steps(path: Path, count: int) -> np.ndarray:
    """(count, 4) [state, action, next_state, reset_to] of the first ``count`` steps of a
    record."""
    rows = read_transitions(path)[:count]
    if [row[0] for row in rows] != list(range(count)):
        raise ExperimentError(
            f"the gridworld's record {path} holds {len(rows)} of the {count} steps of the run"
        )
    return np.array([row[1:] for row in rows], dtype=np.int64).reshape(-1, 4)


def write_results(
    folder: Path,
    plan: RunPlan,
    transitions: np.ndarray,
    progress,
    snapshot,
    landscape,
    starts_again: dict[str, dict[str, int]],
    timing: RunTiming,
) -> RunSummary:
    """Write the results folder and return its summary. The records are checked first: a run
    whose records disagree leaves no results but its logs. Then the run's own results
    (parameters, counts, steps, summary.json), and only then the optional measures (bag, learning
    curve, figures): a measure that fails is named in the summary's ``measures`` with its reason,
    and the results stay.

    ``landscape`` is the (S,) final landscape, or the reason (str) it could not be made."""
    world = plan.world
    shape = world.shape
    states, actions, next_states, resets = transitions.T
    visits = np.bincount(states, minlength=world.n_states)
    action_counts = np.bincount(actions, minlength=world.n_actions)
    if not np.array_equal(visits, np.asarray(progress.visits)):
        raise ExperimentError(
            "the explorer's visitation counts differ from the gridworld's record of transitions"
        )
    recorded = np.array(
        [row[1:] for row in read_transitions(folder / MODEL_RECORD_NAME)], dtype=np.int64
    ).reshape(-1, 4)
    if not np.array_equal(recorded, transitions):
        raise ExperimentError(
            f"the model's record ({len(recorded)} transitions) differs from the gridworld's "
            f"{len(transitions)} executed steps"
        )
    config = plan.config
    summary = RunSummary(
        steps=int(len(states)),
        world=shape.name,
        criterion=config.criterion,
        horizon=config.horizon,
        objective=config.objective,
        seed=config.seed,
        lava_entries=world.shape.trap_entries(states, next_states),
        resets=int(np.sum(resets >= 0)),
        states_visited=int(np.count_nonzero(visits)),
        n_states=world.n_states,
        model_transitions=int(snapshot["sequence"]),
        model_observations=int(snapshot["total"]),
        recorded_transitions=int(len(recorded)),
        timing=timing,
        respawns=dict(starts_again["respawns"]),
        restarts=dict(starts_again["restarts"]),
    )
    if summary.model_transitions != summary.steps:
        raise ExperimentError(
            f"the model holds {summary.model_transitions} transitions for {summary.steps} "
            "executed steps"
        )
    per_step = config.samples if config.learns_try_outs else 1
    if summary.model_observations != per_step * summary.steps:
        raise ExperimentError(
            f"the model learnt {summary.model_observations} observations from "
            f"{summary.steps} steps; {per_step} per step were due"
        )
    write_counts(folder, plan, shape, transitions, visits, action_counts)
    # Written now, before any measure: a measure that kills the process leaves the results. The
    # learning curve (how far the model is from the world's true table, where the world has one)
    # is filled in by its measure below, null until then and where it fails.
    write_summary(folder, summary)
    measures = summary.measures
    if isinstance(landscape, str):
        measures["landscape"] = f"failed: {landscape}"
    elif landscape is not None:
        np.save(folder / "empowerment_landscape.npy", landscape)
        measures["landscape"] = WRITTEN
    try_outs = read_try_outs(folder / MODEL_RECORD_NAME)
    start = int(transitions[0, 0]) if len(transitions) else world.state
    title = (
        f"{config.criterion} T={config.horizon}, {Path(shape.name).name},"
        f" {len(states)} steps"
    )

    def bag() -> str:
        from eg_ros.run.bag import write_bag

        write_bag(folder / BAG_NAME, transitions, state_cells(shape), start, try_outs)
        return WRITTEN

    def learning() -> str:
        from eg_ros.measures.figures import write_learning_curve
        from eg_ros.measures.learning import run_curve

        curve = run_curve(world, config, transitions, try_outs)
        if curve is None:
            return "not made: the world has no known table small enough to measure against"
        summary.learning = curve
        write_learning_curve(curve, folder / "learning.png", title)
        return WRITTEN

    def visitation() -> str:
        from eg_ros.measures.figures import write_heat_map

        if shape.grid is None:
            return "not made: the world has no map"
        write_heat_map(shape.grid, shape.cell_values(visits), folder / "visitation.png", title)
        return WRITTEN

    for name, measure in (("bag", bag), ("learning", learning), ("visitation", visitation)):
        measures[name] = optional_measure(name, measure)
    write_summary(folder, summary)
    return summary


#: A measure's entry in the summary's ``measures`` when it was written.
WRITTEN = "written"


def optional_measure(name: str, measure: Callable[[], str]) -> str:
    """``measure()``'s outcome, or ``failed: <error>`` (also said on stderr) where it raised: an
    optional measure never costs the run its results."""
    try:
        return measure()
    except Exception as error:  # noqa: BLE001 - any failure of a measure is reported, not fatal
        reason = f"failed: {type(error).__name__}: {error}"
        print(f"warning: the run's {name} was not written ({reason})", file=sys.stderr)
        return reason


def write_summary(folder: Path, summary: RunSummary) -> None:
    """``summary.json``, replaced whole: a reader never sees a half-written file."""
    partial = folder / "summary.json.partial"
    partial.write_text(json.dumps(summary.as_json(), indent=2))
    os.replace(partial, folder / "summary.json")


def write_counts(folder, plan: RunPlan, shape, transitions, visits, action_counts) -> None:
    """The run's plan (config.json), visits, action counts and transitions (.npy, .csv)."""
    config = {
        "out": str(plan.out),
        "params_file": None if plan.params_file is None else str(plan.params_file),
        "domain_id": plan.domain_id,
        "landscape": plan.landscape,
        "compare_core": plan.compare_core,
        "quiet": plan.quiet,
        "start_timeout": plan.start_timeout,
        "stall_timeout": plan.stall_timeout,
        "recover_after": plan.recover_after,
        "remote": list(plan.remote),
        "respawn": plan.respawn,
        "settings": dict(plan.settings),
        "explorer_config": plan.config.to_dict(),
        "node_parameters": node_parameters(plan),
    }
    (folder / "config.json").write_text(json.dumps(config, indent=2))
    np.save(folder / "visits.npy", visits)
    np.save(folder / "action_counts.npy", action_counts)
    np.save(folder / "transitions.npy", transitions)
    with open(folder / "visits.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["state", "x", "y", "trap", "visits"])
        for s, (x, y) in enumerate(state_cells(shape)):
            writer.writerow([s, x, y, int(shape.traps[s]), int(visits[s])])
    with open(folder / "action_counts.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["action", "count"])
        writer.writerows(
            [name, int(count)] for name, count in zip(shape.action_names, action_counts)
        )
    with open(folder / "transitions.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["step", "state", "action", "next_state", "reset_to"])
        writer.writerows([k, *map(int, row)] for k, row in enumerate(transitions))


def state_cells(shape) -> list[tuple[int, int]]:
    """(x, y) of every state's cell, (-1, -1) where the world has no map."""
    if shape.grid is None:
        return [(-1, -1)] * shape.n_states
    cells = shape.grid.cells[shape.state_cells]
    return [(int(x), int(y)) for x, y in cells]
