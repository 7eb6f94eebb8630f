"""Anticipation: a decision's gains computed before its request, and when a request may take
them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eg_ros.core.criteria import GainResult, GainSettings
from eg_ros.core.decomposition import GainDecomposition
from eg_ros.core.forward_model import ForwardModel


@dataclass(frozen=True)
class Anticipated:
    """Gains computed ahead at ``state`` for the request of ``step``, with every input they were
    computed from: a request whose inputs are these same objects and values gets exactly the
    answer it would have computed itself (the computation is deterministic), else it computes."""

    step: int
    state: int
    settings: GainSettings
    samples: np.ndarray  # (C, n, L) try-outs
    warm: np.ndarray | None  # the warm-start source read, not a copy: identity is the test
    model: ForwardModel
    sequence: int  # transitions the model had applied
    result: GainResult
    decomposition: GainDecomposition | None  # the answer's eqs. (10)-(12) terms, also ahead

    def serves(
        self,
        step: int,
        state: int,
        settings: GainSettings,
        samples: np.ndarray,
        warm: np.ndarray | None,
        model: ForwardModel,
        sequence: int,
    ) -> bool:
        """Whether a request with these inputs may take ``result`` as its own."""
        return (
            step == self.step
            and state == self.state
            and settings is self.settings
            and warm is self.warm
            and model is self.model
            and sequence == self.sequence
            and np.array_equal(samples, self.samples)
        )


@dataclass
class AnticipationCounts:
    """How a node's gains requests were answered: from gains computed ahead, or computed on
    request; and how many gains computed ahead no request took."""

    taken: int = 0
    computed: int = 0
    wasted: int = 0

    def summary(self) -> str:
        return (
            f"{self.taken + self.computed} gains requests: {self.taken} answered from gains"
            f" computed ahead, {self.computed} computed on request; {self.wasted} computed ahead"
            " and never asked for"
        )
