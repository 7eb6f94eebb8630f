"""The one place that picks a forward model's store: dense (:mod:`.dirichlet`) or sparse
(:mod:`.sparse_model`), for a world and its settings."""

from __future__ import annotations

import numpy as np

from eg_ros.settings import check

from .dirichlet import DirichletModel, support_mask
from .forward_model import ForwardModel
from .gridmap import MAX_DENSE_STATES
from .sparse_model import SparseDirichletModel
from .world import N_ACTIONS


def forward_model(grid, alpha: float, support: str, storage: str) -> ForwardModel:
    """The model of ``grid`` (a GridMap): a DirichletModel, or a SparseDirichletModel where
    ``storage`` is sparse, or auto on a grid over MAX_DENSE_STATES states."""
    storage, support = check("model_storage", storage), check("support", support)
    if storage == "auto":
        storage = "dense" if grid.n_states <= MAX_DENSE_STATES else "sparse"
    if storage == "dense":
        if grid.n_states > MAX_DENSE_STATES:
            raise ValueError(
                f"model_storage 'dense' holds |S|^2 x 5 counts, at most {MAX_DENSE_STATES}"
                f" states; this world has {grid.n_states}: use model_storage 'sparse' or 'auto'"
            )
        return DirichletModel(grid.n_states, N_ACTIONS, alpha, support_mask(grid, support))
    neighbours = None if support == "all" else grid.neighbours()
    return SparseDirichletModel(grid.n_states, N_ACTIONS, alpha, neighbours)


def model_from_counts(
    grid,
    indices: np.ndarray,
    values: np.ndarray,
    alpha: float,
    support: str,
    storage: str,
) -> ForwardModel:
    """A model of ``grid`` holding the counts given as flat (A, S, S) indices and values (a
    snapshot's), stored as ``storage`` says."""
    model = forward_model(grid, alpha, support, storage)
    model.load_counts(indices, values)
    return model
