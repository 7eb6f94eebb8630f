"""The learning study's runs and report: every explorer on Gymnasium and MiniGrid worlds whose
exact tables are known, each measure read against the random explorer in the same worlds and
seeds (scripts/study_worlds.py)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import false_discovery_control

from eg_ros.reproduction import metrics
from eg_ros.measures.learning import EMPOWERMENT_AT, EMPOWERMENT_HORIZON, MEASURES
from eg_ros.reproduction.runner import RunRecord, RunSpec

NULL = "random"
#: The checkpoints of every run (the table's are EMPOWERMENT_AT); the figure draws them all.
CHECKPOINTS = (100, 200, 500, 1000, 2000, 5000, 10_000, 20_000)
EXPLORERS = {
    "EG T=1": {"criterion": "eg", "horizon": 1},
    "EG T=2": {"criterion": "eg", "horizon": 2},
    "EG T=3": {"criterion": "eg", "horizon": 3},
    "IG": {"criterion": "ig"},
    "PE": {"criterion": "pe"},
    "novelty": {"criterion": "novelty"},
    NULL: {"criterion": "random"},
}
LABELS = {
    "state_coverage": "states visited",
    "pair_coverage": "(s, a) tried",
    "model_error": "model error (TV)",
    "empowerment_error": f"E^{EMPOWERMENT_HORIZON} error (nats)",
}
#: Whether more is better: the direction an explorer beats the null in.
BETTER = {"state_coverage": 1, "pair_coverage": 1, "model_error": -1, "empowerment_error": -1}


#: The update readings run side by side: the unbiased one (a fresh batch of try-outs the
#: decision never saw) and the paper's literal one (the decision's own probe). Every explorer,
#: random included, learns `samples` try-outs of its executed action a step under both.
UPDATES = ("fresh_try_outs", "try_outs")


@dataclass(frozen=True)
class Env:
    label: str
    world: str
    options: str = ""
    #: What a reader must know of the env to read its table.
    notes: str = ""


ENVS = (
    Env("FrozenLake 4x4", "gymnasium:FrozenLake-v1", '{"map_name": "4x4", "is_slippery": false}'),
    Env("FrozenLake 4x4 slippery", "gymnasium:FrozenLake-v1",
        '{"map_name": "4x4", "is_slippery": true}'),
    Env("FrozenLake 8x8", "gymnasium:FrozenLake-v1", '{"map_name": "8x8", "is_slippery": false}'),
    Env("FrozenLake 8x8 slippery", "gymnasium:FrozenLake-v1",
        '{"map_name": "8x8", "is_slippery": true}'),
    Env("CliffWalking", "gymnasium:CliffWalking-v1"),
    Env("Taxi", "gymnasium:Taxi-v4"),
    Env("MiniGrid LavaGapS7", "gymnasium:MiniGrid-LavaGapS7-v0",
        notes="The gap in the lava wall moves with the seed: each seed is another layout."),
    Env("MiniGrid FourRooms", "gymnasium:MiniGrid-FourRooms-v0",
        notes="The doors, the start and the goal are drawn from the seed: each seed is another"
        " layout."),
)


def select(labels: list[str] | None) -> list[Env]:
    if not labels:
        return list(ENVS)
    known = {e.label: e for e in ENVS}
    unknown = [label for label in labels if label not in known]
    if unknown:
        raise ValueError(f"unknown env(s) {unknown}; envs are {', '.join(known)}")
    return [known[label] for label in labels]


def experiment(env: Env, update: str) -> str:
    return f"worlds|{env.label}|{update}"


def specifications(
    envs: list[Env], runs: int, steps: int, updates: tuple[str, ...] = UPDATES
) -> list[RunSpec]:
    checkpoints = tuple(c for c in CHECKPOINTS if c < steps) + (steps,)
    return [
        RunSpec(
            experiment(env, update), env.world, label, {**settings, "update": update}, seed,
            steps, world_options=env.options, checkpoints=checkpoints,
        )
        # Seed after seed: a study stopped early holds every env and explorer on its first seeds.
        for seed in range(1, runs + 1)
        for env in envs
        for update in updates
        for label, settings in EXPLORERS.items()
    ]


def runs_of(records: list[RunRecord], env: Env, update: str, label: str) -> list[RunRecord]:
    """One explorer's runs in one env under one reading, in seed order."""
    name = experiment(env, update)
    chosen = [r for r in records if r.spec.experiment == name and r.spec.label == label]
    return sorted(chosen, key=lambda r: r.spec.seed)


