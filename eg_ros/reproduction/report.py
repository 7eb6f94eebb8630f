"""REPORT.md, measures.json and the figures of a reproduction, computed from its runs only."""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eg_ros.core.world import GridWorld
from eg_ros.reproduction import figures, metrics
from eg_ros.reproduction.experiments import LAVA_HORIZONS, NOISE_LEVELS, Experiment
from eg_ros.reproduction.runner import RunRecord

Runs = dict[str, dict[str, list[RunRecord]]]  # experiment -> variant label -> runs


@dataclass(frozen=True)
class Claim:
    figure: str
    claim: str
    quantity: str
    value: str
    verdict: str


def group(records: list[RunRecord]) -> Runs:
    runs: Runs = defaultdict(lambda: defaultdict(list))
    for record in records:
        runs[record.spec.experiment][record.spec.label].append(record)
    return runs


def per_run(records: list[RunRecord], measure) -> np.ndarray:
    return np.array([measure(r) for r in records], dtype=float)


def measures_of(experiment: Experiment, records: list[RunRecord]) -> dict[str, np.ndarray]:
    """Every per-run measure of one variant's runs."""
    world = GridWorld.from_preset(experiment.world)
    landscape = metrics.true_empowerment(world)
    values = {
        "coverage": per_run(records, lambda r: metrics.coverage(r.visits)),
        "variation": per_run(records, lambda r: metrics.variation(r.visits)),
        "inner_to_wall": per_run(records, lambda r: metrics.inner_to_wall_ratio(world, r.visits)),
        "empowerment_correlation": per_run(
            records, lambda r: metrics.empowerment_correlation(world, r.visits, landscape)
        ),
        "reliable_minus_noisy": per_run(
            records, lambda r: metrics.reliable_minus_noisy(r.action_counts)
        ),
        "left_half_share": per_run(records, lambda r: metrics.left_half_share(world, r.visits)),
        "seconds_per_step": per_run(records, lambda r: r.seconds / max(r.spec.steps, 1)),
    }
    if world.grid.lava.any():
        values["lava_ratio"] = per_run(records, lambda r: metrics.lava_ratio(world, r.visits))
    return values


def _fmt(values: np.ndarray) -> str:
    return str(metrics.Summary(values))


def _p(p_value: float | None) -> str:
    return "" if p_value is None else f" (p = {p_value:.3g})"


