"""REPORT.md and figures of the fidelity study, computed from its cached runs only."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from eg_ros.core.world import GridWorld  # noqa: E402
from eg_ros.reproduction import figures, metrics, verdicts  # noqa: E402
from eg_ros.reproduction.fidelity import (  # noqa: E402
    HORIZONS,
    ROOM_SIZES,
    WINDOWS,
    ReadingResult,  # noqa: E402
    coverage_curve,
    frontier_choices,
    robust_count,
    window,
)
from eg_ros.reproduction.report import mean_frequency  # noqa: E402
from eg_ros.reproduction.runner import RunRecord  # noqa: E402


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _legend(ax, size: int) -> None:
    if ax.get_legend_handles_labels()[0]:  # a panel with nothing drawn gets no empty legend
        ax.legend(fontsize=size)


def _room(n: int) -> str:
    return "open_room" if n == 9 else f"room_{n}"


def _select(
    records: list[RunRecord], reading: str, experiment: str, label: str
) -> list[RunRecord]:
    return [
        r
        for r in records
        if r.spec.experiment == f"{reading}|{experiment}" and r.spec.label == label
    ]


def coverage_figure(records: list[RunRecord], readings: list[str], steps: int, path: Path) -> None:
    """Rows: horizons; columns: readings; a line per room size, the mean share of states visited
    (the shaded band reaches down to the least-covering seed)."""
    points = np.unique(np.linspace(0, steps, 41).astype(int))[1:]
    fig, axes = plt.subplots(
        len(HORIZONS),
        len(readings),
        figsize=(3.2 * len(readings), 2.6 * len(HORIZONS)),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    for i, horizon in enumerate(HORIZONS):
        for j, reading in enumerate(readings):
            ax = axes[i][j]
            for k, n in enumerate(ROOM_SIZES):
                runs = _select(records, reading, _room(n), f"EG T={horizon}")
                if not runs:
                    continue
                curves = np.array([coverage_curve(r, points) for r in runs])
                ax.plot(points, curves.mean(0), color=f"C{k}", label=f"{n}x{n}")
                ax.fill_between(points, curves.min(0), curves.mean(0), color=f"C{k}", alpha=0.2)
            ax.set_ylim(0, 1.02)
            ax.set_title(f"{reading}: EG T={horizon}", fontsize=8)
            if j == 0:
                ax.set_ylabel("share of states visited")
            if i == len(HORIZONS) - 1:
                ax.set_xlabel("steps")
    _legend(axes[0][-1], 7)
    _save(fig, path)


def _per_window(records: list[RunRecord], steps: int, measure) -> np.ndarray:
    """(runs, WINDOWS) a measure of each window of each run."""
    edges = np.linspace(0, steps, WINDOWS + 1).astype(int)
    return np.array(
        [[measure(window(r, a, b)) for a, b in zip(edges[:-1], edges[1:])] for r in records]
    )


def shares_figure(records: list[RunRecord], readings: list[str], steps: int, path: Path) -> None:
    """Per noise level: EG T=1's (and IG's) reliable-minus-noisy action share in each window, per
    reading."""
    levels = ("action_noise_small", "action_noise_medium", "action_noise_large")
    centres = (np.arange(WINDOWS) + 0.5) * steps / WINDOWS
    fig, axes = plt.subplots(
        1, len(levels), figsize=(4 * len(levels), 3.2), squeeze=False, sharey=True
    )
    for ax, level in zip(axes[0], levels):
        for k, reading in enumerate(readings):
            for label, style in (("EG T=1", "-"), ("IG", ":")):
                runs = _select(records, reading, level, label)
                if runs:
                    values = _per_window(
                        runs, steps, lambda r: metrics.reliable_minus_noisy(r.action_counts)
                    )
                    ax.plot(
                        centres,
                        values.mean(0),
                        style,
                        color=f"C{k}",
                        marker="o",
                        markersize=3,
                        label=f"{reading}: {label}",
                    )
        ax.axhline(0, color="grey", linewidth=0.8)
        ax.set_title(level, fontsize=9)
        ax.set_xlabel("steps (window centre)")
    axes[0][0].set_ylabel("reliable minus noisy share")
    _legend(axes[0][-1], 6)
    _save(fig, path)


def decomposition_figure(
    records: list[RunRecord], readings: list[str], steps: int, path: Path
) -> None:
    """Per reading: the chosen candidate's novelty (eq. 11) and learning progress (eq. 12) per
    window, EG at T = 1 and T = 3 in the 11 x 11 room."""
    edges = np.linspace(0, steps, WINDOWS + 1).astype(int)
    centres = (edges[:-1] + edges[1:]) / 2
    fig, axes = plt.subplots(
        1, len(readings), figsize=(3.4 * len(readings), 3.0), squeeze=False, sharey=True
    )
    for ax, reading in zip(axes[0], readings):
        for k, horizon in enumerate((1, 3)):
            runs = [
                r
                for r in _select(records, reading, _room(11), f"EG T={horizon}")
                if r.novelty is not None
            ]
            if not runs:
                continue
            for term, style in (("novelty", "-"), ("progress", "--")):
                values = np.array([
                    [np.nanmean(getattr(r, term)[a:b]) for a, b in zip(edges[:-1], edges[1:])]
                    for r in runs
                ])
                ax.plot(centres, values.mean(0), style, color=f"C{k}", label=f"T={horizon} {term}")
        ax.axhline(0, color="grey", linewidth=0.8)
        ax.set_yscale("symlog", linthresh=1e-4)
        ax.set_title(reading, fontsize=8)
        ax.set_xlabel("steps (window centre)")
    axes[0][0].set_ylabel("nats (chosen candidate)")
    _legend(axes[0][-1], 6)
    _save(fig, path)


def heat_maps(records: list[RunRecord], readings: list[str], path: Path) -> None:
    """EG T=3's mean visitation in the 15 x 15 room and the larger lava room, one row per
    reading."""
    panels = []
    for reading in readings:
        row = []
        for experiment, world in (
            (_room(15), "open_room_15"),
            ("lava_room_large", "lava_room_large"),
            ("action_noise_small", "action_noise_small"),
        ):
            label = "EG T=1" if experiment.startswith("action") else "EG T=3"
            runs = _select(records, reading, experiment, label)
            if runs:
                row.append((
                    f"{reading}: {experiment} {label}",
                    GridWorld.from_preset(world).grid,
                    mean_frequency(runs),
                ))
        if row:
            panels.append(row)
    if panels:
        figures.heat_map_figure(
            panels, path, "Visitation frequency (mean over seeds), one colour scale"
        )


def _table(results: list[ReadingResult], attribute: str, with_late: bool) -> list[str]:
    keys = []
    for result in results:
        for claim in getattr(result, attribute):
            if (claim.figure, claim.claim) not in keys:
                keys.append((claim.figure, claim.claim))
    lines = [
        "| Fig. | claim | " + " | ".join(r.reading for r in results) + " |",
        "|---|---|" + "---|" * len(results),
    ]
    for key in keys:
        cells = []
        for result in results:
            whole = {(c.figure, c.claim): c.verdict for c in getattr(result, attribute)}.get(
                key, ""
            )
            cell = "holds" if whole == "holds" else "fails" if whole == "does not hold" else whole
            if with_late:
                late = {(c.figure, c.claim): c.verdict for c in result.late}.get(key, "")
                cell += " / " + (
                    "holds" if late == "holds" else "fails" if late == "does not hold" else late
                )
            cells.append(cell)
        lines.append(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")
    return lines


def _tie(best: str, scores: dict[str, int]) -> str:
    """``, tied with ...`` where other readings score as ``best`` does (the first in the table's
    order is the one taken), else nothing."""
    tied = [name for name, score in scores.items() if score == scores[best] and name != best]
    if not tied:
        return ""
    return (
        f", tied with {', '.join(tied)}: the first of the tied in the table's order is taken for"
        " the runs below, and the choice between them is the unseen seeds' and rooms'"
    )


def findings(
    results: list[ReadingResult],
    scores: dict,
    best: str,
    frontier: dict,
    long: dict,
    mechanism: dict,
) -> list[str]:
    """The study's conclusions as sentences, every number taken from the runs."""
    lines = [
        f"- **Best reading: {best}**{_tie(best, scores)} ({scores[best]} claims hold robustly; "
        + ", ".join(f"{name}: {score}" for name, score in scores.items() if name != best)
        + ")."
    ]
    chosen = next(r for r in results if r.reading == best)
    late = {(c.figure, c.claim): c.verdict for c in chosen.late}
    failing = [
        c for c in chosen.whole if c.verdict != "holds" or late.get((c.figure, c.claim)) != "holds"
    ]
    failing += [c for c in chosen.rooms if c.verdict != "holds"]
    if failing:
        lines.append(
            f"- Under it, {len(failing)} claim(s) do not hold robustly: "
            + "; ".join(f"{c.claim} ({c.value})" for c in failing)
            + "."
        )
    missed = [row for row in long.get("rows", []) if row["all_covered_by"] is None]
    if long.get("rows"):
        reached = [row for row in long["rows"] if row["all_covered_by"] is not None]
        lines.append(
            f"- Coverage over {long['steps']} steps ({long['runs']} seeds): every state of every"
            f" room was visited at {len(reached)} of {len(long['rows'])} (room, horizon) pairs"
            + (
                "; not at "
                + ", ".join(
                    f"{r['size']}x{r['size']} T={r['horizon']} (least {r['least'][-1]:.3f})"
                    for r in missed
                )
                if missed
                else ""
            )
            + "."
        )
    for reading in (next(iter(scores)), best):
        if (reading, 1) in frontier and (reading, 3) in frontier:
            one, three = frontier[reading, 1], frontier[reading, 3]
            lines.append(
                f"- Frontier ({reading}, 11 x 11): EG heads for an unvisited cell at {one[0]:.0%}"
                f" of the frontier decisions at T = 1 (uniform choice: {one[2]:.0%}) but"
                f" {three[0]:.0%} at T = 3 (uniform: {three[2]:.0%})."
            )
    rows = {
        (r["reading"], r["world"], r["horizon"], r["group"]): r for r in mechanism.get("rows", [])
    }
    for reading in (next(iter(scores)), best):
        new, old = rows.get((reading, "open_room_11", 3, "unvisited cell")), rows.get(
            (reading, "open_room_11", 3, "visited cell")
        )
        if new and old:
            why = (
                " Beyond one step, a learnt move is worth the control the rows after it give, and"
                " an unvisited cell's rows give none; the chosen action is also the one executed,"
                " so EG walks back into known cells."
                if new["gain"] < old["gain"]
                else " Here the unvisited cells are not worth less."
            )
            lines.append(
                f"- Why ({reading}, T = 3): learning a move into an unvisited cell gains"
                f" {new['gain']:.3g} nats on average, a move into a visited cell"
                f" {old['gain']:.3g}."
                + why
            )
        noisy = rows.get((reading, "action_noise_small", 1, "noisy (up, left)"))
        reliable = rows.get((reading, "action_noise_small", 1, "reliable (down, right)"))
        if noisy and reliable:
            lines.append(
                f"- Noise ({reading}, p_a = 0.05, T = 1, second half of the probe): mean EG of the"
                f" reliable actions {reliable['gain']:.3g} against {noisy['gain']:.3g} for the"
                f" noisy ones, learning progress {reliable['progress']:.3g} against"
                f" {noisy['progress']:.3g}; the largest gain of each group {reliable['best']:.3g}"
                f" against {noisy['best']:.3g}, and the noisy actions won {noisy['chosen']:.0%} of"
                f" the decisions, the reliable ones {reliable['chosen']:.0%}."
            )
    return lines