def curves(records: list[RunRecord], env: Env, update: str, label: str, name: str) -> np.ndarray:
    """(seeds, checkpoints) of one measure."""
    return np.array([r.learning[name] for r in runs_of(records, env, update, label)])


def merged_labels(records: list[RunRecord], env: Env, update: str) -> list[list[str]]:
    """The explorers of one table, those that took the same action at every step of every seed
    grouped together (the same decisions on the same data: one algorithm here)."""
    groups: list[list[str]] = []
    for label in EXPLORERS:
        actions = [r.actions for r in runs_of(records, env, update, label)]
        for group in groups:
            other = [r.actions for r in runs_of(records, env, update, group[0])]
            if len(other) == len(actions) and all(
                a is not None and b is not None and np.array_equal(a, b)
                for a, b in zip(actions, other)
            ):
                group.append(label)
                break
        else:
            groups.append([label])
    return groups


def table_rows(
    records: list[RunRecord], env: Env, update: str, steps: int
) -> list[dict]:
    """One row per (explorer group, table checkpoint) of one table: each measure's mean and sd
    over seeds, its difference from the null, and the BH-adjusted two-sided Welch p of differing
    from it (over every cell of the table), with the direction."""
    rows = []
    points = [c for c in EMPOWERMENT_AT if c <= steps] or [steps]
    first = runs_of(records, env, update, NULL)[0]
    at = list(first.learning["steps"])
    for group in merged_labels(records, env, update):
        label = group[0]
        for point in (p for p in points if p in at):
            k = at.index(point)
            row = {"env": env.label, "update": update, "explorer": " = ".join(group),
                   "steps": point}
            for name in MEASURES:
                values = curves(records, env, update, label, name)[:, k]
                null = curves(records, env, update, NULL, name)[:, k]
                row[name] = float(np.nanmean(values))
                row[name + "_sd"] = float(np.nanstd(values, ddof=1))
                row[name + "_vs_null"] = row[name] - float(np.nanmean(null))
                better = metrics.greater(BETTER[name] * values, BETTER[name] * null)
                worse = metrics.greater(BETTER[name] * null, BETTER[name] * values)
                row[name + "_p"] = (
                    None if NULL in group or better is None else min(1.0, 2 * min(better, worse))
                )
                row[name + "_better"] = better is not None and better < worse
            rows.append(row)
    tested = [(row, name) for row in rows for name in MEASURES if row[name + "_p"] is not None]
    if tested:
        adjusted = false_discovery_control([row[name + "_p"] for row, name in tested])
        for (row, name), q in zip(tested, adjusted):
            row[name + "_q"] = float(q)
    return rows


def _cell(row: dict, name: str) -> str:
    value = row[name]
    if not np.isfinite(value):
        return "—"
    text = f"{value:.3f} ± {row[name + '_sd']:.3f}"
    q = row.get(name + "_q")
    if q is None:
        return text
    if q < metrics.SIGNIFICANCE and row[name + "_better"]:
        return f"**{text}** ({row[name + '_vs_null']:+.3f})"
    if q < metrics.SIGNIFICANCE:
        return f"{text} ({row[name + '_vs_null']:+.3f} ▼)"
    return f"{text} ({row[name + '_vs_null']:+.3f})"


