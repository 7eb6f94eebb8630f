"""REPORT.md, measures.json and the figures of a reproduction, computed from its runs only."""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from eg_ros.core.world import GridWorld
from eg_ros.reproduction import figures, metrics, noise_measures, verdicts
from eg_ros.reproduction.experiments import LAVA_HORIZONS, NOISE_LEVELS, Experiment
from eg_ros.reproduction.runner import RunRecord

Runs = dict[str, dict[str, list[RunRecord]]]  # experiment -> variant label -> runs
NULL = "random"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: its figure, words, the quantity measured and its value, the
    verdict of the claim's test, and beside it each explorer's coverage / largest cell share."""

    figure: str
    claim: str
    quantity: str
    value: str
    verdict: str
    beside: str = ""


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
        "least_cell_share": per_run(records, lambda r: metrics.least_cell_share(r.visits)),
        "largest_cell_share": per_run(records, lambda r: metrics.largest_cell_share(r.visits)),
        # A run through the graph keeps no states: its cover time is unknown (NaN).
        "cover_steps": per_run(
            records,
            lambda r: (
                np.nan if r.states is None else metrics.cover_steps(r.states, world.n_states)
            ),
        ),
        # A run through the graph keeps no states: its chosen actions per state are unknown.
        "share_residual": per_run(
            records,
            lambda r: (
                np.nan
                if r.states is None
                else noise_measures.share_residual(
                    world,
                    noise_measures.state_action_counts(r.states, r.actions, world.n_states),
                )
            ),
        ),
        "rightward_skew": per_run(records, lambda r: noise_measures.skews(world, r.visits)[0]),
        "downward_skew": per_run(records, lambda r: noise_measures.skews(world, r.visits)[1]),
        "ms_per_step": per_run(records, lambda r: 1e3 * r.seconds / max(r.spec.steps, 1)),
    }
    if world.grid.lava.any():
        values["lava_ratio"] = per_run(records, lambda r: metrics.lava_ratio(world, r.visits))
    return values


def _fmt(values: np.ndarray) -> str:
    return str(metrics.Summary(values))


def _mean_steps(steps: np.ndarray) -> str:
    """Mean over the runs that covered every state; runs that never did are counted apart."""
    covered = steps[np.isfinite(steps)]
    return f"{covered.mean():.0f}" if covered.size else "never"


def _p(p_value: float | None) -> str:
    return "" if p_value is None else f" (p = {p_value:.3g})"


#: Margins of the claims of no effect (two one-sided tests), each argued in one sentence (the
#: report's header repeats them) and each held against the effect it must tell apart: where the
#: margin is not smaller than that effect, the claim is inconclusive (see verdicts.equivalence).
MARGINS = {
    "uniform": (
        0.10,
        "IG's inner/wall visit ratio within 0.10 of the random walk's: a tenth of the ratio of a"
        " uniform visitation (1), held against EG T=1's own distance from the random walk",
    ),
    "lava": (
        0.20,
        "EG T=1's normalised lava ratio not below IG's by more than 0.20: a fifth of IG's ratio,"
        " held against the avoidance the paper means (IG's ratio less EG T=3's)",
    ),
    "half": (
        0.05,
        "a half's share within 0.05 of the random explorer's: held against EG's own distance from"
        " the random explorer's share, the preference the claim must tell apart",
    ),
}
UNIFORM_MARGIN, LAVA_MARGIN, HALF_MARGIN = (MARGINS[k][0] for k in ("uniform", "lava", "half"))
#: "Still visits every state": every state within twice the random walk's cover time.
COVER_FACTOR = 2.0
#: Fig. 3's measure of the chosen actions: the share of reliable minus noisy chosen actions with
#: the noise's own term taken off (eg_ros.reproduction.noise_measures.share_residual), read
#: against the random explorer's in the same world and seeds.
SHARE = "share_residual"


def _beside(group: dict[str, dict[str, np.ndarray]], labels: list[str]) -> str:
    """Coverage (least over runs) and the largest cell share (most over runs) of each explorer
    of a claim: a preference won by getting stuck shows."""
    parts = []
    for label in labels:
        if label in group:
            values = group[label]
            parts.append(
                f"{label} {float(np.min(values['coverage'])):.2f} /"
                f" {float(np.max(values['largest_cell_share'])):.3f}"
            )
    return "; ".join(parts)


def _stuck(group: dict[str, dict[str, np.ndarray]], labels: list[str]) -> bool:
    """Whether any explorer of ``labels`` (those whose behaviour the claim is about) is stuck."""
    return any(verdicts.is_stuck(group[label]) for label in labels if label in group)


def _effect(first, second, stuck: bool) -> tuple[float | None, str]:
    """The one-sided p that mean(first) is above mean(second), and the claim's verdict."""
    p, opposite = verdicts.directional(first, second)
    return p, verdicts.effect(p, opposite, stuck)


