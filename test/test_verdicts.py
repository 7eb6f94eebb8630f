"""A claim's verdict: holds, holds (stuck), reversed, does not hold, inconclusive, untested."""

from __future__ import annotations

import numpy as np

from eg_ros.reproduction import verdicts

RNG = np.random.default_rng(0)
LOW, HIGH = RNG.normal(0.0, 0.01, 10), RNG.normal(1.0, 0.01, 10)
SAME = RNG.normal(0.0, 0.01, 10)


def test_a_significant_effect_holds_and_one_the_other_way_is_reversed():
    assert verdicts.effect(*verdicts.directional(HIGH, LOW)) == verdicts.HOLDS
    assert verdicts.effect(*verdicts.directional(LOW, HIGH)) == verdicts.REVERSED
    assert verdicts.effect(*verdicts.directional(LOW, SAME)) == verdicts.FAILS


def test_a_win_by_a_stuck_explorer_is_counted_apart():
    moving = {"coverage": np.ones(3), "largest_cell_share": np.full(3, 0.02)}
    sitting = {"coverage": np.ones(3), "largest_cell_share": np.array([0.02, 0.3, 0.02])}
    unfinished = {"coverage": np.array([1.0, 0.85, 1.0]), "largest_cell_share": np.full(3, 0.02)}
    assert not verdicts.is_stuck(moving)
    assert verdicts.is_stuck(sitting) and verdicts.is_stuck(unfinished)
    p, opposite = verdicts.directional(HIGH, LOW)
    assert verdicts.effect(p, opposite, stuck=True) == verdicts.STUCK
    # A stuck explorer's loss stays a loss: stuck marks wins only.
    assert verdicts.effect(*verdicts.directional(LOW, HIGH), stuck=True) == verdicts.REVERSED


def test_a_family_holds_only_whole_and_is_reversed_by_any_member_the_other_way():
    up, down = verdicts.directional(HIGH, LOW)
    flat_up, flat_down = verdicts.directional(SAME, LOW)
    assert verdicts.family([up, up], [down, down]) == verdicts.HOLDS
    assert verdicts.family([up, flat_up], [down, flat_down]) == verdicts.FAILS
    assert verdicts.family([up, down], [down, up]) == verdicts.REVERSED
    assert verdicts.family([up, None], [down, None]) == verdicts.UNTESTED


def test_a_margin_not_smaller_than_the_effect_it_must_separate_is_inconclusive():
    assert verdicts.equivalence(0.001, margin=0.05, effect_size=0.2) == verdicts.HOLDS
    assert verdicts.equivalence(0.3, margin=0.05, effect_size=0.2) == verdicts.FAILS
    assert verdicts.equivalence(0.001, margin=0.05, effect_size=-0.03) == verdicts.INCONCLUSIVE
    assert verdicts.equivalence(None, margin=0.05, effect_size=0.2) == verdicts.UNTESTED


def test_the_count_names_every_kind_that_occurs():
    line = verdicts.count_line([verdicts.HOLDS, verdicts.REVERSED, verdicts.STUCK, verdicts.HOLDS])
    assert line == "2 of 4 claims hold; 1 hold only by a stuck explorer, 1 are reversed"
