"""The work bounds: exact at their boundary, and a refusal that costs nothing whatever the input
(a horizon of 2**40 once froze a node computing 5**horizon)."""

from __future__ import annotations

import signal
from contextlib import contextmanager

import pytest

from eg_ros.core.channel import ChannelTooLargeError, channel_bytes, check_channel_fits
from eg_ros.core.criteria import GainSettings
from eg_ros.core.work_bounds import (
    LANDSCAPE_WORK_BUDGET,
    MAX_HYPOTHETICAL_STATES,
    MIN_LANDSCAPE_ITERATIONS,
    WorkTooLargeError,
    check_hypothetical_states,
    landscape_iterations,
    product_at_most,
    sequence_count,
)
from eg_ros.core.world import action_sequences
from eg_ros.settings import MAX_HORIZON, MAX_SEQUENCES


@contextmanager
def answers_within(seconds: int):
    """Fail, instead of hanging the suite, if the block has not returned after ``seconds``."""

    def hung(*_):
        raise AssertionError(f"no answer within {seconds} s: the bound built the big number")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.parametrize("base", [0, 1, 2, 3, 5, 7, 10])
def test_product_at_most_is_exact_at_the_limit(base):
    for exponent in range(0, 40):
        exact = base**exponent * 3
        for limit in (exact - 1, exact, exact + 1):
            expected = exact if exact <= limit else None
            assert product_at_most(limit, (base, exponent), (3, 1)) == expected, (base, exponent)


def test_huge_exponents_are_refused_without_raising_them():
    with answers_within(5):
        assert product_at_most(2**31, (5, 2**40)) is None
        assert product_at_most(2**31, (5, 2**62), (81, 1)) is None
        assert product_at_most(10, (1, 2**62)) == 1  # 1 ** anything, at no cost
        assert product_at_most(10, (0, 2**62)) == 0


def test_the_freezing_inputs_are_refused_at_once_with_the_bound_named():
    with answers_within(5):
        for horizon in (2**31, 2**40):
            with pytest.raises(ChannelTooLargeError, match=rf"5\^{horizon} action sequences"):
                check_channel_fits(5, 81, horizon)
        with pytest.raises(ValueError, match=f"horizon = {2**40} must be a whole number from 1"):
            GainSettings(horizon=2**40)
        with pytest.raises(WorkTooLargeError, match=f"more than the {MAX_SEQUENCES}"):
            action_sequences(2**40)
        # The sequence objective enumerates 5**T candidates: refused before any is built.
        settings = GainSettings(criterion="ig", objective="sequence", horizon=MAX_HORIZON)
        with pytest.raises(WorkTooLargeError, match="hypothetical states a request may carry"):
            settings.check_work(5, 1)


def test_channel_fits_agrees_with_the_bytes_it_counts():
    limit = channel_bytes(5, 81, 3, 6)
    check_channel_fits(5, 81, 3, 6, max_bytes=limit)  # exactly at the bound: accepted
    with pytest.raises(ChannelTooLargeError, match="more than the"):
        check_channel_fits(5, 81, 3, 6, max_bytes=limit - 1)


def test_sequence_count_and_hypothetical_states_at_their_bounds():
    assert sequence_count(2, 22) == MAX_SEQUENCES
    with pytest.raises(WorkTooLargeError):
        sequence_count(2, 23)
    # candidates x draws x steps, exactly the bound, then one draw more
    assert check_hypothetical_states(2, 2, MAX_HYPOTHETICAL_STATES // 8, 2) == 4
    with pytest.raises(WorkTooLargeError, match="use fewer samples or batches"):
        check_hypothetical_states(2, 2, MAX_HYPOTHETICAL_STATES // 8 + 1, 2)


def test_the_widest_accepted_settings_fit_every_bound():
    # The largest samples and batches the settings accept, on the default horizon: within the
    # bound, so that a value the explorer accepts is never refused by a server.
    GainSettings(samples=10_000, batches=64).check_work(5, 25)


def test_landscape_iterations_shrink_to_the_budget_then_refuse():
    assert landscape_iterations(81, 5, 81, 1, 1000) == 1000
    shrunk = landscape_iterations(81, 5, 81, 4, 1000)
    assert shrunk * 81 * 625 * 81 <= LANDSCAPE_WORK_BUDGET < (shrunk + 1) * 81 * 625 * 81
    assert shrunk >= MIN_LANDSCAPE_ITERATIONS
    with pytest.raises(WorkTooLargeError, match="a landscape at horizon 5 on 10000 states"):
        landscape_iterations(10_000, 5, 61, 5, 1000)
    with answers_within(5), pytest.raises(WorkTooLargeError):
        landscape_iterations(10_000, 5, 61, 2**40, 1000)