def paper_claims(
    measures: dict[str, dict[str, dict[str, np.ndarray]]], lava_normalised: dict[str, np.ndarray]
) -> list[Claim]:
    """The qualitative claims of the paper, each checked on the measures of the experiments that
    ran, against the null it needs: the random explorer where the paper names none, the IG
    explorer where it compares with IG; claims of no effect by two one-sided tests. Verdicts:
    eg_ros.reproduction.verdicts."""
    claims: list[Claim] = []
    m = measures
    if "open_room" in m:
        room = m["open_room"]
        ig_cv, ig_ratio = room["IG"]["variation"], room["IG"]["inner_to_wall"]
        if NULL in room:
            null_ratio = room[NULL]["inner_to_wall"]
            p = metrics.within_margin(ig_ratio, null_ratio, UNIFORM_MARGIN)
            focus = float(np.mean(room["EG T=1"]["inner_to_wall"]) - np.mean(null_ratio))
            claims.append(
                Claim(
                    "1a",
                    "IG visits states about uniformly in a deterministic world",
                    f"inner/wall visit ratio, IG vs random (uniform), within ±{UNIFORM_MARGIN}"
                    f" (TOST; EG T=1's distance {focus:+.3f}); coefficient of variation of"
                    " visits beside",
                    f"{_fmt(ig_ratio)} vs {_fmt(null_ratio)}{_p(p)}; CV"
                    f" {_fmt(ig_cv)} vs {_fmt(room[NULL]['variation'])}",
                    verdicts.equivalence(p, UNIFORM_MARGIN, focus),
                    _beside(room, ["IG", NULL]),
                )
            )
        p, verdict = _effect(
            room["EG T=1"]["inner_to_wall"], ig_ratio, _stuck(room, ["EG T=1"])
        )
        claims.append(
            Claim(
                "1b",
                "EG visits more empowered states (room centre) more often than wall cells",
                "inner/wall visit ratio, EG T=1 vs IG",
                f"{_fmt(room['EG T=1']['inner_to_wall'])} vs {_fmt(ig_ratio)}{_p(p)}",
                verdict,
                _beside(room, ["EG T=1", "IG"]),
            )
        )
    deterministic = [
        (name, label)
        for name in ("open_room", "two_rooms", "four_rooms")
        if name in m and NULL in m[name]
        for label in m[name]
        if label.startswith("EG") and "predictive" not in label
    ]
    if deterministic:
        ps, opposite, values = [], [], []
        for name, label in deterministic:
            eg, null = m[name][label]["cover_steps"], m[name][NULL]["cover_steps"]
            never = int(np.count_nonzero(~np.isfinite(eg)))
            if not np.isfinite(null).all():  # the null's own cover time unknown: no test
                ps.append(None)
                opposite.append(None)
            else:
                ps.append(1.0 if never else metrics.below_times(eg, null, COVER_FACTOR))
                # The other way: slower than COVER_FACTOR x random's (a run that never covered
                # is).
                opposite.append(
                    0.0 if never
                    else metrics.below_times(null * COVER_FACTOR**2, eg, COVER_FACTOR)
                )
            least = float(np.min(m[name][label]["least_cell_share"]))
            values.append(
                f"{name} {label}: {_mean_steps(eg)} vs {_mean_steps(null)} steps"
                + (f" ({never} run(s) never covered)" if never else "")
                + f", least cell {least:.2f}"
                f" (random {float(np.min(m[name][NULL]['least_cell_share'])):.2f})"
            )
        claims.append(
            Claim(
                "1",
                "EG still visits every state",
                f"steps until every state is visited, EG vs random: below {COVER_FACTOR:g} x"
                " random's (one-sided, on logs, every EG run of the deterministic worlds, Holm);"
                " the least-visited cell's share x S beside (1 = uniform)",
                "; ".join(values),
                verdicts.family(ps, opposite),
                "; ".join(f"{n} {_beside(m[n], [lab])}" for n, lab in deterministic),
            )
        )
    for name in ("two_rooms", "four_rooms"):
        if name in m:
            eg, ig = (
                m[name]["EG T=1"]["empowerment_correlation"],
                m[name]["IG"]["empowerment_correlation"],
            )
            p, verdict = _effect(eg, ig, _stuck(m[name], ["EG T=1"]))
            claims.append(
                Claim(
                    "1c",
                    f"The focus on empowered states remains in walled layouts ({name})",
                    "Spearman correlation of visits with the true 1-step empowerment, EG T=1"
                    " vs IG",
                    f"{_fmt(eg)} vs {_fmt(ig)}{_p(p)}",
                    verdict,
                    _beside(m[name], ["EG T=1", "IG"]),
                )
            )
    if "open_room" in m and "EG T=3" in m["open_room"]:
        first, third = (
            m["open_room"]["EG T=1"]["inner_to_wall"],
            m["open_room"]["EG T=3"]["inner_to_wall"],
        )
        p_more, p_less = metrics.greater(third, first), metrics.greater(first, third)
        p = None if p_more is None else min(1.0, 2 * min(p_more, p_less))
        verdict = verdicts.effect(p, None, _stuck(m["open_room"], ["EG T=1", "EG T=3"]))
        claims.append(
            Claim(
                "1d",
                "The visitation is affected by the empowerment horizon",
                "inner/wall visit ratio, EG T=3 vs EG T=1 (two-sided)",
                f"{_fmt(third)} vs {_fmt(first)}{_p(p)}",
                verdict,
                _beside(m["open_room"], ["EG T=1", "EG T=3"]),
            )
        )
    if lava_normalised:
        claims += _lava_claims(lava_normalised, m.get("lava_room", {}))
    claims += _noise_claims(m)
    if "state_noise_room" in m:
        claims += _halves_claims(m["state_noise_room"])
    return claims