def support_note(world) -> str:
    """What the `neighbours` prior knows of an env, and its trap rows."""
    shape = world.shape
    sizes = [len(t) for t in shape.successors]
    traps = int(np.count_nonzero(shape.traps))
    note = (
        f"{shape.n_states} states; the `neighbours` support gives each (s, a) the env's declared"
        f" successors of s: {np.mean(sizes):.1f} on average (the prior spreads over them)."
    )
    if traps:
        note += (
            f" {traps} trap state(s) (terminal): a trap's only successor is itself, so its rows"
            " are exact from step 0 and count in the model error without a visit; '(s, a) tried'"
            " counts them only once executed."
        )
    return note


def findings(rows: list[dict], updates: tuple[str, ...], runs: int) -> list[str]:
    """Five lines from the table: what it shows at the last checkpoint, and what it does not."""
    last = max(row["steps"] for row in rows)
    final = [row for row in rows if row["steps"] == last and NULL not in row["explorer"]]

    def count(name: str, update: str, better: bool) -> tuple[int, int]:
        cells = [r for r in final if r["update"] == update and r.get(name + "_q") is not None]
        hits = [
            r for r in cells
            if r[name + "_q"] < metrics.SIGNIFICANCE and r[name + "_better"] == better
        ]
        return len(hits), len(cells)

    lines = []
    for update in updates:
        won, cells = count("model_error", update, True)
        lost, _ = count("model_error", update, False)
        covered, _ = count("pair_coverage", update, True)
        lines.append(
            f"- At {last} steps under `{update}`, an explorer's model error is below random's in"
            f" {won} of {cells} (env, explorer) cells and above it in {lost}; its (s, a) coverage"
            f" is above random's in {covered}."
        )
    if len(updates) == 2:
        a, b = updates
        pairs = [
            (r, s) for r in final for s in final
            if r["update"] == a and s["update"] == b and r["env"] == s["env"]
            and r["explorer"].split(" = ")[0] == s["explorer"].split(" = ")[0]
        ]
        lower = sum(r["model_error"] < s["model_error"] for r, s in pairs)
        lines.append(
            f"- `{a}` gives a lower mean model error than `{b}` in {lower} of {len(pairs)} (env,"
            " explorer) pairs at that checkpoint (means over the same seeds; the curves are in"
            " the figure)."
        )
    lines += [
        "- Every explorer learns the same number of try-outs a step as every other, random"
        " included, so these differences are of exploration, not of data.",
        "- The table does not show what a task would gain: the model is tabular (no"
        f" generalisation between states), the seeds are {runs}, and a better model error than"
        " random's is read against random's, not against zero or against the best possible.",
    ]
    return lines[:5]


