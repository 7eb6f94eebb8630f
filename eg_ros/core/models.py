"""The one place that picks a forward model's store: dense (:mod:`.dirichlet`) or sparse
(:mod:`.sparse_model`), for a world and its settings."""

from __future__ import annotations

import numpy as np

from eg_ros.settings import check

from .dirichlet import DirichletModel
from .forward_model import ForwardModel
from .gridmap import MAX_DENSE_STATES
from .shape import WorldShape
from .sparse_model import SparseDirichletModel


def forward_model(shape: WorldShape, alpha: float, support: str, storage: str) -> ForwardModel:
    """The model of a world of ``shape``: a DirichletModel, or a SparseDirichletModel where
    ``storage`` is sparse, or auto on a world of over MAX_DENSE_STATES states. Under the
    ``neighbours`` support a row may reach the successors of its state only."""
    storage, support = check("model_storage", storage), check("support", support)
    if storage == "auto":
        storage = "dense" if shape.n_states <= MAX_DENSE_STATES else "sparse"
    if storage == "dense":
        if shape.n_states > MAX_DENSE_STATES:
            raise ValueError(
                f"model_storage 'dense' holds |S|^2 x {shape.n_actions} counts, at most"
                f" {MAX_DENSE_STATES} states; this world has {shape.n_states}: use model_storage"
                " 'sparse' or 'auto'"
            )
        mask = None if support == "all" else shape.neighbourhood()
        return DirichletModel(shape.n_states, shape.n_actions, alpha, mask)
    neighbours = None if support == "all" else list(shape.successors)
    return SparseDirichletModel(shape.n_states, shape.n_actions, alpha, neighbours)


def model_from_counts(
    shape: WorldShape,
    indices: np.ndarray,
    values: np.ndarray,
    alpha: float,
    support: str,
    storage: str,
) -> ForwardModel:
    """A model of a world of ``shape`` holding the counts given as flat (A, S, S) indices and
    values (a snapshot's), stored as ``storage`` says."""
    model = forward_model(shape, alpha, support, storage)
    model.load_counts(indices, values)
    return model
