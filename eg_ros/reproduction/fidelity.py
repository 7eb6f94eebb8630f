"""The fidelity study: every claim of the paper measured under each reading of the choices the
paper leaves open.

A *reading* is a set of ExplorerConfig settings (what an unvisited (s, a) predicts, what an
executed step teaches the model, ...). The study runs the paper's experiment families plus open
rooms of several sizes and a larger lava room under every reading, with the reproduction's runner
and cache, and checks each claim on the whole run and on the last window of it (time-resolved),
seed by seed."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from eg_ros.core.gridmap import open_room_text
from eg_ros.core.map_loader import builtin_map_names
from eg_ros.core.world import ACTIONS, GridWorld
from eg_ros.reproduction import metrics, verdicts
from eg_ros.reproduction.experiments import Experiment, Variant, paper_experiments
from eg_ros.reproduction.report import Claim, measures_of, paper_claims
from eg_ros.reproduction.runner import RunRecord, RunSpec

#: The readings of the study: ExplorerConfig settings applied to every explorer of every
#: experiment.
READINGS: dict[str, dict] = {
    "transition, all": {"update": "transition", "support": "all"},
    "transition, neighbours": {"update": "transition", "support": "neighbours"},
    "try-outs, all": {"update": "try_outs", "support": "all"},
    "try-outs, neighbours": {"update": "try_outs", "support": "neighbours"},
    "fresh try-outs, all": {"update": "fresh_try_outs", "support": "all"},
    "fresh try-outs, neighbours": {"update": "fresh_try_outs", "support": "neighbours"},
}
#: Readings a user can add with --readings: the paper's own Blahut-Arimoto stopping rule.
EXTRA_READINGS: dict[str, dict] = {
    "paper BA rule": {
        "update": "transition",
        "support": "all",
        "stopping": "change",
        "tolerance": 1e-6,
        "max_iterations": 1000,
    },
    "try-outs, all, paper BA rule": {
        "update": "try_outs",
        "support": "all",
        "stopping": "change",
        "tolerance": 1e-6,
        "max_iterations": 1000,
    },
}
ROOM_SIZES = (7, 9, 11, 15)
#: The confirmation of the chosen reading: room sizes and seeds the study never saw.
CONFIRM_SIZES, CONFIRM_SEEDS = (7, 11, 13, 15, 17), range(101, 111)
HORIZONS = (1, 2, 3)
WINDOWS = 5
#: Where the open rooms without a built-in map are written (the built-in maps are the core's).
ROOMS = Path(__file__).resolve().parents[2] / "results" / "maps"


def room_world(size: int) -> str:
    """The open room of ``size`` x ``size`` free cells: a built-in map, or a text map written
    once into ROOMS."""
    if size == 9:
        return "open_room"
    if f"open_room_{size}" in builtin_map_names():
        return f"open_room_{size}"
    path = ROOMS / f"open_room_{size}.txt"
    if not path.exists():
        ROOMS.mkdir(parents=True, exist_ok=True)
        path.write_text(open_room_text(size))
    return str(path)


def _eg(horizon: int) -> Variant:
    return Variant(f"EG T={horizon}", {"criterion": "eg", "horizon": horizon})


def study_experiments(sizes: tuple[int, ...] = ROOM_SIZES) -> list[Experiment]:
    """The paper's families (the paper's explorers and the random null every claim is read
    against) plus open rooms of every size and a larger lava room."""
    paper = [
        replace(e, variants=tuple(v for v in e.variants if not v.extra or v.label == "random"))
        for e in paper_experiments()
    ]
    paper = [
        (
            replace(e, variants=tuple(v for v in e.variants if v.label != "EG T=4"))
            if e.name == "lava_room"
            else e
        )
        for e in paper
    ]
    rooms = [
        Experiment(
            f"room_{n}",
            "1",
            room_world(n),
            (Variant("IG", {"criterion": "ig"}), *(_eg(t) for t in HORIZONS)),
            f"an open room of {n} x {n} free cells",
        )
        for n in sizes
        if n != 9
    ]
    large_lava = Experiment(
        "lava_room_large",
        "2",
        "lava_room_large",
        (Variant("IG", {"criterion": "ig"}), *(_eg(t) for t in HORIZONS)),
        "a 15 x 15 room with a 5 x 3 lava patch",
    )
    for e in paper:
        if e.name == "open_room":
            paper[paper.index(e)] = replace(
                e,
                variants=(
                    Variant("IG", {"criterion": "ig"}),
                    *(_eg(t) for t in HORIZONS),
                    Variant("random", {"criterion": "random"}, extra=True),
                ),
            )
    return paper + rooms + [large_lava]


def specifications(
    readings: dict[str, dict],
    runs: int,
    steps: int,
    only: list[str] | None = None,
    seeds: range | None = None,
    sizes: tuple[int, ...] = ROOM_SIZES,
) -> list[RunSpec]:
    """One RunSpec per (reading, experiment, variant, seed); the reading's settings override the
    variant's. ``only`` names the experiments to run (default: all of :func:`study_experiments` of
    the room ``sizes``); ``seeds`` default to 1..runs."""
    experiments = [e for e in study_experiments(sizes) if only is None or e.name in only]
    seeds = range(1, runs + 1) if seeds is None else seeds
    return [
        RunSpec(f"{reading}|{e.name}", e.world, v.label, {**v.settings, **settings}, seed, steps)
        for reading, settings in readings.items()
        for e in experiments
        for v in e.variants
        for seed in seeds
    ]


def window(record: RunRecord, start: int, stop: int) -> RunRecord:
    """The record of steps start..stop-1 only: visits and actions counted in that window."""
    world = GridWorld.from_preset(record.spec.world)
    states, actions = record.states[start:stop], record.actions[start:stop]
    lava = world.grid.lava
    entries = (
        int(np.count_nonzero(lava[states[1:]] & ~lava[states[:-1]])) if len(states) > 1 else 0
    )
    return RunRecord(
        record.spec,
        np.bincount(states, minlength=world.n_states),
        np.bincount(actions, minlength=world.n_actions),
        entries,
        0,
        record.seconds,
        True,
        states,
        actions,
    )


NEVER = np.iinfo(np.int64).max


def first_visits(record: RunRecord) -> np.ndarray:
    """(S,) the 0-based step at which each state was first visited, NEVER for states never
    visited."""
    first = np.full(GridWorld.from_preset(record.spec.world).n_states, NEVER)
    np.minimum.at(first, record.states, np.arange(len(record.states)))
    return first


def coverage_curve(record: RunRecord, points: np.ndarray) -> np.ndarray:
    """(len(points),) share of states visited after each number of steps in ``points``."""
    first = first_visits(record)
    return np.array([(first < p).mean() for p in points])


def frontier_choices(record: RunRecord) -> tuple[float, float]:
    """At every step where some action's intended cell is still unvisited: the share of those steps
    whose chosen action heads for an unvisited cell, and the share a uniform choice would give."""
    world = GridWorld.from_preset(record.spec.world)
    targets = world.next_state_table
    visited = np.zeros(world.n_states, dtype=bool)
    chosen, uniform, decisions = 0, 0.0, 0
    for state, action in zip(record.states, record.actions):
        visited[state] = True
        new = ~visited[targets[state]]
        if new.any():
            decisions += 1
            chosen += int(new[action])
            uniform += new.mean()
    return (chosen / decisions, uniform / decisions) if decisions else (float("nan"), float("nan"))


@dataclass(frozen=True)
class ReadingResult:
    """The claims of one reading on the whole runs and on their last window, and its room-size
    claims."""

    reading: str
    whole: list[Claim]
    late: list[Claim]
    rooms: list[Claim]


def _by_experiment(
    records: list[RunRecord], reading: str
) -> dict[str, dict[str, list[RunRecord]]]:
    grouped: dict[str, dict[str, list[RunRecord]]] = {}
    for record in records:
        name, experiment = record.spec.experiment.split("|", 1)
        if name == reading:
            grouped.setdefault(experiment, {}).setdefault(record.spec.label, []).append(record)
    return grouped


def _claims_of(
    experiments: list[Experiment], runs: dict[str, dict[str, list[RunRecord]]]
) -> list[Claim]:
    paper_names = {e.name for e in paper_experiments()}
    measures = {
        e.name: {label: measures_of(e, runs[e.name][label]) for label in runs[e.name]}
        for e in experiments
        if e.name in runs and e.name in paper_names
    }
    lava = {}
    if "lava_room" in measures:
        ig_mean = metrics.Summary(measures["lava_room"]["IG"]["lava_ratio"]).mean
        lava = {k: v["lava_ratio"] / max(ig_mean, 1e-12) for k, v in measures["lava_room"].items()}
    return paper_claims(measures, lava)


def room_claims(
    experiments: list[Experiment],
    runs: dict[str, dict[str, list[RunRecord]]],
    sizes: tuple[int, ...] = ROOM_SIZES,
) -> list[Claim]:
    """Claims checked at every room size: coverage at each horizon, the inner-cell focus, the
    larger lava room."""
    claims = []
    rooms = {n: "open_room" if n == 9 else f"room_{n}" for n in sizes}
    present = {n: name for n, name in rooms.items() if name in runs}
    for horizon in HORIZONS:
        least = {
            n: min(metrics.coverage(r.visits) for r in runs[name][f"EG T={horizon}"])
            for n, name in present.items()
            if f"EG T={horizon}" in runs[name]
        }
        if least:
            claims.append(
                Claim(
                    "1",
                    f"EG T={horizon} visits every state of every open room",
                    "least share of states visited over seeds, per room size",
                    ", ".join(f"{n}x{n}: {v:.3f}" for n, v in least.items()),
                    "holds" if all(v == 1.0 for v in least.values()) else "does not hold",
                )
            )
    experiment_of = {e.name: e for e in experiments}
    for horizon in HORIZONS:
        values, ps, opposite, stuck = [], [], [], False
        for n, name in present.items():
            if f"EG T={horizon}" not in runs[name]:
                continue
            m = {
                label: measures_of(experiment_of[name], runs[name][label])
                for label in ("IG", f"EG T={horizon}")
            }
            eg, ig = m[f"EG T={horizon}"]["inner_to_wall"], m["IG"]["inner_to_wall"]
            p, other = verdicts.directional(eg, ig)
            ps.append(p)
            opposite.append(other)
            stuck |= verdicts.is_stuck(m[f"EG T={horizon}"])
            # Summaries leave out the runs whose ratio is undefined, as the test does, and say
            # how many.
            values.append(
                f"{n}x{n}: {metrics.Summary(eg)} vs {metrics.Summary(ig)}"
                + ("" if p is None else f" (p = {p:.2g})")
            )
        if ps:
            claims.append(
                Claim(
                    "1b",
                    f"EG T={horizon} visits the inner cells more than IG, in every open room",
                    "inner/wall visit ratio, EG vs IG (one-sided Welch at each size, Holm)",
                    "; ".join(values),
                    verdicts.family(ps, opposite, stuck),
                )
            )
    if "lava_room_large" in runs:
        large = {
            label: measures_of(experiment_of["lava_room_large"], records)["lava_ratio"]
            for label, records in runs["lava_room_large"].items()
        }
        ig_mean = metrics.Summary(large["IG"]).mean
        normalised = {k: v / max(ig_mean, 1e-12) for k, v in large.items()}
        for claim in paper_claims({}, normalised):
            if claim.figure in ("2c", "2d"):
                claims.append(replace(claim, claim=claim.claim + " (15 x 15 lava room)"))
    return claims


def evaluate(
    readings: list[str],
    records: list[RunRecord],
    steps: int,
    sizes: tuple[int, ...] = ROOM_SIZES,
) -> list[ReadingResult]:
    """Every claim of every reading, on the whole runs and on their last window, the room-size
    claims at ``sizes``."""
    experiments = study_experiments(sizes)
    start = steps - steps // WINDOWS
    results = []
    for reading in readings:
        runs = _by_experiment(records, reading)
        late = {
            e: {label: [window(r, start, steps) for r in rs] for label, rs in by.items()}
            for e, by in runs.items()
        }
        results.append(
            ReadingResult(
                reading,
                _claims_of(experiments, runs),
                _claims_of(experiments, late),
                room_claims(experiments, runs, sizes),
            )
        )
    return results


def robust_count(result: ReadingResult) -> int:
    """Claims that hold on the whole runs and in their last window, plus the room-size claims that
    hold."""
    late = {(c.figure, c.claim): c.verdict for c in result.late}
    paper = sum(
        c.verdict == "holds" and late.get((c.figure, c.claim)) == "holds" for c in result.whole
    )
    return paper + sum(c.verdict == "holds" for c in result.rooms)


def by_target(world: GridWorld, state: int, visited: np.ndarray) -> dict[str, np.ndarray] | None:
    """Group the actions at ``state`` by whether their intended cell is unvisited (None: only one
    group)."""
    new = ~visited[world.next_state_table[state]]
    return None if not new.any() or new.all() else {"unvisited cell": new, "visited cell": ~new}


def by_reliability(world: GridWorld, state: int, visited: np.ndarray) -> dict[str, np.ndarray]:
    """Group the actions into the noisy ones (up, left) and the reliable ones (down, right)."""
    noisy = np.zeros(world.n_actions, dtype=bool)
    noisy[[ACTIONS.index(a) for a in metrics.NOISY_ACTIONS]] = True
    reliable = np.zeros(world.n_actions, dtype=bool)
    reliable[[ACTIONS.index(a) for a in metrics.RELIABLE_ACTIONS]] = True
    return {"noisy (up, left)": noisy, "reliable (down, right)": reliable}


def candidate_decomposition(
    reading: str,
    settings: dict,
    world_name: str,
    horizon: int,
    seeds: range,
    steps: int,
    groups=by_target,
    after: int = 0,
) -> list[dict]:
    """Instrumented EG runs: at every decision from step ``after`` on where ``groups`` splits the
    actions, the mean EG, novelty, progress and residual of each group of candidates (nats),
    averaged over decisions, the group's largest gain (averaged over decisions) and the share of
    decisions a candidate of it won."""
    from eg_ros.core.explorer import Explorer, ExplorerConfig

    sums: dict[str, np.ndarray] = {}
    counts: dict[str, int] = {}
    best: dict[str, float] = {}
    won: dict[str, int] = {}
    for seed in seeds:
        world = GridWorld.from_preset(world_name, seed=seed)
        explorer = Explorer(
            world, ExplorerConfig(criterion="eg", horizon=horizon, seed=seed, **settings)
        )
        visited = np.zeros(world.n_states, dtype=bool)
        for step in range(steps):
            state = world.state
            visited[state] = True
            explorer.step()
            split = groups(world, state, visited)
            parts = explorer.last_gains.decomposition()
            if step < after or split is None or parts is None:
                continue
            terms = np.stack([parts.gain, parts.novelty, parts.progress, parts.residual], axis=1)
            for group, mask in split.items():
                sums[group] = sums.get(group, np.zeros(4)) + terms[mask].mean(axis=0)
                counts[group] = counts.get(group, 0) + 1
                best[group] = best.get(group, 0.0) + float(parts.gain[mask].max())
                won[group] = won.get(group, 0) + int(mask[explorer.last_choice])
    return [
        {
            "reading": reading,
            "world": world_name,
            "horizon": horizon,
            "group": group,
            "n": counts[group],
            **dict(zip(("gain", "novelty", "progress", "residual"), sums[group] / counts[group])),
            "best": best[group] / counts[group],
            "chosen": won[group] / counts[group],
        }
        for group in sums
    ]


LONG_PREFIX = "long"


def long_specifications(reading: str, settings: dict, runs: int, steps: int) -> list[RunSpec]:
    """EG at every horizon in every open room, for the coverage target over a full-length run."""
    return [
        RunSpec(
            f"{reading}|{LONG_PREFIX}_{n}",
            room_world(n),
            f"EG T={t}",
            {"criterion": "eg", "horizon": t, **settings},
            seed,
            steps,
        )
        for n in ROOM_SIZES
        for t in HORIZONS
        for seed in range(1, runs + 1)
    ]


def long_coverage(records: list[RunRecord], points: tuple[int, ...]) -> list[dict]:
    """Per room size and horizon: the least and the mean share of states visited over seeds at each
    step count of ``points``, and the first step at which every seed had visited every state (None:
    never)."""
    rows = []
    for n in ROOM_SIZES:
        for t in HORIZONS:
            runs = [
                r
                for r in records
                if r.spec.experiment.endswith(f"|{LONG_PREFIX}_{n}")
                and r.spec.label == f"EG T={t}"
            ]
            if not runs:
                continue
            curves = np.array([coverage_curve(r, np.array(points)) for r in runs])
            last_first = [int(first_visits(r).max()) for r in runs]
            complete = [None if k == NEVER else k + 1 for k in last_first]
            rows.append({
                "size": n,
                "horizon": t,
                "runs": len(runs),
                "least": curves.min(0).tolist(),
                "mean": curves.mean(0).tolist(),
                "all_covered_by": None if None in complete else max(complete),
            })
    return rows
