"""The noise study's report: REPORT.md (claims x explorers against the random null, per window),
rows.json (every measure of every world, explorer and window) and tradeoff.png."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from eg_ros.reproduction import metrics
from eg_ros.reproduction.noise_study import FIG3_PREFERENCES, FIG4_PREFERENCES, NULL

LABELS = {
    "rightward_skew": "rightward skew Δ (of half the room)",
    "downward_skew": "downward skew Δ (of half the room)",
    "wall_distance": "wall distance Δ (of the centre's)",
    "share_residual": "share residual Δ",
    "left_half_share": "left-half share Δ",
}


def family(world: str) -> str:
    """A world's name without its room size: fig3_p0.05_9 -> fig3_p0.05."""
    return re.sub(r"_\d+$", "", world)


def summarise(rows: list[dict], window: str = "whole") -> list[dict]:
    """One row per (family, explorer): each preference's mean difference from the null over the
    room sizes, the sizes where it is significant in the claimed direction, the lowest coverage
    and the largest single-cell share of any size."""
    grouped: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        if row["window"] == window:
            grouped.setdefault((family(row["world"]), row["explorer"]), []).append(row)
    summary = []
    for (name, explorer), members in grouped.items():
        preferences = FIG3_PREFERENCES if members[0]["figure"] == "3" else FIG4_PREFERENCES
        entry = {
            "family": name,
            "figure": members[0]["figure"],
            "explorer": explorer,
            "sizes": len(members),
            "coverage": min(r["coverage"] for r in members),
            "largest_cell_share": max(r["largest_cell_share"] for r in members),
        }
        for key in preferences:
            deltas = [r[key + "_vs_null"] for r in members if key + "_vs_null" in r]
            p_values = [r.get(key + "_p") for r in members]
            entry[key] = float(np.mean(deltas)) if deltas else float("nan")
            entry[key + "_significant"] = sum(
                p is not None and p < metrics.SIGNIFICANCE for p in p_values
            )
        summary.append(entry)
    return summary


def _cell(entry: dict, key: str) -> str:
    if explorer_is_null(entry) or not np.isfinite(entry[key]):
        return "—"
    return f"{entry[key]:+.3f} ({entry[key + '_significant']}/{entry['sizes']})"


def explorer_is_null(entry: dict) -> bool:
    return entry["explorer"] == NULL