def _lava_claims(lava: dict[str, np.ndarray], group: dict) -> list[Claim]:
    claims = []
    ig = lava["IG"]
    if "EG T=3" in lava:
        p, verdict = _effect(ig, lava["EG T=3"], _stuck(group, ["EG T=3"]))
        claims.append(
            Claim(
                "2c",
                "EG with T = 3 visits lava less than IG",
                "lava ratio normalised by IG's mean, EG T=3 vs IG",
                f"{_fmt(lava['EG T=3'])} vs {_fmt(ig)}{_p(p)}",
                verdict,
                _beside(group, ["EG T=3", "IG"]),
            )
        )
    p = metrics.not_below(lava["EG T=1"], ig, LAVA_MARGIN)
    avoidance = float(np.mean(ig) - np.mean(lava["EG T=3"])) if "EG T=3" in lava else np.inf
    claims.append(
        Claim(
            "2b",
            "EG with T = 1 does not avoid lava (not below IG)",
            f"normalised lava ratio, EG T=1 not below IG by more than {LAVA_MARGIN}"
            f" (non-inferiority, one-sided; T = 3's avoidance {avoidance:.3f})",
            f"{_fmt(lava['EG T=1'])} vs {_fmt(ig)}{_p(p)}",
            verdicts.equivalence(p, LAVA_MARGIN, avoidance),
            _beside(group, ["EG T=1", "IG"]),
        )
    )
    horizons = [t for t in LAVA_HORIZONS if f"EG T={t}" in lava]
    eg_labels = [f"EG T={t}" for t in horizons]
    pairs = list(zip(horizons, horizons[1:]))
    ps = [metrics.greater(lava[f"EG T={a}"], lava[f"EG T={b}"]) for a, b in pairs]
    opposite = [metrics.greater(lava[f"EG T={b}"], lava[f"EG T={a}"]) for a, b in pairs]
    adjusted = metrics.holm(ps)
    means = ", ".join(f"T={t}: {lava[f'EG T={t}'].mean():.3f}" for t in horizons)
    steps = ", ".join(
        f"T={a} > T={b}" + ("" if p is None else f" (p = {p:.2g})")
        for (a, b), p in zip(pairs, adjusted)
    )
    claims.append(
        Claim(
            "2d",
            "The lava ratio falls more and more with the horizon",
            "normalised lava ratio, each horizon below the one before (one-sided Welch, Holm)",
            f"{means}; {steps}",
            verdicts.family(ps, opposite, _stuck(group, eg_labels)),
            _beside(group, eg_labels),
        )
    )
    rest = [metrics.greater(lava["EG T=1"], lava[f"EG T={t}"]) for t in horizons[1:]]
    rest_opposite = [metrics.greater(lava[f"EG T={t}"], lava["EG T=1"]) for t in horizons[1:]]
    adjusted = metrics.holm(rest)
    claims.append(
        Claim(
            "2d",
            "A horizon beyond 1 avoids lava (T = 1 against each longer one)",
            "normalised lava ratio, EG T=1 above each of T=2.. (one-sided Welch, Holm)",
            ", ".join(
                f"T=1 > T={t}" + ("" if p is None else f" (p = {p:.2g})")
                for t, p in zip(horizons[1:], adjusted)
            ),
            verdicts.family(rest, rest_opposite, _stuck(group, eg_labels[1:])),
            _beside(group, eg_labels),
        )
    )
    if "novelty" in lava:
        p, verdict = _effect(lava["novelty"], ig, _stuck(group, ["novelty"]))
        claims.append(
            Claim(
                "2 (text)",
                "A novelty seeker visits lava even more often than IG",
                "normalised lava ratio, novelty vs IG",
                f"{_fmt(lava['novelty'])} vs {_fmt(ig)}{_p(p)}",
                verdict,
                _beside(group, ["novelty", "IG"]),
            )
        )
    return claims