def paper_claims(
    measures: dict[str, dict[str, dict[str, np.ndarray]]], lava_normalised: dict[str, np.ndarray]
) -> list[Claim]:
    """The qualitative claims of the paper, each checked on the measures of the experiments that
    ran."""
    claims: list[Claim] = []
    m = measures
    if "open_room" in m:
        room = m["open_room"]
        ig_cv, ig_ratio = room["IG"]["variation"], room["IG"]["inner_to_wall"]
        uniform = ig_cv.mean() <= metrics.UNIFORM_CV
        claims.append(
            Claim(
                "1a",
                "IG visits states about uniformly in a deterministic world",
                f"IG coefficient of variation of visits (uniform if ≤ {metrics.UNIFORM_CV}); "
                "inner/wall visit ratio",
                f"{_fmt(ig_cv)}; {_fmt(ig_ratio)}",
                "holds" if uniform else "does not hold",
            )
        )
        p = metrics.greater(room["EG T=1"]["inner_to_wall"], ig_ratio)
        claims.append(
            Claim(
                "1b",
                "EG visits more empowered states (room centre) more often than wall cells",
                "inner/wall visit ratio, EG T=1 vs IG",
                f"{_fmt(room['EG T=1']['inner_to_wall'])} vs {_fmt(ig_ratio)}{_p(p)}",
                metrics.verdict(p),
            )
        )
    deterministic = [
        (name, label)
        for name in ("open_room", "two_rooms", "four_rooms")
        if name in m
        for label in m[name]
        if label.startswith("EG") and "predictive" not in label
    ]
    if deterministic:
        least = min(float(m[n][l]["coverage"].min()) for n, l in deterministic)
        claims.append(
            Claim(
                "1",
                "EG still visits every state",
                "smallest share of states visited, any EG run in the deterministic worlds",
                f"{least:.3f}",
                "holds" if least == 1.0 else "does not hold",
            )
        )
    for name in ("two_rooms", "four_rooms"):
        if name in m:
            eg, ig = (
                m[name]["EG T=1"]["empowerment_correlation"],
                m[name]["IG"]["empowerment_correlation"],
            )
            p = metrics.greater(eg, ig)
            claims.append(
                Claim(
                    "1c",
                    f"The focus on empowered states remains in walled layouts ({name})",
                    "Spearman correlation of visits with the true 1-step empowerment, EG T=1"
                    " vs IG",
                    f"{_fmt(eg)} vs {_fmt(ig)}{_p(p)}",
                    metrics.verdict(p),
                )
            )
    if "open_room" in m and "EG T=3" in m["open_room"]:
        first, third = (
            m["open_room"]["EG T=1"]["inner_to_wall"],
            m["open_room"]["EG T=3"]["inner_to_wall"],
        )
        p_more, p_less = metrics.greater(third, first), metrics.greater(first, third)
        p = None if p_more is None else 2 * min(p_more, p_less)
        claims.append(
            Claim(
                "1d",
                "The visitation is affected by the empowerment horizon",
                "inner/wall visit ratio, EG T=3 vs EG T=1 (two-sided)",
                f"{_fmt(third)} vs {_fmt(first)}{_p(p)}",
                metrics.verdict(p),
            )
        )
    if lava_normalised:
        ig = lava_normalised["IG"]
        if "EG T=3" in lava_normalised:
            p = metrics.greater(ig, lava_normalised["EG T=3"])
            claims.append(
                Claim(
                    "2c",
                    "EG with T = 3 visits lava less than IG",
                    "lava ratio normalised by IG's mean, EG T=3 vs IG",
                    f"{_fmt(lava_normalised['EG T=3'])} vs {_fmt(ig)}{_p(p)}",
                    metrics.verdict(p),
                )
            )
        p = metrics.greater(ig, lava_normalised["EG T=1"])
        claims.append(
            Claim(
                "2b",
                "EG with T = 1 does not avoid lava (not below IG)",
                "normalised lava ratio, EG T=1 vs IG",
                f"{_fmt(lava_normalised['EG T=1'])} vs {_fmt(ig)}{_p(p)}",
                metrics.verdict(p, expect_significant=False),
            )
        )
        horizons = [t for t in LAVA_HORIZONS if f"EG T={t}" in lava_normalised]
        xs = np.concatenate([[t] * len(lava_normalised[f"EG T={t}"]) for t in horizons])
        ys = np.concatenate([lava_normalised[f"EG T={t}"] for t in horizons])
        p = metrics.decreasing(xs, ys)
        means = ", ".join(f"T={t}: {lava_normalised[f'EG T={t}'].mean():.3f}" for t in horizons)
        claims.append(
            Claim(
                "2d",
                "The lava ratio falls with the horizon",
                "normalised lava ratio per horizon (Spearman, one-sided)",
                f"{means}{_p(p)}",
                metrics.verdict(p),
            )
        )
        if "novelty" in lava_normalised:
            p = metrics.greater(lava_normalised["novelty"], ig)
            claims.append(
                Claim(
                    "2 (text)",
                    "A novelty seeker visits lava even more often than IG",
                    "normalised lava ratio, novelty vs IG",
                    f"{_fmt(lava_normalised['novelty'])} vs {_fmt(ig)}{_p(p)}",
                    metrics.verdict(p),
                )
            )
    levels = [w for w in NOISE_LEVELS if w in m]
    if levels:
        for label, claim, prefers_reliable in (
            ("IG", "IG takes the noisy actions more often", False),
            ("PE", "PE takes the noisy actions more often", False),
            ("EG T=1", "EG prefers the reliable actions", True),
        ):
            values, ps = [], []
            for world in levels:
                difference = m[world][label]["reliable_minus_noisy"]
                values.append(f"p_a={NOISE_LEVELS[world]}: {_fmt(difference)}")
                ps.append(metrics.greater(difference if prefers_reliable else -difference, 0.0))
            untested = any(p is None for p in ps)
            result = (
                "untested (needs ≥ 2 runs per group)"
                if untested
                else "holds" if all(p < metrics.SIGNIFICANCE for p in ps) else "does not hold"
            )
            claims.append(
                Claim(
                    "3",
                    claim + " (at every noise level)",
                    "share of down+right minus share of up+left",
                    "; ".join(values),
                    result,
                )
            )
        if len(levels) >= 2:
            xs = np.concatenate(
                [[NOISE_LEVELS[w]] * len(m[w]["EG T=1"]["reliable_minus_noisy"]) for w in levels]
            )
            ys = np.concatenate([m[w]["EG T=1"]["reliable_minus_noisy"] for w in levels])
            p = metrics.decreasing(xs, -ys)
            claims.append(
                Claim(
                    "3b-d",
                    "EG prefers the reliable actions more as the noise grows",
                    "EG's reliable-minus-noisy share against p_a (Spearman, one-sided)",
                    ", ".join(
                        f"{NOISE_LEVELS[w]}: {m[w]['EG T=1']['reliable_minus_noisy'].mean():.3f}"
                        for w in levels
                    )
                    + _p(p),
                    metrics.verdict(p),
                )
            )
    if "state_noise_room" in m:
        room = m["state_noise_room"]
        eg_label = next(
            label for label in room if label.startswith("EG") and "predictive" not in label
        )
        eg, ig = room[eg_label]["left_half_share"], room["IG"]["left_half_share"]
        p = metrics.greater(eg, ig)
        claims.append(
            Claim(
                "4",
                f"EG ({eg_label}) spends more time in the noiseless half than IG",
                "share of visits in the left half, EG vs IG",
                f"{_fmt(eg)} vs {_fmt(ig)}{_p(p)}",
                metrics.verdict(p),
            )
        )
        p = metrics.greater(eg, 0.5)
        claims.append(
            Claim(
                "4",
                f"EG ({eg_label}) prefers the noiseless half",
                "left-half share vs 0.5",
                f"{_fmt(eg)}{_p(p)}",
                metrics.verdict(p),
            )
        )
        for label in ("IG", "PE"):
            share = room[label]["left_half_share"]
            p_left, p_right = metrics.greater(share, 0.5), metrics.greater(-share, -0.5)
            p = None if p_left is None else 2 * min(p_left, p_right)
            claims.append(
                Claim(
                    "4",
                    f"{label} does not prefer either half",
                    "left-half share vs 0.5 (two-sided)",
                    f"{_fmt(share)}{_p(p)}",
                    metrics.verdict(p, expect_significant=False),
                )
            )
    return claims


