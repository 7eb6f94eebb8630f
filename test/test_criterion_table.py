"""The criteria table: every criterion once, and a new one is an entry plus its gain function."""

from dataclasses import replace

import numpy as np
import pytest

from eg_ros import settings as settings_module
from eg_ros.core.criteria import (
    CRITERION_TABLE,
    Criterion,
    GainResult,
    GainSettings,
    check_served,
    compute_gains,
    gain_servers,
    served_by,
)
from eg_ros.core.explorer import ExplorerConfig, explore
from eg_ros.core.models import forward_model
from eg_ros.core.world import ACTIONS, GridWorld
from eg_ros.settings import CRITERIA

STAY = ACTIONS.index("stay")


def test_the_table_holds_exactly_the_criteria_the_setting_offers():
    assert tuple(CRITERION_TABLE) == CRITERIA
    assert all(name == entry.name for name, entry in CRITERION_TABLE.items())
    assert gain_servers() == ("empowerment", "model")
    assert served_by("empowerment") == ("eg",)
    assert served_by("model") == ("ig", "pe", "novelty")


def test_a_criterion_asked_of_the_wrong_server_is_refused_naming_who_serves_it():
    assert check_served("ig", "model").name == "ig"
    with pytest.raises(ValueError, match="is answered by model/compute_gains"):
        check_served("ig", "empowerment")
    with pytest.raises(ValueError, match="random is answered by the explorer itself"):
        check_served("random", "model")
    with pytest.raises(ValueError, match="unknown criterion 'psychic'; the criteria are eg, ig"):
        check_served("psychic", "model")


def stay_gains(model, state, settings, sequences, samples, initial_source) -> GainResult:
    """(C,) how many of a candidate's actions are 'stay', nats of nothing: a criterion that
    never moves."""
    assert samples.shape[0] == len(sequences)  # needs_samples: the try-outs came
    return GainResult((sequences == STAY).sum(axis=1).astype(float))


def add_stay_criterion(monkeypatch) -> None:
    """A criterion added as the table says: one entry, one function (and its name among the
    setting's choices, which the settings module holds without the core)."""
    setting = settings_module.SETTINGS["criterion"]
    widened = replace(setting, choices=setting.choices + ("stay",))
    monkeypatch.setitem(settings_module.SETTINGS, "criterion", widened)
    monkeypatch.setitem(CRITERION_TABLE, "stay", Criterion("stay", "model", True, stay_gains))


@pytest.mark.parametrize("objective", ["action", "sequence"])
def test_a_new_criterion_is_one_entry_and_one_function(monkeypatch, objective):
    add_stay_criterion(monkeypatch)
    world = GridWorld.from_preset("open_room", noise="none", seed=1)
    settings = GainSettings(criterion="stay", horizon=2, objective=objective)
    samples = np.zeros((len(settings.candidates(5)), settings.draws, settings.trajectory_length))
    model = forward_model(world.shape, 0.01, "neighbours", "auto")
    gains = compute_gains(model, world.state, settings, samples.astype(int)).gains
    assert np.argmax(gains) == len(gains) - 1  # stay (, stay)
    assert served_by("model")[-1] == "stay" and check_served("stay", "model").needs_samples
    result = explore(world, ExplorerConfig(criterion="stay", horizon=2, objective=objective), 30)
    assert result.action_counts[STAY] == 30
    assert result.visits[world.grid.start] == 30