def _noise_claims(m: dict) -> list[Claim]:
    levels = [w for w in NOISE_LEVELS if w in m and NULL in m[w]]
    if not levels:
        return []
    claims = []
    for label, claim, sign in (
        ("IG", "IG takes the noisy actions more often than the random walk", -1),
        ("PE", "PE takes the noisy actions more often than the random walk", -1),
        ("EG T=1", "EG prefers the reliable actions more than the random walk does", 1),
    ):
        values, ps, opposite = [], [], []
        for world in levels:
            own, null = m[world][label][SHARE], m[world][NULL][SHARE]
            values.append(f"p_a={NOISE_LEVELS[world]}: {_fmt(own)} vs {_fmt(null)}")
            ps.append(metrics.greater(sign * own, sign * null))
            opposite.append(metrics.greater(sign * null, sign * own))
        claims.append(
            Claim(
                "3",
                claim + " (at every noise level)",
                "share of chosen down+right minus up+left less the noise's own term"
                " -(q_left sigma_left + q_up sigma_up) (share_residual), vs random in the same"
                " world and seeds (one-sided Welch, Holm)",
                "; ".join(values),
                verdicts.family(ps, opposite, any(_stuck(m[w], [label]) for w in levels)),
                "; ".join(_beside(m[w], [label, NULL]) for w in levels),
            )
        )
    values, ps, opposite = [], [], []
    for world in levels:
        own, null = m[world]["EG T=1"], m[world][NULL]
        for key, name in (("rightward_skew", "right"), ("downward_skew", "down")):
            values.append(
                f"p_a={NOISE_LEVELS[world]} {name}: {_fmt(own[key])} vs {_fmt(null[key])}"
            )
            ps.append(metrics.greater(own[key], null[key]))
            opposite.append(metrics.greater(null[key], own[key]))
    eg_stuck = any(_stuck(m[w], ["EG T=1"]) for w in levels)
    claims.append(
        Claim(
            "3",
            "EG's visits lean to the bottom right, where the reliable actions lead (at every"
            " noise level)",
            "visit-weighted mean x and y from the centre, in halves of the room (y down), EG T=1"
            " vs random, each (one-sided Welch, Holm)",
            "; ".join(values),
            verdicts.family(ps, opposite, eg_stuck),
            "; ".join(_beside(m[w], ["EG T=1", NULL]) for w in levels),
        )
    )
    if len(levels) >= 2:
        xs = np.concatenate([[NOISE_LEVELS[w]] * len(m[w]["EG T=1"][SHARE]) for w in levels])
        ys = np.concatenate([m[w]["EG T=1"][SHARE] - m[w][NULL][SHARE].mean() for w in levels])
        p = metrics.decreasing(xs, -ys)
        claims.append(
            Claim(
                "3b-d",
                "EG prefers the reliable actions more as the noise grows",
                "EG's share_residual less random's, against p_a (Spearman, one-sided)",
                ", ".join(
                    f"{NOISE_LEVELS[w]}: {above_null(m[w], 'EG T=1', SHARE):+.3f}"
                    for w in levels
                )
                + _p(p),
                verdicts.effect(p, metrics.decreasing(xs, ys), eg_stuck),
                "; ".join(_beside(m[w], ["EG T=1"]) for w in levels),
            )
        )
    return claims


