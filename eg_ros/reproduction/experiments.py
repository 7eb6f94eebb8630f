"""The experiment families of the paper (Section 4, Appendices A and B) as data.

Every experiment is one world and a list of variants (explorer settings). Variants marked ``extra``
go beyond the paper: the predictive (no-oracle) EG mode and the novelty and random baselines."""

from __future__ import annotations

from dataclasses import dataclass

#: The paper's noise levels p_a (noise on "up" with p_a, on "left" with 2 p_a).
NOISE_LEVELS = {"action_noise_small": 0.05, "action_noise_medium": 0.1, "action_noise_large": 0.2}
LAVA_HORIZONS = (1, 2, 3, 4)


@dataclass(frozen=True)
class Variant:
    """One explorer: a label for tables and figures, and its ExplorerConfig settings (seed
    aside)."""

    label: str
    settings: dict
    extra: bool = False


@dataclass(frozen=True)
class Experiment:
    """A world (a preset of :data:`eg_ros.core.world.WORLD_PRESETS`) explored by every variant."""

    name: str
    figure: str
    world: str
    variants: tuple[Variant, ...]
    notes: str = ""

    def variant(self, label: str) -> Variant:
        return next(v for v in self.variants if v.label == label)


def _ig() -> Variant:
    return Variant("IG", {"criterion": "ig"})


def _pe() -> Variant:
    return Variant("PE", {"criterion": "pe"})


def _eg(horizon: int, **settings) -> Variant:
    label = f"EG T={horizon}" + (" sequence" if settings.get("objective") == "sequence" else "")
    return Variant(label, {"criterion": "eg", "horizon": horizon, **settings})


def _extras(horizon: int, **settings) -> tuple[Variant, ...]:
    predictive = _eg(horizon, gain_mode="predictive", **settings)
    return (
        Variant(predictive.label + " predictive", predictive.settings, extra=True),
        Variant("novelty", {"criterion": "novelty"}, extra=True),
        Variant("random", {"criterion": "random"}, extra=True),
    )


def paper_experiments() -> list[Experiment]:
    """Every experiment family of the paper, in the order of its figures."""
    experiments = [
        Experiment(
            "open_room",
            "1",
            "open_room",
            (_ig(), _eg(1), _eg(2), _eg(3), *_extras(1)),
            "Fig. 1a/b/d: IG versus EG and EG's horizon in a deterministic open room",
        ),
        Experiment(
            "two_rooms",
            "1",
            "two_rooms",
            (_ig(), _eg(1), *_extras(1)),
            "Fig. 1c: a walled layout (two rooms and a door)",
        ),
        Experiment(
            "four_rooms",
            "1",
            "four_rooms",
            (_ig(), _eg(1), *_extras(1)),
            "Fig. 1c: a walled layout (four rooms)",
        ),
        Experiment(
            "lava_room",
            "2",
            "lava_room",
            (_ig(), *(_eg(t) for t in LAVA_HORIZONS), *_extras(3)),
            "Fig. 2: lava sinks with an unobserved random reset",
        ),
    ]
    for world, p_a in NOISE_LEVELS.items():
        experiments.append(
            Experiment(
                world,
                "3",
                world,
                (_ig(), _pe(), _eg(1), *_extras(1)),
                f"Fig. 3: noise on up (p = {p_a}) and left (p = {2 * p_a})",
            )
        )
    experiments.append(
        Experiment(
            "state_noise_room",
            "4",
            "state_noise_room",
            (_ig(), _pe(), _eg(2, objective="sequence"), *_extras(2, objective="sequence")),
            "Fig. 4: left half noiseless, right half noise 0.1 to 0.4 (Appendix B objective)",
        )
    )
    return experiments


def select(experiments: list[Experiment], names: list[str] | None) -> list[Experiment]:
    """The experiments named (all for None); ValueError naming unknown ones and the valid names."""
    if not names:
        return experiments
    known = {e.name: e for e in experiments}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(
            f"unknown experiment(s) {', '.join(unknown)}; experiments are {', '.join(known)}"
        )
    return [known[n] for n in names]
