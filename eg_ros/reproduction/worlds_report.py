"""The learning study's runs and report: every explorer on Gymnasium and MiniGrid worlds whose
exact tables are known, each measure read against the random explorer in the same worlds and
seeds (scripts/study_worlds.py)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eg_ros.reproduction import metrics
from eg_ros.reproduction.learning import EMPOWERMENT_AT, EMPOWERMENT_HORIZON, MEASURES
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


@dataclass(frozen=True)
class Env:
    label: str
    world: str
    options: str = ""


ENVS = (
    Env("FrozenLake 4x4", "gymnasium:FrozenLake-v1", '{"map_name": "4x4", "is_slippery": false}'),
    Env("FrozenLake 4x4 slippery", "gymnasium:FrozenLake-v1",
        '{"map_name": "4x4", "is_slippery": true}'),
    Env("FrozenLake 8x8", "gymnasium:FrozenLake-v1", '{"map_name": "8x8", "is_slippery": false}'),
    Env("FrozenLake 8x8 slippery", "gymnasium:FrozenLake-v1",
        '{"map_name": "8x8", "is_slippery": true}'),
    Env("CliffWalking", "gymnasium:CliffWalking-v1"),
    Env("Taxi", "gymnasium:Taxi-v4"),
    Env("MiniGrid LavaGapS7", "gymnasium:MiniGrid-LavaGapS7-v0"),
    Env("MiniGrid FourRooms", "gymnasium:MiniGrid-FourRooms-v0"),
)


def select(labels: list[str] | None) -> list[Env]:
    if not labels:
        return list(ENVS)
    known = {e.label: e for e in ENVS}
    unknown = [label for label in labels if label not in known]
    if unknown:
        raise ValueError(f"unknown env(s) {unknown}; envs are {', '.join(known)}")
    return [known[label] for label in labels]


def specifications(envs: list[Env], runs: int, steps: int) -> list[RunSpec]:
    checkpoints = tuple(c for c in CHECKPOINTS if c < steps) + (steps,)
    return [
        RunSpec(
            f"worlds|{env.label}", env.world, label, settings, seed, steps,
            world_options=env.options, checkpoints=checkpoints,
        )
        # Seed after seed: a study stopped early holds every env and explorer on its first seeds.
        for seed in range(1, runs + 1)
        for env in envs
        for label, settings in EXPLORERS.items()
    ]


def curves(records: list[RunRecord], env: Env, label: str, name: str) -> np.ndarray:
    """(seeds, checkpoints) of one measure."""
    return np.array([
        r.learning[name] for r in records
        if r.spec.experiment == f"worlds|{env.label}" and r.spec.label == label
    ])


def table_rows(records: list[RunRecord], envs: list[Env], steps: int) -> list[dict]:
    """One row per (env, explorer, table checkpoint): each measure's mean and sd over seeds, its
    difference from the null and the one-sided Welch p of beating it."""
    rows = []
    points = [c for c in EMPOWERMENT_AT if c <= steps] or [steps]
    for env in envs:
        first = next(r for r in records if r.spec.experiment == f"worlds|{env.label}")
        at = list(first.learning["steps"])
        for label in EXPLORERS:
            for point in points:
                if point not in at:
                    continue
                k = at.index(point)
                row = {"env": env.label, "explorer": label, "steps": point}
                for name in MEASURES:
                    values = curves(records, env, label, name)[:, k]
                    null = curves(records, env, NULL, name)[:, k]
                    row[name] = float(np.nanmean(values))
                    row[name + "_sd"] = float(np.nanstd(values, ddof=1))
                    row[name + "_vs_null"] = row[name] - float(np.nanmean(null))
                    row[name + "_p"] = (
                        None if label == NULL
                        else metrics.greater(BETTER[name] * values, BETTER[name] * null)
                    )
                rows.append(row)
    return rows


def _cell(row: dict, name: str) -> str:
    value = row[name]
    if not np.isfinite(value):
        return "—"
    text = f"{value:.3f}"
    p = row[name + "_p"]
    if p is not None:
        mark = "**" if p < metrics.SIGNIFICANCE else ""
        text = f"{mark}{value:.3f}{mark} ({row[name + '_vs_null']:+.3f})"
    return text


def figure(path: Path, records: list[RunRecord], envs: list[Env]) -> None:
    """The model error against steps, per env, a line per explorer (mean over seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = 4
    rows = (len(envs) + columns - 1) // columns
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.3 * rows), squeeze=False)
    for ax, env in zip(axes.ravel(), envs):
        first = next(r for r in records if r.spec.experiment == f"worlds|{env.label}")
        steps = first.learning["steps"]
        for k, label in enumerate(EXPLORERS):
            values = curves(records, env, label, "model_error")
            style = {"color": "black", "linestyle": "--"} if label == NULL else {"color": f"C{k}"}
            ax.plot(steps, values.mean(axis=0), label=label, **style)
        ax.set_xscale("log")
        ax.set_title(env.label, fontsize=9)
        ax.set_xlabel("steps")
        ax.set_ylabel("model error (mean TV)")
    for ax in axes.ravel()[len(envs):]:
        ax.axis("off")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(EXPLORERS), fontsize=8)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(out: Path, envs: list[Env], records: list[RunRecord], setup: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    rows = table_rows(records, envs, setup["steps"])
    (out / "measures.json").write_text(json.dumps({"setup": setup, "rows": rows}, indent=1))
    figure(out / "learning.png", records, envs)
    lines = [
        "# How fast each explorer learns the world",
        "",
        f"{setup['runs']} seeds x {setup['steps']} steps per explorer and env, core"
        f" {setup['core_version']}; made by `python3 scripts/study_worlds.py`"
        f" ({setup['cpu_seconds'] / 60:.0f} CPU-minutes of exploring). The envs' exact tables"
        " (toy-text `P`, MiniGrid read cell by cell) are the truth; their terminal states are"
        " sinks left by an unobserved reset, as the paper's lava. Measures over the states"
        " reachable from the start: the share visited, the share of their (s, a) tried, the"
        " model error (mean total variation between the true row and the model's posterior mean"
        f" over every reachable (s, a); the prior's mean where untried) and the mean absolute"
        f" error of the learnt E^{EMPOWERMENT_HORIZON} against the exact one (nats). Each cell:"
        " mean over seeds, then (the difference from the random explorer); **bold** where a"
        f" one-sided Welch test gives p < {metrics.SIGNIFICANCE} that the explorer beats random"
        " (more visited, less error). Every explorer uses the default reading (try-outs, the"
        " `neighbours` support: the env's declared successors) and learns the try-outs of the"
        " executed action.",
        "",
        "![model error against steps](learning.png)",
        "",
    ]
    for env in envs:
        lines += [f"## {env.label} (`{env.world}`{' ' + env.options if env.options else ''})", ""]
        head = ["explorer", "steps", *(LABELS[name] for name in MEASURES)]
        lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
        for row in rows:
            if row["env"] == env.label:
                cells = [row["explorer"], str(row["steps"]), *(_cell(row, n) for n in MEASURES)]
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    (out / "REPORT.md").write_text("\n".join(lines) + "\n")
