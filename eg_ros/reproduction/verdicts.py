"""The words of a claim's verdict, from its tests: what a referee accepts.

- ``holds``: the claimed effect is significant (one-sided, p < SIGNIFICANCE; a family that must
  hold at every level or horizon Holm-corrected), by explorers none of which is stuck;
- ``holds (stuck)``: the same, but an explorer the claim is about is stuck (``stuck``): a
  preference won by sitting in one place, counted apart;
- ``reversed``: significant in the opposite direction (two-sided p < SIGNIFICANCE, which is the
  opposite one-sided p below half of it; in a family, any member so, Holm-corrected);
- ``does not hold``: neither;
- ``inconclusive``: a claim of no effect whose margin is not smaller than the effect it must
  separate from, so that even the explorer with the effect would pass it;
- ``untested``: too few runs for a test."""

from __future__ import annotations

import numpy as np

from eg_ros.reproduction import metrics

HOLDS, STUCK, REVERSED, FAILS = "holds", "holds (stuck)", "reversed", "does not hold"
INCONCLUSIVE = "inconclusive"
UNTESTED = "untested (needs ≥ 2 runs per group)"
#: A run is stuck where it leaves more than a tenth of the states unvisited, or spends more than a
#: quarter of its steps in one cell (a uniform walk of the 9 x 9 room spends 1/81 there).
STUCK_COVERAGE, STUCK_CELL_SHARE = 0.9, 0.25
SIGNIFICANCE = metrics.SIGNIFICANCE

RULES = (
    f"A claim of an effect **holds** when a one-sided Welch t-test gives p < {SIGNIFICANCE} (a"
    " family that must hold at every level or horizon: each member, Holm-corrected); it is"
    f" **reversed** when the effect is significant the other way (two-sided p < {SIGNIFICANCE});"
    " otherwise it **does not hold**. A win by an explorer that is stuck in some run (coverage"
    f" below {STUCK_COVERAGE:g}, or more than {STUCK_CELL_SHARE:g} of its visits in one cell) is"
    " **holds (stuck)**, counted apart. A claim of no effect holds when two one-sided tests place"
    " the difference within its margin; it is **inconclusive** when that margin is not smaller"
    " than the effect it must tell apart (the explorer with the effect would pass it too)."
)


def is_stuck(values: dict[str, np.ndarray]) -> bool:
    """Whether some run of an explorer's measures (``coverage``, ``largest_cell_share`` per run)
    is stuck."""
    return bool(
        np.nanmin(values["coverage"]) < STUCK_COVERAGE
        or np.nanmax(values["largest_cell_share"]) > STUCK_CELL_SHARE
    )


def effect(p: float | None, p_opposite: float | None, stuck: bool = False) -> str:
    """The verdict of one directional claim: one-sided ``p`` for the claimed direction,
    ``p_opposite`` for the other."""
    return family([p], [p_opposite], stuck)


def family(
    ps: list[float | None], opposite: list[float | None], stuck: bool = False
) -> str:
    """The verdict of claims that must all hold: one-sided ``ps`` and, member by member, the
    ``opposite`` direction's; Holm within each direction."""
    adjusted = metrics.holm(ps)
    if not adjusted or any(p is None for p in adjusted):
        return UNTESTED
    if all(p < SIGNIFICANCE for p in adjusted):
        return STUCK if stuck else HOLDS
    two_sided = [None if p is None else min(1.0, 2 * p) for p in opposite]
    if any(p is not None and p < SIGNIFICANCE for p in metrics.holm(two_sided)):
        return REVERSED
    return FAILS


def equivalence(p: float | None, margin: float, effect_size: float) -> str:
    """The verdict of a claim of no effect: TOST ``p`` within ``margin``, which must be smaller
    than ``effect_size``, the effect it has to tell apart (an explorer's that has it)."""
    if p is None:
        return UNTESTED
    if not margin < abs(effect_size):
        return INCONCLUSIVE
    return HOLDS if p < SIGNIFICANCE else FAILS


def directional(first: np.ndarray, second: np.ndarray) -> tuple[float | None, float | None]:
    """One-sided p-values that mean(first) is above mean(second), and below it."""
    return metrics.greater(first, second), metrics.greater(second, first)


def count_line(verdicts: list[str]) -> str:
    """'N of M claims hold; ...' naming every kind of verdict that occurs."""
    kinds = [HOLDS, STUCK, REVERSED, FAILS, INCONCLUSIVE, UNTESTED]
    counts = {kind: sum(v == kind for v in verdicts) for kind in kinds}
    others = [
        f"{counts[kind]} {name}"
        for kind, name in (
            (STUCK, "hold only by a stuck explorer"),
            (REVERSED, "are reversed"),
            (FAILS, "do not hold"),
            (INCONCLUSIVE, "are inconclusive"),
            (UNTESTED, "cannot be tested"),
        )
        if counts[kind]
    ]
    return f"{counts[HOLDS]} of {len(verdicts)} claims hold" + (
        "; " + ", ".join(others) if others else ""
    )