def table(summary: list[dict], figure: str) -> list[str]:
    """Markdown rows of one figure's summary, by world family then explorer."""
    preferences = FIG3_PREFERENCES if figure == "3" else FIG4_PREFERENCES
    head = ["world", "explorer", *(LABELS[k] for k in preferences), "coverage (min)",
            "largest cell share (max)"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for entry in summary:
        if entry["figure"] != figure:
            continue
        cells = [entry["family"], entry["explorer"], *(_cell(entry, k) for k in preferences)]
        cells += [f"{entry['coverage']:.2f}", f"{entry['largest_cell_share']:.3f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def holds(entry: dict, keys: tuple[str, ...], min_coverage: float = 0.95) -> bool:
    """A claim holds for an explorer when every one of ``keys`` is significant in the claimed
    direction in every room size, while it still covers ``min_coverage`` of every room."""
    return entry["coverage"] >= min_coverage and all(
        entry[k + "_significant"] == entry["sizes"] for k in keys
    )


def tradeoff_figure(path: Path, summary: list[dict], batches: list[int]) -> dict:
    """Coverage against each preference as K varies (T = 1 in Fig. 3 at p = 0.05, T = 2 with the
    sequence objective in Fig. 4); returns the plotted numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    candidates = [
        ("fig3_p0.05", "EG T=1 K={k}", "rightward_skew"),
        ("fig3_p0.05", "EG T=1 K={k}", "downward_skew"),
        ("fig3_p0.1", "EG T=1 K={k}", "rightward_skew"),
        ("fig4", "EG T=2 seq K={k}", "left_half_share"),
    ]
    numbers: dict[str, list] = {}
    for name, pattern, key in candidates:
        points = []
        for k in batches:
            entry = next(
                (e for e in summary if e["family"] == name and e["explorer"] ==
                 pattern.format(k=k)),
                None,
            )
            if entry is not None and np.isfinite(entry[key]):
                points.append((k, entry[key], entry["coverage"], entry["largest_cell_share"]))
        numbers[f"{name}: {LABELS[key]}"] = points
    # A panel needs two values of K to show a trade-off; the others are in the report's table.
    drawn = {title: points for title, points in numbers.items() if len(points) >= 2}
    figure, axes = plt.subplots(
        1, max(1, len(drawn)), figsize=(4.6 * max(1, len(drawn)), 4.2), squeeze=False
    )
    for axis, (title, points) in zip(axes[0], drawn.items()):
        xs, ys = [p[1] for p in points], [p[2] for p in points]
        axis.plot(xs, ys, color="C0", lw=1, zorder=1)
        largest = [p[3] for p in points]
        marks = axis.scatter(xs, ys, c=largest, cmap="magma_r", vmin=0, vmax=1, zorder=2)
        for k, x, y, _ in points:  # each label above its point, away from the line
            axis.annotate(f"K={k}", (x, y), xytext=(0, 7), textcoords="offset points",
                          ha="center", fontsize=8)
        axis.axvline(0.0, color="grey", lw=0.8)
        axis.set_xlabel(title.split(": ", 1)[1] + " vs random", fontsize=8)
        axis.set_ylabel("coverage (lowest of the room sizes)", fontsize=8)
        axis.set_ylim(0.0, 1.1)
        axis.set_title(title.split(": ", 1)[0], fontsize=9)
        figure.colorbar(marks, ax=axis, label="largest cell share (max)", fraction=0.05)
    if not drawn:
        axes[0][0].axis("off")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return numbers


def not_run(runs: list[str]) -> str:
    """Runs named "<world> <explorer> seed <n>", counted per world family and explorer."""
    counts: dict[str, int] = {}
    for run in runs:
        world, rest = run.split(" ", 1)
        key = f"{rest.rsplit(' seed ', 1)[0]} in {family(world)}"
        counts[key] = counts.get(key, 0) + 1
    return "; ".join(f"{key} ({count})" for key, count in counts.items())


def write(
    out: Path,
    rows: list[dict],
    setup: dict,
    long_rows: list[dict] = (),
    mechanism: list[dict] = (),
) -> None:
    """The report of the screen's ``rows``, the verdict runs' ``long_rows`` and the winner's
    curse measured per room size (``mechanism``, from noise_study.winners_curse)."""
    out.mkdir(parents=True, exist_ok=True)
    content = {
        "setup": setup,
        "rows": rows,
        "long_rows": list(long_rows),
        "mechanism": list(mechanism),
    }
    (out / "rows.json").write_text(json.dumps(content, indent=1))
    whole = summarise(rows)
    numbers = tradeoff_figure(out / "tradeoff.png", whole, setup["batches"])
    lines = [
        "# The noise claims (Figs. 3 and 4) against the random explorer",
        "",
        f"{setup['runs']} seeds x {setup['steps']} steps in open rooms of "
        f"{', '.join(map(str, setup['sizes']))} cells a side; K (independent try-out batches per "
        f"candidate, averaged) in {setup['batches']}; core {setup['core_version']}. Made by "
        "`python3 scripts/study_noise.py`.",
        "",
        "Each preference is the explorer's mean minus the random explorer's in the same world "
        "and seeds, averaged over the room sizes; (k/n) counts the sizes where a one-sided Welch "
        f"test gives p < {metrics.SIGNIFICANCE} in the claimed direction. Coverage is the lowest "
        "and the largest single-cell share of the visits the highest of any size, so that a "
        "preference won by getting stuck shows.",
        "",
    ]
    if setup.get("screen not run"):
        lines += [
            f"Screen runs not run yet at this core: {len(setup['screen not run'])} "
            "(`--screen-cached-only` left them out; an earlier core's full screen is in git "
            "history).",
            "",
        ]
    lines += [
        "## Fig. 3: reliable actions (bottom right, away from the walls)",
        "",
        *table(whole, "3"),
        "",
        "## Fig. 4: the noiseless left half",
        "",
        *table(whole, "4"),
        "",
        "## Where the claims hold (every size significant, coverage >= 0.95)",
        "",
    ]
    held_any = False
    for entry in whole:
        if explorer_is_null(entry):
            continue
        keys = tuple(FIG3_PREFERENCES if entry["figure"] == "3" else FIG4_PREFERENCES)
        # Every size of the study, not every size that happened to run.
        held = [k for k in keys if entry["sizes"] == len(setup["sizes"]) and holds(entry, (k,))]
        if held:
            held_any = True
            lines.append(
                f"- {entry['family']}, {entry['explorer']}: "
                + ", ".join(LABELS[k] for k in held)
            )
    if not held_any:
        lines.append("None.")
    if mechanism:
        probe = setup["mechanism"]
        lines += [
            "",
            "## The mechanism: one batch per candidate, the winner's curse (Fig. 3, p_a = 0.05)",
            "",
            f"EG T = 1, K = 1 for {probe['steps']} steps (seeds {probe['seeds']}); then at up to "
            f"{probe['states']} cells per seed visited in the last fifth ({mechanism[0]['states']}"
            f" cells in the {mechanism[0]['size']} x {mechanism[0]['size']} room),"
            f" {probe['draws']} independent batches of 10 try-outs per action, each batch's gain"
            " and its eq. (11) novelty and eq. (12) learning-progress terms (nats; sd across"
            " batches, averaged over cells); the residual is what eqs. (11) and (12) leave of"
            " the gain (Appendix C's dropped term). The pick columns: the share of choices of each"
            " group (reliable: down, right; noisy: up, left; stay) by the argmax of one batch per"
            " action (today's estimator) and of the mean of all the batches (the expectation of"
            " eq. 9), ± its standard error over cells (a cell's batches are not independent"
            " choices).",
            "",
            "| room | group | mean gain | sd | eq. 11 | eq. 12 | residual | one batch picks |"
            " mean gain picks |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for entry in mechanism:
            for group in ("reliable", "noisy", "stay"):
                values = entry[group]
                lines.append(
                    f"| {entry['size']} x {entry['size']} | {group} | "
                    + " | ".join(
                        f"{values[k]:+.2e}"
                        for k in ("mean_gain", "sd_gain", "novelty", "progress", "residual")
                    )
                    + f" | {entry[f'one_batch_picks_{group}']:.2f}"
                    f" ± {entry[f'one_batch_picks_{group}_se']:.2f}"
                    f" | {entry[f'mean_gain_picks_{group}']:.2f}"
                    f" ± {entry[f'mean_gain_picks_{group}_se']:.2f} |"
                )
    if long_rows:
        long = setup["long"]
        lines += [
            "",
            f"## Verdicts at {long['steps']} steps ({long['runs']} seeds, rooms of "
            f"{', '.join(map(str, long['sizes']))})",
            "",
            "The null, today's default (K = 1), the screen's runner-up (K = 4) and the choice "
            "each figure may hinge on (Fig. 3: the horizon T; Fig. 4: executing only a chosen "
            "sequence's first action), on the whole run and on three windows.",
            "",
        ]
        if long.get("not run"):
            lines += [
                f"Not run yet ({len(long['not run'])} runs; `--long-cached-only` left them "
                f"out): {not_run(long['not run'])}.",
                "",
            ]
        for window in ("whole", "first 2000", "middle fifth", "last fifth"):
            part = summarise(list(long_rows), window)
            if part:
                lines += [f"### {window}", "", *table(part, "3"), "", *table(part, "4"), ""]
    lines += ["", "## Time-resolved screen", ""]
    for window in ("first 2000", "middle fifth", "last fifth"):
        part = summarise(rows, window)
        if not part:
            continue
        lines += [f"### {window}", "", *table(part, "3"), "", *table(part, "4"), ""]
    lines += [
        "## The trade-off (tradeoff.png)",
        "",
        "| world | K | preference vs random | coverage (min) | largest cell share (max) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, points in numbers.items():
        for k, preference, coverage, largest in points:
            lines.append(f"| {name} | {k} | {preference:+.3f} | {coverage:.2f} | {largest:.3f} |")
    if len(drawn_panels := [t for t, pts in numbers.items() if len(pts) >= 2]) < len(numbers):
        lines += [
            "",
            "tradeoff.png draws the panels with two values of K or more: "
            + (", ".join(drawn_panels) or "none")
            + ".",
        ]
    lines += ["", "## Cost", "", "| explorer | ms per step (mean over worlds and seeds) |",
              "| --- | --- |"]
    for label, seconds in sorted(setup["seconds_per_step"].items()):
        lines.append(f"| {label} | {1000 * seconds:.2f} |")
    (out / "REPORT.md").write_text("\n".join(lines) + "\n")
