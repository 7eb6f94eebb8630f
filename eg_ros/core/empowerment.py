"""Empowerment of states under a transition model: the capacity of the T-step channel, in nats."""

from __future__ import annotations

import numpy as np

from eg_ros.settings import default

from .blahut_arimoto import CapacityResult, blahut_arimoto
from .channel import channel_bytes, check_channel_fits, compose_channels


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
    """Empowerment of every state, (S,) arrays in a CapacityResult; states are batched to fit
    memory."""
    n_actions, n_states, _ = transitions.shape
    check_channel_fits(n_actions, n_states, horizon, 1, max_channel_bytes)
    batch = max(1, min(n_states, max_channel_bytes // channel_bytes(n_actions, n_states, horizon)))
    parts = []
    for first in range(0, n_states, batch):
        starts = np.arange(first, min(first + batch, n_states))
        channels = compose_channels(transitions, starts, horizon, len(starts))
        parts.append(blahut_arimoto(channels, tolerance, max_iterations, stopping=stopping))
    return _joined(parts)


def _joined(parts: list[CapacityResult]) -> CapacityResult:
    """The (S,) arrays of CapacityResults of consecutive states, one after another."""
    return CapacityResult(*(
        np.concatenate([getattr(p, f) for p in parts])
        for f in ("capacity", "gap", "iterations", "source")
    ))


def model_landscape(
    model,
    horizon: int,
    tolerance: float = default("tolerance"),
    max_iterations: int = default("max_iterations"),
    stopping: str = default("stopping"),
) -> CapacityResult:
    """Empowerment of every state under a model's posterior mean, (S,) arrays: the dense model's
    (A, S, S) mean at once, a sparse model's one state at a time over its few states."""
    if hasattr(model, "mean"):
        return empowerment_landscape(
            model.mean(), horizon, tolerance, max_iterations, stopping=stopping
        )
    nothing = np.zeros(0, dtype=np.int64)
    parts = []
    for state in range(model.n_states):
        mean, start, *_ = model.channel_model(
            state, horizon, nothing, nothing, np.zeros((0, model.n_states))
        )
        channel = compose_channels(mean, start, horizon, 1)
        parts.append(blahut_arimoto(channel, tolerance, max_iterations, stopping=stopping))
    return _joined(parts)
