"""Point clouds coloured by a per-point score, the way the paper draws its actionability maps."""

from __future__ import annotations

import numpy as np


def score_limits(scores: np.ndarray, score_range: tuple[float, float] | None) -> tuple[float, float]:
    """The (low, high) ends of the colour scale.

    They are ``score_range`` as given, or with None the scores' own minimum and maximum (widened by 1e-6 each way
    when all scores are equal), so small differences still show.
    """
    if score_range is None:
        low, high = float(np.min(scores)), float(np.max(scores))
        return (low - 1e-6, high + 1e-6) if high - low < 1e-6 else (low, high)
    low, high = map(float, score_range)
    if not low < high:
        raise ValueError(f"score_range needs low < high, got {score_range}")
    return low, high


def plot_point_scores(points: np.ndarray, scores: np.ndarray, path: str, *, title: str = "",
                      marker: np.ndarray | None = None, context: np.ndarray | None = None,
                      score_label: str = "score", score_range: tuple[float, float] | None = (0.0, 1.0)) -> str:
    """Write a PNG of points (N, 3) coloured by scores (N,) and return ``path``.

    The colours are viridis over ``score_range`` (see :func:`score_limits`); optional ``context`` points (M, 3) are
    drawn in grey (e.g. the object's base) and a red cross at ``marker`` (3,) (e.g. the chosen point).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points, scores = np.asarray(points, dtype=float), np.asarray(scores, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or scores.shape != (len(points),):
        raise ValueError(f"need points (N, 3) and scores (N,), got {points.shape} and {scores.shape}")
    low, high = score_limits(scores, score_range)
    figure = plt.figure(figsize=(7, 6))
    axes = figure.add_subplot(projection="3d")
    shown = [points] if context is None else [points, np.asarray(context, dtype=float)]
    if context is not None and len(context):
        axes.scatter(*context.T, s=1, c="0.75", depthshade=False)
    painted = axes.scatter(*points.T, s=2, c=scores, cmap="viridis", vmin=low, vmax=high, depthshade=False)
    if marker is not None:
        axes.scatter(*np.asarray(marker, dtype=float)[:, None], s=150, c="red", marker="x", linewidths=3)
    everything = np.concatenate(shown)
    centre, radius = (everything.max(0) + everything.min(0)) / 2, np.ptp(everything, axis=0).max() / 2
    for set_limits, c in zip((axes.set_xlim, axes.set_ylim, axes.set_zlim), centre, strict=True):
        set_limits(c - radius, c + radius)  # equal scale on all axes
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    axes.set_zlabel("z (m)")
    axes.view_init(elev=20, azim=20)  # from in front of the object (+x) and a little to the side
    figure.colorbar(painted, ax=axes, shrink=0.6, label=score_label)
    axes.set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
