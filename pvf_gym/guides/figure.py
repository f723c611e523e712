"""The learning figure: demos by cluster, each guide's mean with its ±2σ tube, the dendrogram."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray
from scipy.cluster.hierarchy import dendrogram, linkage
from scipy.spatial.distance import squareform

from pvf_gym.guides.learn import demo_phases, dtw_distance_matrix, resample
from pvf_gym.guides.library import GuideLibrary

FloatArray = NDArray[np.float64]
COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:red", "tab:brown"]


def plot_learning(
    path: str | Path,
    demos: Sequence[FloatArray],
    labels: Sequence[int],
    library: GuideLibrary,
    dtw_samples: int = 100,
) -> Path:
    """Write the PNG of :func:`learning_figure` to ``path``; returns the path."""
    fig = learning_figure(demos, labels, library, dtw_samples)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def learning_figure(
    demos: Sequence[FloatArray],
    labels: Sequence[int],
    library: GuideLibrary,
    dtw_samples: int = 100,
) -> Figure:
    """x, y, z against the phase s, demos and guides alike; a side view; the dendrogram.

    The demos are drawn on the phase the model gave their samples (their DTW alignment to
    the cluster's reference, :func:`~pvf_gym.guides.learn.demo_phases`), the guides' means
    with ±2σ from the GMR covariance on the same s, so the fit is seen as the model made
    it. The side view (x, z) has equal axes: a metre is as long across as up.
    """
    s = np.linspace(0.0, 1.0, 201)
    curves = []
    for i in range(len(library)):
        phases = np.zeros(len(library))
        rows = []
        for si in s:
            phases[:] = si
            mean, _, cov = library.evaluate(phases)
            rows.append((mean[i], np.sqrt(np.diag(cov[i]))))
        curves.append((np.array([r[0] for r in rows]), np.array([r[1] for r in rows])))
    aligned = demo_phases(demos, library)

    fig = plt.figure(figsize=(13, 7.5))
    grid = fig.add_gridspec(2, 3)
    for d in range(3):
        ax = fig.add_subplot(grid[0, d])
        for demo, phase, lab in zip(demos, aligned, labels, strict=True):
            ax.plot(phase, demo[:, d], color=COLOURS[lab % len(COLOURS)], lw=0.6, alpha=0.45)
        for i, (mean, std) in enumerate(curves):
            c = COLOURS[i % len(COLOURS)]
            ax.fill_between(
                s, mean[:, d] - 2 * std[:, d], mean[:, d] + 2 * std[:, d], color=c, alpha=0.2
            )
            ax.plot(s, mean[:, d], color=c, lw=2.0, label=f"guide '{library.names[i]}'")
        ax.set_xlabel("phase s (demos: DTW-aligned, as learned)")
        ax.set_ylabel(f"{'xyz'[d]} [m]")
        ax.grid(alpha=0.3)
    fig.axes[0].legend(fontsize=8)

    ax = fig.add_subplot(grid[1, 0:2])
    for demo, lab in zip(demos, labels, strict=True):
        ax.plot(demo[:, 0], demo[:, 2], color=COLOURS[lab % len(COLOURS)], lw=0.6, alpha=0.45)
    for i, (mean, std) in enumerate(curves):
        c = COLOURS[i % len(COLOURS)]
        ax.fill_between(
            mean[:, 0], mean[:, 2] - 2 * std[:, 2], mean[:, 2] + 2 * std[:, 2], color=c, alpha=0.2
        )
        ax.plot(mean[:, 0], mean[:, 2], color=c, lw=2.0)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("side view (equal axes): demos coloured by cluster, guide means with ±2σ in z")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(grid[1, 2])
    dist, _ = dtw_distance_matrix([resample(np.asarray(d), dtw_samples) for d in demos])
    z = linkage(squareform(dist, checks=False), method="average")
    dendrogram(z, ax=ax, color_threshold=0.0, above_threshold_color="0.4", no_labels=False,
               labels=[str(i) for i in range(len(demos))], leaf_font_size=6)  # fmt: skip
    for tick in ax.get_xticklabels():
        tick.set_color(COLOURS[int(labels[int(tick.get_text())]) % len(COLOURS)])
    ax.set_title("DTW distances, average linkage")
    ax.set_ylabel("DTW distance [m]")
    fig.suptitle(
        f"Guides learned from {len(demos)} demonstrations (DTW → clustering → GMM/EM → GMR)"
    )
    fig.tight_layout()
    return fig
