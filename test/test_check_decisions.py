"""The provenance check of a report (scripts/check_decisions.py): a run in a fresh process of a
checkout takes the actions the in-process core takes, and the first differing step is found."""

from __future__ import annotations

from pathlib import Path

import pytest

import check_decisions


@pytest.mark.parametrize(
    "a, b, first",
    [([0, 1, 2], [0, 1, 2], None), ([0, 1, 2], [0, 3, 2], 1), ([4], [0], 0), ([0, 1], [0], 1)],
)
def test_the_first_differing_step_is_found(a, b, first):
    assert check_decisions.first_difference(a, b) == first


@pytest.mark.process
def test_a_run_in_a_checkout_takes_the_core_s_actions_with_its_effective_settings():
    from eg_ros.core import explore, ExplorerConfig, GridWorld

    import eg_ros

    # The installed core, today's: its numba kernels were compiled at set-up, while the source
    # tree's would compile for a minute and a half in a clean clone.
    installed = Path(eg_ros.__file__).resolve().parents[1]
    settings = {"criterion": "eg", "horizon": 2, "no_such_setting": 3}
    answer = check_decisions.run(installed, "action_noise_small", 4, 120, settings)
    assert answer["unknown"] == ["no_such_setting"]
    assert answer["config"]["horizon"] == 2 and answer["config"]["seed"] == 4
    world = GridWorld.from_preset("action_noise_small", seed=4)
    expected = explore(world, ExplorerConfig(criterion="eg", horizon=2, seed=4), steps=120)
    assert answer["actions"] == [int(a) for a in expected.actions]
    # Today's core given the older run's effective settings back decides the same.
    again = check_decisions.run(installed, "action_noise_small", 4, 120, answer["config"])
    assert again["actions"] == answer["actions"] and again["unknown"] == []
