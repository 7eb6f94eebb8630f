"""Figures of a run: the visitation heat map drawn over the map (matplotlib, no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from eg_ros.core.gridmap import GridMap  # noqa: E402


def grid_image(grid: GridMap, values: np.ndarray) -> np.ma.MaskedArray:
    """(height, width) per-cell values with walls masked; row 0 is the top line of the map."""
    image = np.full((grid.height, grid.width), np.nan)
    image[grid.cells[:, 1], grid.cells[:, 0]] = values
    return np.ma.masked_invalid(image)


def draw_heat_map(
    axes,
    grid: GridMap,
    values: np.ndarray,
    vmin: float | None = None,
    vmax: float | None = None,
    cmap: str = "viridis",
):
    """Per-state values over the map: walls dark grey, lava cells outlined in orange (outlined
    only, so that their values show). Returns the image."""
    axes.set_facecolor("#404040")
    image = axes.imshow(
        grid_image(grid, values), cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest"
    )
    for x, y in grid.cells[grid.lava]:
        axes.add_patch(
            plt.Rectangle(
                (x - 0.45, y - 0.45), 0.9, 0.9, fill=False, edgecolor="orange", linewidth=1.5
            )
        )
    axes.set_xticks([])
    axes.set_yticks([])
    return image


def draw_over_map_image(axes, grid: GridMap, values: np.ndarray):
    """Per-state values drawn in the ``map`` frame over the map file's own image (metres on the
    axes), walls left transparent. Returns the heat map's image."""
    from PIL import Image

    with Image.open(grid.image) as picture:
        axes.imshow(
            np.asarray(picture.convert("L")),
            cmap="gray",
            vmin=0,
            vmax=255,
            extent=grid.image_extent,
            interpolation="nearest",
        )
    x, y, _ = grid.origin
    extent = (x, x + grid.width * grid.resolution, y, y + grid.height * grid.resolution)
    image = axes.imshow(
        grid_image(grid, values),
        cmap="viridis",
        alpha=0.75,
        extent=extent,
        interpolation="nearest",
    )
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    return image


def write_heat_map(grid: GridMap, visits: np.ndarray, path: Path, title: str) -> None:
    """The visitation frequency of every state as a PNG: over the map's image for a map file."""
    figure, axes = plt.subplots(figsize=(5, 5 * grid.height / grid.width + 0.6))
    frequency = visits / max(visits.sum(), 1)
    if grid.image is not None:
        image = draw_over_map_image(axes, grid, frequency)
    else:
        image = draw_heat_map(axes, grid, frequency)
    figure.colorbar(image, ax=axes, fraction=0.046, pad=0.04, label="visitation frequency")
    axes.set_title(title, fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def write_learning_curve(curve: dict, path: Path, title: str) -> None:
    """A run's learning curve as a PNG: the model's error against the true table (left) and the
    coverage of reachable states and (s, a) pairs (right), against steps on a log axis."""
    figure, (error, coverage) = plt.subplots(1, 2, figsize=(9, 3.4))
    steps = curve["steps"]
    error.plot(steps, curve["model_error"], marker="o", color="C0")
    error.set_ylabel("mean total variation, model vs truth")
    error.set_ylim(0, max(max(curve["model_error"]) * 1.05, 1e-3))
    coverage.plot(steps, curve["state_coverage"], marker="o", label="states")
    coverage.plot(steps, curve["pair_coverage"], marker="s", label="(s, a) pairs")
    coverage.set_ylabel("share of the reachable ones visited")
    coverage.set_ylim(0, 1.02)
    coverage.legend(fontsize=8)
    for axes in (error, coverage):
        axes.set_xscale("log")
        axes.set_xlabel("steps")
        axes.grid(alpha=0.3)
    figure.suptitle(
        f"{title}; E^{curve['empowerment_horizon']} error at the end:"
        f" {curve['empowerment_error']:.3f} nats",
        fontsize=9,
    )
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
