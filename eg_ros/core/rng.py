"""Seeded randomness as a pure function of (seed, stream, step).

Every random draw of a run comes from a generator made for one purpose at one step. A run is then
reproduced bit for bit by any process that knows the seed and the step number: the simulator, the
explorer and the gain services can each restart or live in separate processes and still draw
exactly what an uninterrupted in-process run draws."""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Stream(IntEnum):
    """Independent random streams of one run."""

    WORLD_STEP = 0  # action noise and lava resets of the executed step
    WORLD_PROBE = 1  # the hypothetical samples of Algorithm 1 (trying actions in the real world)
    TIE_BREAK = 2  # the explorer's choice among equally good actions
    PREDICTIVE = 3  # samples drawn from the model's own posterior predictive
    WORLD_START = 4  # a random start cell
    WORLD_UPDATE = 5  # the fresh try-outs an executed step teaches the model: no decision saw them


def generator(seed: int, stream: Stream, step: int) -> np.random.Generator:
    """The generator of ``stream`` at ``step`` for a run seeded with ``seed`` (all non-negative
    ints)."""
    if seed < 0 or step < 0:
        raise ValueError(
            f"seed and step must be non-negative integers, got seed={seed}, step={step}"
        )
    return np.random.Generator(np.random.PCG64([int(seed), int(stream), int(step)]))
