"""A gains request (ComputeGains) in the core's terms, both ways: the request a decision sends,
the GainSettings a server reads from it, and its hypothetical samples (carried in its probe, or
drawn from the model).

Apart from the message conversions (:mod:`.messages`) so that a node that serves no gains (the
gridworld) does not load the criteria, and numba with them."""

from __future__ import annotations

import numpy as np

from eg_ros.core.criteria import GainSettings, draw_predictive
from eg_ros.core.explorer import ExplorerConfig
from eg_ros.core.forward_model import ForwardModel
from eg_ros.core.rng import Stream, generator
from eg_ros.nodes.messages import probe_from_msg
from eg_ros.settings import default
from eg_ros_interfaces.srv import ComputeGains

#: The Blahut-Arimoto settings a gains server adds from its own parameters: a request does not
#: carry them.
SERVER_SETTINGS = ("tolerance", "max_iterations", "stopping", "tie_tolerance")


def gains_request(config: ExplorerConfig, state: int, step: int) -> ComputeGains.Request:
    """The gains request of a decision of ``config`` at ``state``, before step ``step`` (the
    server answers once its posterior holds the steps up to it)."""
    return ComputeGains.Request(
        criterion=config.criterion,
        state=state,
        horizon=config.horizon,
        objective=config.objective,
        gain_mode=config.gain_mode,
        samples=config.samples,
        batches=config.batches,
        seed=config.seed,
        step=step,
        expected_sequence=step,
    )


def request_key(request: ComputeGains.Request) -> tuple:
    """What of a request decides its GainSettings (beside the server's own): its criterion,
    horizon, objective, samples, gain mode and batches, an empty field as its default (0 samples
    or batches: 1). A horizon is not defaulted: 0 is refused, as by every criterion."""
    return (
        request.criterion,
        int(request.horizon),
        request.objective or default("objective"),
        max(1, request.samples),
        request.gain_mode or default("gain_mode"),
        max(1, request.batches),
    )


def request_settings(key: tuple, **server) -> GainSettings:
    """The GainSettings of a request's ``key`` (request_key) with the server's own settings
    (``server``: SERVER_SETTINGS by name); ValueError naming a bad field."""
    criterion, horizon, objective, samples, gain_mode, batches = key
    return GainSettings(
        criterion=criterion,
        horizon=horizon,
        objective=objective,
        samples=samples,
        gain_mode=gain_mode,
        batches=batches,
        **server,
    )


def request_samples(model: ForwardModel, request, settings: GainSettings) -> np.ndarray:
    """(C, n, L) hypothetical samples of a ComputeGains request: drawn from the posterior
    (predictive mode, seeded by the request's seed and step, as the in-process explorer draws them)
    or carried in its probe."""
    if settings.gain_mode == "predictive":
        return draw_predictive(
            model,
            int(request.state),
            settings,
            generator(int(request.seed), Stream.PREDICTIVE, int(request.step)),
        )
    return probe_from_msg(request.probe)
