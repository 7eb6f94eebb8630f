#!/usr/bin/env python3
"""The learnt empowerment landscape of a dense model (the `neighbours` support) on open rooms of
several sizes: seconds, and the iterations per channel the work bound grants. A room whose
channels over every state fit the bound composes them so, in batches; a larger one composes each
state's channel on the cells it reaches (eg_ros.core.work_bounds.fits_every_state).

    PYTHONPATH=. .venv/bin/python bench/benchmark_landscape.py [--sides 9 20 40] [--horizon 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from eg_ros.core.empowerment import model_landscape
from eg_ros.core.gridmap import open_room_text, parse_map
from eg_ros.core.models import forward_model
from eg_ros.core.work_bounds import fits_every_state, landscape_iterations
from eg_ros.core.world import GridWorld


def learnt_model(side: int, steps: int):
    """A dense model of the side x side room (up noisy) after ``steps`` random steps."""
    world = GridWorld(parse_map(open_room_text(side)), noise={"up": 0.2}, seed=1)
    model = forward_model(world.shape, 0.01, "neighbours", "dense")
    rng = np.random.default_rng(0)
    for _ in range(steps):
        transition = world.step(int(rng.integers(5)))
        model.update(transition.state, transition.action, transition.next_state)
    return model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sides", type=int, nargs="+", default=[9, 20, 40])
    parser.add_argument("--horizon", type=int, default=2)
    parser.add_argument("--steps", type=int, default=2000, help="random steps the model learns")
    arguments = parser.parse_args()
    model_landscape(learnt_model(5, 100), arguments.horizon)  # the kernels' first call
    for side in arguments.sides:
        model = learnt_model(side, arguments.steps)
        every = fits_every_state(model.n_states, model.n_actions, arguments.horizon)
        iterations = landscape_iterations(
            model.n_states, model.n_actions, model.landscape_outputs(arguments.horizon),
            arguments.horizon, 10_000,
        )  # fmt: skip
        started = time.perf_counter()
        model_landscape(model, arguments.horizon)
        seconds = time.perf_counter() - started
        print(
            f"{side} x {side} room ({model.n_states} states), T = {arguments.horizon}:"
            f" {seconds:.2f} s, {'every state' if every else 'cells within reach'},"
            f" {iterations} iterations per channel at most"
        )


if __name__ == "__main__":
    main()
