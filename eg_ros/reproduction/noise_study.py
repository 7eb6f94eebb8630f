"""The noise study: Figs. 3 and 4 under the estimator's variance (K batches) and the other open
choices, measured against the random explorer in the same worlds and seeds.

Every world is an open room of one of several sizes with one of the paper's noise models. Each
explorer's preference (bottom-right skew, wall distance, left-half share, the share residual) is
reported as its difference from the random explorer's, with a one-sided Welch test, beside its
coverage and largest single-cell share. Measures are taken on the whole run and on three windows
(the first 2,000 steps, the middle fifth, the last fifth)."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from eg_ros.core.world import ACTION_NOISE_LEVELS, GridWorld, noise_spec
from eg_ros.reproduction import metrics, noise_measures
from eg_ros.reproduction.runner import RunRecord, RunSpec

ROOM_SIZES = (7, 9, 11)
NULL = "random"
#: The Fig. 3 preferences and their expected sign relative to the random explorer.
FIG3_PREFERENCES = {
    "rightward_skew": 1,
    "downward_skew": 1,
    "wall_distance": 1,
    "share_residual": 1,
}
FIG4_PREFERENCES = {"left_half_share": 1}
FIRST_WINDOW = 2000


def room_map(size: int) -> str:
    return "open_room" if size == 9 else f"open_room_{size}"


def strict_noise(level: str) -> str:
    """The paper's "a random action a' is performed instead" read as a' != a: the same as
    replacing by a uniform draw of all five actions with probability 5/4 p (JSON noise)."""
    p_a = ACTION_NOISE_LEVELS[level]
    return json.dumps({"up": 1.25 * p_a, "left": 2.5 * p_a})


@dataclass(frozen=True)
class World:
    """One world of the study: a room size and a noise (preset name or JSON)."""

    figure: str
    name: str
    size: int
    noise: str


def worlds(sizes: tuple[int, ...] = ROOM_SIZES) -> list[World]:
    """Fig. 3 at the three noise levels (and the strict noise model at p_a = 0.05) and Fig. 4, in
    every room size."""
    found = []
    for size in sizes:
        for level, p_a in ACTION_NOISE_LEVELS.items():
            found.append(World("3", f"fig3_p{p_a}_{size}", size, level))
        found.append(World("3", f"fig3_p0.05_strict_{size}", size, strict_noise("action_small")))
        found.append(World("4", f"fig4_{size}", size, "state_dependent"))
    return found


def _eg(horizon: int, batches: int, **settings) -> tuple[str, dict]:
    label = f"EG T={horizon}" + (" seq" if settings.get("objective") == "sequence" else "")
    extra = "".join(f" {k}={v}" for k, v in settings.items() if k != "objective")
    return f"{label} K={batches}{extra}", {
        "criterion": "eg",
        "horizon": horizon,
        "batches": batches,
        **settings,
    }


#: The reading that holds Fig. 4's claim where the default does not (reports/noise/verdicts):
#: EG over sequences of T = 2 that executes only a chosen sequence's first action. config/ ships
#: it as a parameter file.
FIG4_FIRST_ACTION = _eg(2, 1, objective="sequence", sequence_execution="first")


def explorers(world: World, batches: tuple[int, ...]) -> dict[str, dict]:
    """The explorers run in ``world``: the null, IG, and EG under each K and the crossings that the
    figure's claim depends on (see the report for why each crossing is there)."""
    found = dict([(NULL, {"criterion": "random"}), ("IG", {"criterion": "ig"})])
    strict = "strict" in world.name
    if world.figure == "3":
        # Fig. 3's EG explorer is T = 1; the caption's "depends on the empowerment's horizon" asks
        # for T = 2, 3 too. Every K at T = 1; the extremes of K at T = 2, 3.
        found.update(_eg(1, k) for k in batches)
        if not strict:
            found.update(_eg(t, k) for t in (2, 3) for k in (batches[0], min(batches[-1], 4)))
        if world.noise == "action_small":
            # The other estimator axes, at the lowest noise, where the claim failed.
            found.update(_eg(1, 1, samples=s) for s in (1, 100))
            found.update(
                _eg(1, k, gain_mode="predictive")
                for k in sorted({batches[0], min(batches[-1], 4), batches[-1]})
            )
            # Ties are frequent where the model is still flat: the first action in order (left,
            # the noisiest one) takes them all, the seeded draw spreads them.
            found.update([_eg(1, batches[0], tie_break="first")])
    else:
        # Fig. 4 uses the Appendix B objective at T = 2; the action objective and T = 3 beside it,
        # and both ways of executing a chosen sequence.
        found.update(_eg(2, k, objective="sequence") for k in batches)
        found.update(
            _eg(2, k, objective="sequence", sequence_execution="first")
            for k in (batches[0], batches[-1])
        )
        found.update([_eg(2, batches[0], objective="sequence", tie_break="first")])
        found.update(_eg(t, k) for t in (2, 3) for k in (batches[0], min(batches[-1], 4)))
    if strict:
        found = {
            label: settings
            for label, settings in found.items()
            if "T=1" in label or label in (NULL, "IG")
        }
    return found


