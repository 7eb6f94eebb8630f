"""The hypothetical samples of a gains request: carried in its probe, or drawn from the model.

Apart from the message conversions (:mod:`.messages`) so that a node that serves no gains (the
gridworld) does not load the criteria, and numba with them."""

from __future__ import annotations

import numpy as np

from eg_ros.core.criteria import GainSettings, draw_predictive
from eg_ros.core.forward_model import ForwardModel
from eg_ros.core.rng import Stream, generator
from eg_ros.nodes.messages import probe_from_msg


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