def above_null(group: dict, label: str, key: str) -> float:
    """``label``'s mean of measure ``key`` less the random explorer's."""
    return float(group[label][key].mean() - group[NULL][key].mean())


def _halves_claims(room: dict) -> list[Claim]:
    claims = []
    eg_label = next(
        label for label in room if label.startswith("EG") and "predictive" not in label
    )
    eg, ig = room[eg_label]["left_half_share"], room["IG"]["left_half_share"]
    eg_stuck = _stuck(room, [eg_label])
    p, verdict = _effect(eg, ig, eg_stuck)
    claims.append(
        Claim(
            "4",
            f"EG ({eg_label}) spends more time in the noiseless half than IG",
            "share of visits in the left half, EG vs IG",
            f"{_fmt(eg)} vs {_fmt(ig)}{_p(p)}",
            verdict,
            _beside(room, [eg_label, "IG"]),
        )
    )
    if NULL not in room:
        return claims
    null = room[NULL]["left_half_share"]
    p, verdict = _effect(eg, null, eg_stuck)
    claims.append(
        Claim(
            "4",
            f"EG ({eg_label}) prefers the noiseless half",
            "left-half share, EG vs random (whose share is the room's own, not 0.5)",
            f"{_fmt(eg)} vs {_fmt(null)}{_p(p)}",
            verdict,
            _beside(room, [eg_label, NULL]),
        )
    )
    preference = float(np.mean(eg) - np.mean(null))
    for label in ("IG", "PE"):
        share = room[label]["left_half_share"]
        p = metrics.within_margin(share, null, HALF_MARGIN)
        claims.append(
            Claim(
                "4",
                f"{label} does not prefer either half",
                f"left-half share, {label} vs random, within ±{HALF_MARGIN} (TOST; EG's"
                f" preference {preference:+.3f})",
                f"{_fmt(share)} vs {_fmt(null)}{_p(p)}",
                verdicts.equivalence(p, HALF_MARGIN, preference),
                _beside(room, [label, NULL]),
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
                    v.label,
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
            panels,
            folder / name,
            f"Figure {figure}: visitation frequency (mean over runs), each panel its own scale",
            [e.name for e in members],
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
            {k: v for k, v in lava_normalised.items() if not k.startswith("EG")},
            folder / "fig2d_lava_ratio.png",
            {
                k: (int(k.split("T=")[1].split()[0]), v)
                for k, v in lava_normalised.items()
                if k.startswith("EG T=") and "predictive" in k
            },
        )
        written.append("fig2d_lava_ratio.png")
    if "state_noise_room" in measures:
        figures.halves_plot(
            {k: v["left_half_share"] for k, v in measures["state_noise_room"].items()},
            folder / "fig4_halves.png",
            HALF_MARGIN,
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
            f" {setup['runs']} seed(s) per explorer"
            + (f" (seeds {setup['seeds'][0]}-{setup['seeds'][1]})" if "seeds" in setup else "")
            + f", {setup['steps']} steps each, engine"
            f" `{setup['engine']}`, model support `{setup['support']}`, model update"
            f" `{setup.get('update', 'transition')}`, science core {setup['core_version']}. Every"
            " number below is computed from those runs (per-run values in `measures.json`) as"
            " mean ± standard deviation over runs, each claim read against the null it needs"
            " (the random explorer in the same world and seeds, or IG where the paper compares"
            f" with IG). {verdicts.RULES} Beside every verdict: each explorer's coverage (the"
            " least over runs) and largest single-cell share of the visits (the most)."
        ),
        "",
        "**The margins**, stated before the runs:",
        "",
        *[f"- {text}." for _, text in MARGINS.values()],
        "",
        (
            "**The reading.** The paper leaves open what an unvisited (s, a) predicts and what an"
            " executed step teaches the model; this reproduction uses"
            f" `support {setup['support']}` and `update {setup.get('update', 'transition')}` (the"
            " README says why the defaults"
            " are what they are; `reports/fidelity/REPORT.md` measures every claim under each"
            " reading). Every explorer, random included, learns as many observations a step."
        ),
        "",
        (
            "**The noise model** (Section 4.3, Appendix A): with probability p_a the chosen"
            " action is replaced by one drawn uniformly from all five actions, itself included,"
            " so another action is taken with probability 4/5 p_a (`eg_ros/core/world.py`)."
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
        "| Fig. | claim | measured quantity | value | verdict | coverage / largest cell share |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {c.figure} | {c.claim} | {c.quantity} | {c.value} | **{c.verdict}** | {c.beside} |"
        for c in claims
    ]
    named = [c for c in claims if c.verdict != verdicts.HOLDS]
    lines += ["", verdicts.count_line([c.verdict for c in claims]) + (":" if named else ".")]
    lines += [f"- **{c.verdict}**: {c.claim}: {c.value}" for c in named]
    lines += ["", "## Figures", ""] + [f"![{p}]({p})" for p in pictures]
    lines += [
        "",
        "## Every experiment",
        "",
        (
            "Columns: share of states visited; coefficient of variation of the visits; inner/wall"
            " visit ratio; Spearman correlation of visits with the true 1-step empowerment; share"
            " of reliable minus noisy actions; share of visits in the left half; lava ratio (lava"
            " cell visits over other cell visits); steps until every state was visited; the"
            " least-visited cell's share x S (1 = uniform) and the largest cell share;"
            " milliseconds per step. *extra* marks explorers beyond the paper."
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
        "cover_steps",
        "least_cell_share",
        "largest_cell_share",
        "ms_per_step",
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
                elif column == "ms_per_step":
                    cells.append(f"{values[column].mean():.2f}")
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