def mean_frequency(records: list[RunRecord]) -> np.ndarray:
    return np.mean([metrics.frequencies(r.visits) for r in records], axis=0)


def write_report(
    folder: Path, experiments: list[Experiment], records: list[RunRecord], setup: dict
) -> list[Claim]:
    """Write REPORT.md, measures.json and the PNG figures into ``folder``; returns the claims."""
    folder.mkdir(parents=True, exist_ok=True)
    runs = group(records)
    measures = {
        e.name: {label: measures_of(e, runs[e.name][label]) for label in runs[e.name]}
        for e in experiments
        if e.name in runs
    }
    lava_normalised = {}
    if "lava_room" in measures:
        ig_mean = metrics.Summary(measures["lava_room"]["IG"]["lava_ratio"]).mean
        lava_normalised = {
            label: values["lava_ratio"] / max(ig_mean, 1e-12)
            for label, values in measures["lava_room"].items()
        }
    claims = paper_claims(measures, lava_normalised)
    pictures = draw_figures(folder, experiments, runs, measures, lava_normalised)
    (folder / "measures.json").write_text(
        json.dumps(
            {
                "setup": setup,
                "experiments": {
                    e: {
                        label: {k: v.tolist() for k, v in values.items()}
                        for label, values in by_label.items()
                    }
                    for e, by_label in measures.items()
                },
                "lava_ratio_normalised": {k: v.tolist() for k, v in lava_normalised.items()},
                "claims": [c.__dict__ for c in claims],
            },
            indent=1,
        )
    )
    (folder / "REPORT.md").write_text(
        markdown(experiments, runs, measures, claims, pictures, setup)
    )
    return claims


def draw_figures(
    folder: Path, experiments: list[Experiment], runs: Runs, measures, lava_normalised
) -> list[str]:
    by_figure: dict[str, list[Experiment]] = defaultdict(list)
    for e in experiments:
        if e.name in runs:
            by_figure[e.figure].append(e)
    written = []
    for figure, members in by_figure.items():
        panels = [
            [
                (
                    f"{e.name}: {v.label}",
                    GridWorld.from_preset(e.world).grid,
                    mean_frequency(runs[e.name][v.label]),
                )
                for v in e.variants
                if v.label in runs[e.name]
            ]
            for e in members
        ]
        name = f"fig{figure}_visitation.png"
        figures.heat_map_figure(
            panels, folder / name, f"Figure {figure}: visitation frequency, one colour scale"
        )
        written.append(name)
    levels = by_figure.get("3", [])
    if levels:
        groups = {
            f"p_a = {NOISE_LEVELS[e.world]}": {
                v.label: np.array([
                    [s / max(r.action_counts.sum(), 1) for s in r.action_counts]
                    for r in runs[e.name][v.label]
                ])
                for v in e.variants
                if v.label in runs[e.name]
            }
            for e in levels
        }
        figures.action_bars(
            groups, folder / "fig3_actions.png", "Figure 3: chosen actions (noise on up and left)"
        )
        written.append("fig3_actions.png")
    if lava_normalised:
        horizons = [t for t in LAVA_HORIZONS if f"EG T={t}" in lava_normalised]
        figures.lava_ratio_plot(
            horizons,
            [lava_normalised[f"EG T={t}"] for t in horizons],
            {
                k: v
                for k, v in lava_normalised.items()
                if not k.startswith("EG T=") or "predictive" in k
            },
            folder / "fig2d_lava_ratio.png",
        )
        written.append("fig2d_lava_ratio.png")
    if "state_noise_room" in measures:
        figures.halves_plot(
            {k: v["left_half_share"] for k, v in measures["state_noise_room"].items()},
            folder / "fig4_halves.png",
        )
        written.append("fig4_halves.png")
    return written