def figure(path: Path, records: list[RunRecord], envs: list[Env], update: str) -> None:
    """The model error against steps under ``update``, per env: a line per explorer (mean over
    seeds) with a band of +-1 sd; explorers whose curves coincide share one line and label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = 4
    rows = (len(envs) + columns - 1) // columns
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.3 * rows), squeeze=False)
    for ax, env in zip(axes.ravel(), envs):
        steps = runs_of(records, env, update, NULL)[0].learning["steps"]
        drawn: list[tuple[np.ndarray, list[str]]] = []
        for label in EXPLORERS:
            mean = curves(records, env, update, label, "model_error").mean(axis=0)
            same = next((d for d in drawn if np.allclose(d[0], mean, rtol=0, atol=1e-9)), None)
            if same is not None:
                same[1].append(label)
            else:
                drawn.append((mean, [label]))
        for k, (mean, labels) in enumerate(drawn):
            values = curves(records, env, update, labels[0], "model_error")
            sd = values.std(axis=0, ddof=1) if len(values) > 1 else np.zeros_like(mean)
            color = "black" if NULL in labels else f"C{k}"
            style = "--" if NULL in labels else "-"
            ax.plot(steps, mean, color=color, linestyle=style, label=" = ".join(labels))
            ax.fill_between(steps, mean - sd, mean + sd, color=color, alpha=0.15, linewidth=0)
        ax.set_xscale("log")
        ax.set_title(env.label, fontsize=9)
        ax.set_xlabel("steps")
        ax.set_ylabel("model error (mean TV)")
        ax.legend(fontsize=6, loc="upper right")
    for ax in axes.ravel()[len(envs):]:
        ax.axis("off")
    fig.suptitle(f"model error against steps, update {update} (band: ±1 sd over seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(
    out: Path, envs: list[Env], records: list[RunRecord], setup: dict,
    updates: tuple[str, ...] = UPDATES,
) -> None:
    from eg_ros.reproduction.runner import world_of

    out.mkdir(parents=True, exist_ok=True)
    rows = [
        row for env in envs for update in updates
        for row in table_rows(records, env, update, setup["steps"])
    ]
    (out / "measures.json").write_text(json.dumps({"setup": setup, "rows": rows}, indent=1))
    for update in updates:
        figure(out / f"learning_{update}.png", records, envs, update)
    lines = [
        "# How fast each explorer learns the world",
        "",
        f"{setup['runs']} seeds x {setup['steps']} steps per explorer, env and update reading,"
        f" core {setup['core_version']}; made by `python3 scripts/study_worlds.py`"
        f" ({setup['cpu_seconds'] / 60:.0f} CPU-minutes of exploring). The envs' exact tables"
        " (toy-text `P`, MiniGrid read cell by cell) are the truth; their terminal states are"
        " sinks left by an unobserved reset, as the paper's lava. Measures over the states"
        " reachable from the start: the share visited, the share of their (s, a) tried, the"
        " model error (mean total variation between the true row and the model's posterior mean"
        " over every reachable (s, a); the prior's mean where untried) and the mean absolute"
        f" error of the learnt E^{EMPOWERMENT_HORIZON} against the exact one (nats).",
        "",
        "Each cell: mean ± sd over seeds, then (the difference from the random explorer in the"
        " same env, reading and seeds). A Welch test (two-sided) of every cell against random,"
        " Benjamini-Hochberg-adjusted over the cells of its table: **bold** where the explorer is"
        f" better (more visited, less error) at q < {metrics.SIGNIFICANCE}, ▼ where it is worse."
        " Every explorer, random included, learns the `samples` try-outs of its executed action"
        " each step (the `neighbours` support: the env's declared successors), under each of the"
        " two readings side by side: "
        + ", ".join(f"`{u}`" for u in updates)
        + " (`fresh_try_outs`: a batch no decision saw; `try_outs`: the decision's own probe,"
        " which won the argmax). Explorers that took the same action at every step of every seed"
        " share a row (`IG = PE`): with the same data and decisions they are one algorithm in"
        " that env.",
        "",
        "## Findings",
        "",
        *findings(rows, updates, setup["runs"]),
        "",
        *[f"![model error, {u}](learning_{u}.png)" for u in updates],
        "",
    ]
    for env in envs:
        spec = runs_of(records, env, updates[0], NULL)[0].spec
        lines += [
            f"## {env.label} (`{env.world}`{' ' + env.options if env.options else ''})",
            "",
            support_note(world_of(spec)) + (f" {env.notes}" if env.notes else ""),
            "",
        ]
        for update in updates:
            lines += [f"### update `{update}`", ""]
            head = ["explorer", "steps", *(LABELS[name] for name in MEASURES)]
            lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
            for row in rows:
                if row["env"] == env.label and row["update"] == update:
                    cells = [
                        row["explorer"], str(row["steps"]), *(_cell(row, n) for n in MEASURES)
                    ]
                    lines.append("| " + " | ".join(cells) + " |")
            lines.append("")
    (out / "REPORT.md").write_text("\n".join(lines) + "\n")
