"""Empowerment of states under a transition model: the capacity of the T-step channel, in nats."""

from __future__ import annotations

import numpy as np

from eg_ros.settings import default

from .blahut_arimoto import CapacityResult, blahut_arimoto
from .channel import (
    batched_channels,
    check_channel_fits,
    compose_channels,
    local_channels,
    reachable_states,
)
from .forward_model import ForwardModel
from .work_bounds import fits_every_state, landscape_iterations


def empowerment(
    transitions: np.ndarray,
    state: int,
    horizon: int,
    tolerance: float = default("tolerance"),
    max_iterations: int = default("max_iterations"),
    max_channel_bytes: int = default("max_channel_bytes"),
    stopping: str = default("stopping"),
) -> CapacityResult:
    """Empowerment E^T(state) of (A, S, S) row-stochastic ``transitions``: a CapacityResult of one
    channel."""
    n_actions, n_states, _ = transitions.shape
    check_channel_fits(n_actions, n_states, horizon, 1, max_channel_bytes)
    channel = compose_channels(transitions, state, horizon, 1)
    return blahut_arimoto(channel, tolerance, max_iterations, stopping=stopping)


def empowerment_landscape(
    transitions: np.ndarray,
    horizon: int,
    tolerance: float = default("tolerance"),
    max_iterations: int = default("max_iterations"),
    max_channel_bytes: int = default("max_channel_bytes"),
    stopping: str = default("stopping"),
) -> CapacityResult:
    """Empowerment of every state, (S,) arrays in a CapacityResult: the channels over every state
    in batches that fit memory, or, where those would not fit a landscape's work bound
    (fits_every_state), each state's channel on the states the (A, S, S) ``transitions`` reach
    from it within T steps."""
    n_actions, n_states, _ = transitions.shape
    if fits_every_state(n_states, n_actions, horizon):
        channels = batched_channels(transitions, horizon, max_channel_bytes)
    else:
        support = transitions.any(axis=0)
        reach = [reachable_states(support, state, horizon) for state in range(n_states)]
        channels = local_channels(transitions, horizon, reach.__getitem__)
    parts = [
        blahut_arimoto(batch, tolerance, max_iterations, stopping=stopping) for batch in channels
    ]
    return _joined(parts)


def _joined(parts: list[CapacityResult]) -> CapacityResult:
    """The (S,) arrays of CapacityResults of consecutive states, one after another."""
    return CapacityResult(*(
        np.concatenate([getattr(p, f) for p in parts])
        for f in ("capacity", "gap", "iterations", "source")
    ))


def model_landscape(
    model: ForwardModel,
    horizon: int,
    tolerance: float = default("tolerance"),
    max_iterations: int = default("max_iterations"),
    stopping: str = default("stopping"),
    max_channel_bytes: int = default("max_channel_bytes"),
) -> CapacityResult:
    """Empowerment of every state under a model's posterior mean, (S,) arrays, from the channels
    the model's store composes (:meth:`ForwardModel.landscape_channels`), within the landscape's
    work bound: ``max_iterations`` per channel, or fewer where the bound binds (each state's gap
    says how precise it is); WorkTooLargeError, before any work, where the bound leaves too few."""
    # First as if every channel had one output: refuses at once what nothing could fit, before
    # the store counts its channels' outputs.
    landscape_iterations(model.n_states, model.n_actions, 1, horizon, max_iterations)
    iterations = landscape_iterations(
        model.n_states,
        model.n_actions,
        model.landscape_outputs(horizon),
        horizon,
        max_iterations,
    )
    return _joined([
        blahut_arimoto(channels, tolerance, iterations, stopping=stopping)
        for channels in model.landscape_channels(horizon, max_channel_bytes)
    ])