def appendix_c_section(
    epsilons: tuple[float, ...] = (1e-2, 1e-3, 1e-4, 1e-5), seed: int = 0
) -> list[str]:
    """Appendix C's approximation on a random 4 x 6 channel moved by epsilon along a random
    direction: the exact gain, its novelty and KL terms, and the dropped residual (computed now,
    nats)."""
    from eg_ros.core.blahut_arimoto import blahut_arimoto
    from eg_ros.core.decomposition import decompose_gain

    rng = np.random.default_rng(seed)
    channel = rng.dirichlet(np.ones(6), size=4)
    direction = rng.dirichlet(np.ones(6), size=4) - channel
    lines = [
        "## How tight Appendix C's approximation is",
        "",
        (
            "Eqs. (11) + (12) drop the term E_{omega' p'}[(1 - alpha) log p], alpha = omega p /"
            " (omega' p'). (Appendix C prints (alpha - 1) in its last two lines; the line before"
            " them, E[log p' - alpha log p] = KL + E[(1 - alpha) log p], gives 1 - alpha, and so"
            " does the check that the three terms add up to the gain.) On a random 4-input,"
            " 6-output channel moved by epsilon along a random direction (capacity-achieving"
            " sources from Blahut-Arimoto to 1e-15 nats), nats:"
        ),
        "",
        "| epsilon | gain | novelty (11) | KL (12) | dropped residual | residual / gain |",
        "|---|---|---|---|---|---|",
    ]
    for epsilon in epsilons:
        channels = np.stack([channel + epsilon * direction, channel])
        parts = decompose_gain(channels, blahut_arimoto(channels, 1e-15, 500_000).source)
        lines.append(
            f"| {epsilon:g} | {parts.gain[0]:.3g} | {parts.novelty[0]:.3g} |"
            f" {parts.progress[0]:.3g} | {parts.residual[0]:.3g} |"
            f" {parts.residual[0] / parts.gain[0]:.2f} |"
        )
    lines += [
        "",
        (
            "The KL term shrinks with the square of the update, the dropped term only linearly:"
            " for small updates the dropped term is the larger part of the gain, not a vanishing"
            " one (the test `test_appendix_c_small_updates_kl_is_second_order"
            "_but_the_dropped_term_is_first_order`"
            " checks this on three channels)."
        ),
        "",
    ]
    return lines