def specifications(
    runs: int, steps: int, batches: tuple[int, ...], sizes: tuple[int, ...] = ROOM_SIZES
) -> list[RunSpec]:
    """Every run of the study, seeds 1..runs."""
    specs = []
    for world in worlds(sizes):
        for label, settings in explorers(world, batches).items():
            for seed in range(1, runs + 1):
                specs.append(
                    RunSpec(
                        world.name,
                        room_map(world.size),
                        label,
                        settings,
                        seed,
                        steps,
                        noise=world.noise,
                    )
                )
    return specs


def windows(steps: int) -> dict[str, slice]:
    """The time windows of a run of ``steps``: whole, first 2,000, middle fifth, last fifth."""
    fifth = steps // 5
    found = {"whole": slice(0, steps), "last fifth": slice(steps - fifth, steps)}
    if steps > FIRST_WINDOW:
        found["first 2000"] = slice(0, FIRST_WINDOW)
        found["middle fifth"] = slice(2 * fifth, 3 * fifth)
    return found


def run_measures(world: GridWorld, record: RunRecord, window: slice) -> dict[str, float]:
    """The noise measures of one run in ``window``; coverage counts every state reached by the
    window's end."""
    values = noise_measures.measures(world, record.states[window], record.actions[window])
    values["coverage"] = metrics.coverage(
        np.bincount(record.states[: window.stop], minlength=world.n_states)
    )
    return values


def evaluate(records: list[RunRecord], steps: int, study_worlds: list[World]) -> list[dict]:
    """One row per (world, explorer, window): each measure's mean and sd over seeds and, for the
    preferences, its difference from the null's mean with the one-sided Welch p-value."""
    by_world: dict[str, dict[str, list[RunRecord]]] = {}
    for record in records:
        by_world.setdefault(record.spec.experiment, {}).setdefault(record.spec.label, []).append(
            record
        )
    figure_of = {w.name: w.figure for w in study_worlds}
    rows = []
    for name, explorers_of in by_world.items():
        first = next(iter(explorers_of.values()))[0].spec
        world = GridWorld.from_preset(first.world, noise=noise_spec(first.noise))
        figure = figure_of[name]
        preferences = FIG3_PREFERENCES if figure == "3" else FIG4_PREFERENCES
        for window_name, window in windows(steps).items():
            values = {
                label: {
                    key: np.array([run_measures(world, r, window)[key] for r in runs])
                    for key in noise_measures.MEASURE_NAMES
                }
                for label, runs in explorers_of.items()
            }
            null = values.get(NULL)
            for label, measured in values.items():
                row = {
                    "world": name,
                    "figure": figure,
                    "explorer": label,
                    "window": window_name,
                    "runs": len(explorers_of[label]),
                }
                for key, per_run in measured.items():
                    row[key] = float(np.mean(per_run))
                    row[key + "_sd"] = float(np.std(per_run, ddof=1)) if len(per_run) > 1 else 0.0
                for key, sign in preferences.items():
                    if null is None or label == NULL:
                        continue
                    row[key + "_vs_null"] = float(np.mean(measured[key]) - np.mean(null[key]))
                    p = metrics.greater(sign * measured[key], sign * null[key])
                    row[key + "_p"] = p
                rows.append(row)
    return rows


def seconds_per_step(records: list[RunRecord]) -> dict[str, float]:
    """Mean exploring seconds per step of each explorer label, over every world and seed."""
    totals: dict[str, list[float]] = {}
    for record in records:
        totals.setdefault(record.spec.label, []).append(record.seconds / max(record.spec.steps, 1))
    return {label: float(np.mean(values)) for label, values in totals.items()}


def long_readings(figure: str) -> dict[str, dict]:
    """The readings judged at the paper's length, most important first: the null, today's default
    (K = 1), the screen's runner-up (K = 4), and per figure the choice its claim may hinge on
    (Fig. 3: the horizon, which its caption names; Fig. 4: executing only a sequence's first
    action, the screen's best left-half share)."""
    if figure == "3":
        chosen = [_eg(1, 1), _eg(1, 4), _eg(2, 1), _eg(3, 1)]
    else:
        sequence = {"objective": "sequence"}
        chosen = [
            _eg(2, 1, **sequence),
            _eg(2, 4, **sequence),
            FIG4_FIRST_ACTION,
        ]
    return {NULL: {"criterion": "random"}, **dict(chosen)}


