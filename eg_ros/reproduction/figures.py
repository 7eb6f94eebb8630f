"""The report's figures (matplotlib, no display): heat maps over the map, action bars, lava ratio,
halves."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from eg_ros.core.world import ACTIONS  # noqa: E402
from eg_ros.measures.figures import draw_heat_map  # noqa: E402


def heat_map_figure(
    panels: list[list[tuple[str, object, np.ndarray] | None]],
    path: Path,
    title: str,
    row_labels: list[str] | None = None,
) -> None:
    """Rows of (title, GridMap, (S,) mean visitation frequency) panels, each on its own colour
    scale with its own colour bar: one scale for all would be set by the explorer that crowds one
    cell, and darken every other panel. ``row_labels`` name the rows (the worlds)."""
    n_rows, n_columns = len(panels), max(len(row) for row in panels)
    figure, axes = plt.subplots(
        n_rows, n_columns, figsize=(2.9 * n_columns, 2.9 * n_rows + 0.6), squeeze=False
    )
    for r, row in enumerate(panels):
        for c in range(n_columns):
            ax = axes[r][c]
            panel = row[c] if c < len(row) else None
            if panel is None:
                ax.axis("off")
                continue
            label, grid, values = panel
            image = draw_heat_map(ax, grid, values, vmin=0.0, vmax=float(values.max()) or 1.0)
            ax.set_title(label, fontsize=8, pad=3)
            bar = figure.colorbar(image, ax=ax, fraction=0.046, pad=0.03)
            bar.ax.tick_params(labelsize=6)
        if row_labels:
            axes[r][0].set_ylabel(row_labels[r], fontsize=8)
    figure.suptitle(title, fontsize=10)
    figure.tight_layout(rect=(0, 0, 1, 0.97), h_pad=1.2, w_pad=0.8)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def action_bars(groups: dict[str, dict[str, np.ndarray]], path: Path, title: str) -> None:
    """Per panel (noise level) and explorer, the share of each action: bars = mean, error bars =
    sd. ``groups[panel][label]`` is (runs, A) per-run shares."""
    figure, axes = plt.subplots(
        1, len(groups), figsize=(4.2 * len(groups), 3.4), squeeze=False, sharey=True
    )
    for ax, (panel, by_label) in zip(axes[0], groups.items()):
        width = 0.8 / max(len(by_label), 1)
        for k, (label, shares) in enumerate(by_label.items()):
            positions = np.arange(len(ACTIONS)) + (k - (len(by_label) - 1) / 2) * width
            ax.bar(
                positions,
                shares.mean(axis=0),
                width,
                yerr=shares.std(axis=0, ddof=1) if len(shares) > 1 else None,
                label=label,
                capsize=2,
            )
        ax.set_xticks(np.arange(len(ACTIONS)), ACTIONS)
        ax.axhline(1 / len(ACTIONS), color="grey", linewidth=0.8, linestyle=":")
        ax.set_title(panel, fontsize=9)
    axes[0][0].set_ylabel("share of chosen actions (error bars: ±1 sd over runs)")
    axes[0][-1].legend(fontsize=7)
    figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def lava_ratio_plot(
    horizons: list[int],
    ratios: list[np.ndarray],
    baselines: dict[str, np.ndarray],
    path: Path,
    points: dict[str, tuple[int, np.ndarray]] | None = None,
) -> None:
    """Fig. 2d: lava visits relative to other states, normalised by IG, against EG's horizon (mean
    +- sd). ``baselines`` (explorers without a horizon) are lines, each named at its right end;
    ``points`` (an explorer at one horizon, e.g. predictive EG at T = 3) are single points."""
    figure, ax = plt.subplots(figsize=(5.2, 3.6))
    means = [r.mean() for r in ratios]
    sds = [r.std(ddof=1) if len(r) > 1 else 0.0 for r in ratios]
    ax.errorbar(horizons, means, yerr=sds, marker="o", capsize=3, label="EG", color="C0")
    styles = ["--", ":", "-."]
    for k, (label, values) in enumerate(baselines.items()):
        mean = float(values.mean())
        ax.axhline(mean, linestyle=styles[k % len(styles)], linewidth=1.2, color=f"C{k + 1}")
        # Named beside the line: two baselines near 1 (IG by construction, random) stay apart.
        ax.annotate(f"{label} {mean:.2f}", (1.0, mean), xycoords=("axes fraction", "data"),
                    xytext=(4, 6 * (k - (len(baselines) - 1) / 2)), textcoords="offset points",
                    fontsize=7, color=f"C{k + 1}", va="center")
    for k, (label, (horizon, values)) in enumerate((points or {}).items()):
        ax.errorbar([horizon + 0.08], [values.mean()],
                    yerr=[values.std(ddof=1) if len(values) > 1 else 0.0], marker="s",
                    linestyle="none", capsize=3, color=f"C{len(baselines) + k + 1}", label=label)
    ax.set_xticks(horizons)
    ax.set_xlabel("empowerment horizon T")
    ax.set_ylabel("lava ratio / IG's lava ratio")
    ax.legend(fontsize=8, loc="upper center")
    figure.tight_layout(rect=(0, 0, 0.84, 1))
    figure.savefig(path, dpi=110)
    plt.close(figure)


def halves_plot(
    shares: dict[str, np.ndarray], path: Path, margin: float, null: str = "random"
) -> None:
    """Fig. 4: share of visits in the noiseless left half per explorer (mean +- sd), against the
    ``null`` explorer's share in the same room and seeds, measured rather than assumed 0.5, with
    the band of +-``margin`` around it that a claim of no preference (TOST) must stay within."""
    figure, ax = plt.subplots(figsize=(1.1 * len(shares) + 2, 3.4))
    labels = list(shares)
    means = [shares[k].mean() for k in labels]
    sds = [shares[k].std(ddof=1) if len(shares[k]) > 1 else 0.0 for k in labels]
    ax.bar(range(len(labels)), means, yerr=sds, capsize=3, color="C0")
    if null in shares:
        centre = shares[null].mean()
        ax.axhline(centre, color="grey", linestyle=":", label=f"{null}'s share")
        ax.axhspan(centre - margin, centre + margin, color="grey", alpha=0.15,
                   label=f"no-preference margin ±{margin:g} (TOST)")
        ax.legend(fontsize=7)
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("left-half share of visits (±1 sd)", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