def write(
    folder: Path,
    results: list[ReadingResult],
    records: list[RunRecord],
    setup: dict,
    mechanism: dict,
    confirmation: dict | None = None,
) -> str:
    """Write REPORT.md, claims.json and the figures; returns the name of the best reading.
    ``confirmation``: the readings judged again on seeds and room sizes the study did not see."""
    folder.mkdir(parents=True, exist_ok=True)
    readings = [r.reading for r in results]
    steps = setup["steps"]
    coverage_figure(records, readings, steps, folder / "coverage_vs_steps.png")
    shares_figure(records, readings, steps, folder / "shares_vs_steps.png")
    decomposition_figure(records, readings, steps, folder / "decomposition_vs_steps.png")
    heat_maps(records, readings, folder / "heat_maps.png")
    scores = {r.reading: robust_count(r) for r in results}
    best = max(readings, key=lambda name: scores[name])
    frontier = {}
    for reading in readings:
        for horizon in HORIZONS:
            runs = _select(records, reading, _room(11), f"EG T={horizon}")
            if runs:
                pairs = np.array([frontier_choices(r) for r in runs])
                frontier[reading, horizon] = (
                    pairs[:, 0].mean(),
                    pairs[:, 0].std(ddof=1) if len(runs) > 1 else 0.0,
                    pairs[:, 1].mean(),
                )
    lines = [
        "# Fidelity study: the paper's claims under each reading of what it leaves open",
        "",
        (
            f"Generated by `scripts/study_fidelity.py` from {len(records)} runs: {setup['runs']}"
            f" seeds per explorer, {steps} steps each, core {setup['core_version']}. The runs took"
            f" {setup['cpu_seconds'] / 60:.1f} CPU-minutes of exploring when they ran; this"
            f" report's invocation took {setup['wall_seconds'] / 60:.1f} min on {setup['workers']}"
            " worker(s), runs found in the cache included. Every verdict is computed from those"
            f" runs by the reproduction's stated tests. {verdicts.RULES} Coverage claims hold"
            " where every seed visits every state. The robust score counts the claims that hold"
            " over the whole run and in its last fifth (not those held by a stuck explorer)."
        ),
        "",
    ]
    if setup.get("quick"):
        lines += [
            (
                "**Quick mode**: far fewer steps and seeds than the study; the verdicts only show"
                " that the pipeline works."
            ),
            "",
        ]
    lines += (
        ["## Findings", ""]
        + findings(results, scores, best, frontier, setup.get("long") or {}, mechanism)
        + [""]
    )
    confirmed = {}
    if confirmation:
        confirmed = {r.reading: robust_count(r) for r in confirmation["results"]}
        top = max(confirmed.values())
        leaders = [name for name in readings if confirmed[name] == top]
        again = best if best in leaders else leaders[0]
        ties = [name for name in leaders if name != again]
        first, last = confirmation["seeds"]
        lines += [
            "## The choice on seeds and rooms it was not made on",
            "",
            (
                f"The best reading here was chosen on seeds 1-{setup['runs']} and open rooms of"
                f" {', '.join(map(str, ROOM_SIZES))}. Judged again by the same robust score on"
                f" seeds {first}-{last} and open rooms of"
                f" {', '.join(map(str, confirmation['sizes']))} (the paper's families, the"
                f" room-size claims at those sizes; {confirmation['cpu_seconds'] / 60:.1f}"
                " CPU-minutes): **"
                + (f"{again} again" if again == best else f"{again}, not {best}")
                + "**"
                + (f" (tied with {', '.join(ties)})" if ties else "")
                + "."
            ),
            "",
            "| reading | robust score, study | robust score, unseen seeds and rooms |",
            "|---|---|---|",
        ]
        lines += [f"| {name} | {scores[name]} | {confirmed[name]} |" for name in readings]
        lines += [""]
    lines += ["## Readings", "", "| reading | settings |", "|---|---|"]
    lines += [f"| {name} | `{json.dumps(setup['readings'][name])}` |" for name in readings]
    lines += [
        "",
        "## Claims x readings",
        "",
        (
            "Each cell: the verdict over the whole run / over its last fifth (the time-resolved"
            " check)."
        ),
        "",
    ]
    lines += _table(results, "whole", with_late=True)
    lines += [
        "",
        "Claims checked at every room size (open rooms "
        + ", ".join(f"{n}x{n}" for n in ROOM_SIZES)
        + "; the 15 x 15 lava room):",
        "",
    ]
    lines += _table(results, "rooms", with_late=False)
    lines += [
        "",
        "Robust score (paper claims holding on the whole run and in the last window, plus"
        " room-size claims holding): "
        + ", ".join(f"{name}: {scores[name]}" for name in readings)
        + f". **Best reading: {best}{_tie(best, scores)}.**",
        "",
    ]
    lines += ["## Values", ""]
    for result in results:
        lines += [
            f"### {result.reading}",
            "",
            "| Fig. | claim | quantity | whole run | last window |",
            "|---|---|---|---|---|",
        ]
        late = {(c.figure, c.claim): c for c in result.late}
        for c in result.whole:
            other = late.get((c.figure, c.claim))
            lines.append(
                f"| {c.figure} | {c.claim} | {c.quantity} | {c.value} |"
                f" {other.value if other else ''} |"
            )
        lines += [f"| {c.figure} | {c.claim} | {c.quantity} | {c.value} | |" for c in result.rooms]
        lines.append("")
    long = setup.get("long") or {}
    if long.get("rows"):
        points = long["points"]
        lines += [
            "## The coverage target over a full-length run",
            "",
            (
                f"Best reading ({long['reading']}), EG in every open room, {long['runs']} seed(s)"
                f" x {long['steps']} steps: the least share of states visited over seeds after"
                " each number of steps, and the step by which every seed had visited every state."
            ),
            "",
            "| room | T | " + " | ".join(f"{p} steps" for p in points) + " | every state by |",
            "|---|---|" + "---|" * (len(points) + 1),
        ]
        for row in long["rows"]:
            by = row["all_covered_by"]
            lines.append(
                f"| {row['size']}x{row['size']} | {row['horizon']} | "
                + " | ".join(f"{v:.3f}" for v in row["least"])
                + f" | {by if by else 'not reached'} |"
            )
        lines.append("")
    lines += [
        "## Mechanism: where EG heads at the frontier",
        "",
        (
            "Share of frontier decisions (some action heads for a cell not yet visited) at which"
            " EG chose such an action, 11 x 11 room, mean ± sd over seeds, beside the share a"
            " uniform choice would give:"
        ),
        "",
        "| reading | " + " | ".join(f"T={t}" for t in HORIZONS) + " |",
        "|---|" + "---|" * len(HORIZONS),
    ]
    for reading in readings:
        cells = [
            (
                f"{frontier[(reading, t)][0]:.3f} ± {frontier[(reading, t)][1]:.3f} (uniform "
                f"{frontier[(reading, t)][2]:.3f})"
                if (reading, t) in frontier
                else ""
            )
            for t in HORIZONS
        ]
        lines.append(f"| {reading} | " + " | ".join(cells) + " |")
    if mechanism:
        lines += [
            "",
            (
                "The decomposition of eqs. (10)-(12) per group of candidates (instrumented runs,"
                f" {mechanism['setup']}): in the 11 x 11 room at frontier decisions, the"
                " candidates heading for an unvisited cell against the others; in the p_a = 0.05"
                " noise room, the noisy actions against the reliable ones. Mean over decisions of"
                " the EG, its novelty (eq. 11), its source-weighted learning progress (eq. 12)"
                " and the residual Appendix C drops, nats; then the group's largest gain (mean"
                " over decisions) and the share of decisions a candidate of the group won:"
            ),
            "",
            (
                "| reading | world | T | candidates | gain | novelty | progress | residual |"
                " largest gain | won | decisions |"
            ),
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for row in mechanism["rows"]:
            lines.append(
                f"| {row['reading']} | {row['world']} | {row['horizon']} | {row['group']} |"
                f" {row['gain']:.4g} | {row['novelty']:.4g} | {row['progress']:.4g} |"
                f" {row['residual']:.4g} | {row['best']:.4g} | {row['chosen']:.3f} | {row['n']} |"
            )
    lines += [
        "",
        "## Figures",
        "",
        "![coverage](coverage_vs_steps.png)",
        "",
        "![shares](shares_vs_steps.png)",
        "",
        "![decomposition](decomposition_vs_steps.png)",
        "",
        "![heat maps](heat_maps.png)",
        "",
    ]
    lines += appendix_c_section()
    (folder / "REPORT.md").write_text("\n".join(lines))
    (folder / "claims.json").write_text(
        json.dumps(
            {
                "setup": setup,
                "scores": scores,
                "best": best,
                "confirmation_scores": confirmed,
                "readings": {
                    r.reading: {
                        "whole": [c.__dict__ for c in r.whole],
                        "late": [c.__dict__ for c in r.late],
                        "rooms": [c.__dict__ for c in r.rooms],
                    }
                    for r in results
                },
            },
            indent=1,
            default=str,
        )
    )
    return best