def markdown(
    experiments, runs: Runs, measures, claims: list[Claim], pictures: list[str], setup: dict
) -> str:
    lines = [
        '# Reproduction of "Exploration via Empowerment Gain"',
        "",
        (
            f"Generated by `scripts/reproduce_paper.py` from {setup['runs_total']} runs:"
            f" {setup['runs']} seed(s) per explorer, {setup['steps']} steps each, engine"
            f" `{setup['engine']}`, model support `{setup['support']}`, model update"
            f" `{setup.get('update', 'transition')}`, science core {setup['core_version']}. Every"
            " number below is computed from those runs (per-run values in `measures.json`) as"
            " mean ± standard deviation over runs; a claim holds when a one-sided Welch t-test"
            f" gives p < {metrics.SIGNIFICANCE} unless its row says otherwise."
        ),
        "",
    ]
    if setup.get("quick"):
        lines += [
            (
                "**Quick mode**: far fewer steps and runs than the paper; the verdicts say nothing"
                " about the paper, only that the pipeline works."
            ),
            "",
        ]
    if setup.get("paper_only"):
        lines += [
            (
                "**Paper only** (`--paper-only`): the explorers beyond the paper (predictive EG,"
                " novelty, random) did not run."
            ),
            "",
        ]
    lines += [
        "## The paper's claims",
        "",
        "| Fig. | claim | measured quantity | value | verdict |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {c.figure} | {c.claim} | {c.quantity} | {c.value} | **{c.verdict}** |" for c in claims
    ]
    failing = [c for c in claims if c.verdict == "does not hold"]
    lines += [
        "",
        (
            f"{len(claims) - len(failing)} of {len(claims)} claims hold or are untested; "
            f"{len(failing)} do not hold{':' if failing else '.'}"
        ),
    ]
    lines += [f"- {c.claim}: {c.value}" for c in failing]
    lines += ["", "## Figures", ""] + [f"![{p}]({p})" for p in pictures]
    lines += [
        "",
        "## Every experiment",
        "",
        (
            "Columns: share of states visited; coefficient of variation of the visits; inner/wall"
            " visit ratio; Spearman correlation of visits with the true 1-step empowerment; share"
            " of reliable minus noisy actions; share of visits in the left half; lava ratio (lava"
            " cell visits over other cell visits); milliseconds per step. *extra* marks explorers"
            " beyond the paper."
        ),
        "",
    ]
    columns = (
        "coverage",
        "variation",
        "inner_to_wall",
        "empowerment_correlation",
        "reliable_minus_noisy",
        "left_half_share",
        "lava_ratio",
        "seconds_per_step",
    )
    for e in experiments:
        if e.name not in measures:
            continue
        lines += [
            f"### {e.name} (Fig. {e.figure}, world `{e.world}`)",
            "",
            e.notes,
            "",
            "| explorer | runs | " + " | ".join(columns) + " |",
            "|---" * (len(columns) + 2) + "|",
        ]
        for v in e.variants:
            if v.label not in measures[e.name]:
                continue
            values = measures[e.name][v.label]
            cells = []
            for column in columns:
                if column not in values:
                    cells.append("")
                elif column == "seconds_per_step":
                    cells.append(f"{1000 * values[column].mean():.2f}")
                else:
                    cells.append(_fmt(values[column]))
            label = f"{v.label} *extra*" if v.extra else v.label
            lines.append(f"| {label} | {len(runs[e.name][v.label])} | " + " | ".join(cells) + " |")
        lines.append("")
    seconds = defaultdict(float)
    for e in experiments:
        for label, records in runs.get(e.name, {}).items():
            seconds[label] += sum(r.seconds for r in records)
    total = sum(seconds.values())
    lines += [
        "## Where the time goes",
        "",
        (
            f"Exploration time summed over runs: {total / 60:.1f} CPU-minutes (wall time of this"
            f" reproduction: {setup['wall_seconds'] / 60:.1f} min on {setup['workers']} worker(s),"
            " cached runs count with the time they took when they ran)."
        ),
        "",
        "| explorer | CPU-minutes | share |",
        "|---|---|---|",
    ]
    lines += [
        f"| {label} | {s / 60:.2f} | {s / max(total, 1e-9):.0%} |"
        for label, s in sorted(seconds.items(), key=lambda item: -item[1])
    ]
    lines.append("")
    return "\n".join(lines)