def long_specifications(runs: int, steps: int, sizes: tuple[int, ...]) -> list[RunSpec]:
    """The verdict runs: long_readings() in Fig. 3 at p_a = 0.05, the noise level where the
    default's preference had the wrong sign, and in Fig. 4, seeds 1..runs."""
    specs = []
    for world in worlds(sizes):
        if not world.name.startswith(("fig3_p0.05_", "fig4_")) or "strict" in world.name:
            continue
        for label, settings in long_readings(world.figure).items():
            for seed in range(1, runs + 1):
                specs.append(
                    RunSpec(
                        world.name,
                        room_map(world.size),
                        label,
                        settings,
                        seed,
                        steps,
                        noise=world.noise,
                    )
                )
    return specs


def winners_curse(
    size: int, noise: str, seeds: tuple[int, ...], steps: int, draws: int = 64, states: int = 20
) -> dict:
    """The mechanism measured: after ``steps`` of EG (T = 1, K = 1), at ``states`` cells visited
    late in the run, ``draws`` independent batches of try-outs per action, each batch's gain and
    its eqs. (11) and (12) terms, nats. Returns, per action group (reliable: down, right; noisy:
    up, left; stay), the mean gain, its sd across batches, the mean novelty and progress terms and
    what they leave of the gain (the approximation's residual), and how often the argmax of one
    batch per action, and of the mean of all the batches, picks each group, with the binomial
    standard error of each share (over cells: a cell's batches are not independent choices)."""
    from eg_ros.core.criteria import GainSettings, compute_gains
    from eg_ros.core.explorer import Explorer, ExplorerConfig
    from eg_ros.core.world import ACTIONS

    reliable = [ACTIONS.index("down"), ACTIONS.index("right")]
    noisy = [ACTIONS.index("up"), ACTIONS.index("left")]
    stay = [ACTIONS.index("stay")]
    settings = GainSettings("eg", 1)
    gains, novelty, progress = [], [], []
    for seed in seeds:
        world = GridWorld.from_preset(room_map(size), noise=noise_spec(noise), seed=seed)
        explorer = Explorer(world, ExplorerConfig(criterion="eg", horizon=1, seed=seed))
        for _ in range(steps):
            explorer.step()
        late = np.unique(explorer.result.states[-steps // 5:])
        picked = np.random.default_rng(seed).choice(late, min(states, len(late)), replace=False)
        for state in picked:
            world.state = int(state)
            per_state = []
            for draw in range(draws):
                world.step_count = steps + 1 + draw  # a fresh probe per batch
                result = compute_gains(
                    explorer.model, int(state), settings, world.probe(10)[:, :, None]
                )
                parts = result.decomposition()
                per_state.append((result.gains, parts.novelty, parts.progress))
            g, n, p = (np.array([row[i] for row in per_state]) for i in range(3))
            gains.append(g)
            novelty.append(n)
            progress.append(p)
    gains, novelty, progress = np.array(gains), np.array(novelty), np.array(progress)

    def group(indices: list[int]) -> dict:
        mean_gain = float(gains[:, :, indices].mean())
        terms = float(novelty[:, :, indices].mean()), float(progress[:, :, indices].mean())
        return {
            "mean_gain": mean_gain,
            "sd_gain": float(gains[:, :, indices].std(axis=1).mean()),
            "novelty": terms[0],
            "progress": terms[1],
            "residual": mean_gain - sum(terms),
        }

    one_batch = gains.argmax(axis=2)  # (states, draws): the choice from one batch per action
    expected = gains.mean(axis=1).argmax(axis=1)  # (states,): the choice on the mean gain
    found = {"states": int(len(gains)), "draws": draws}
    for name, indices in (("reliable", reliable), ("noisy", noisy), ("stay", stay)):
        found[name] = group(indices)
        for estimator, choices in (("one_batch", one_batch), ("mean_gain", expected)):
            share = float(np.isin(choices, indices).mean())
            # Per cell for the one-batch estimator: its share of draws, one value a cell.
            per_cell = np.isin(choices, indices).reshape(len(gains), -1).mean(axis=1)
            error = (
                float(per_cell.std(ddof=1) / np.sqrt(len(per_cell))) if len(per_cell) > 1 else 0.0
            )
            found[f"{estimator}_picks_{name}"] = share
            found[f"{estimator}_picks_{name}_se"] = error
    return found
