"""The learning figure draws demos and guides on the same phase, and the side view to scale.

Straight reaches with a minimum-jerk (bell-shaped) speed: against normalised time each
demo's x is an S-curve, against the arc-length phase the guide's mean is a straight ramp;
the figure showed exactly that mismatch, a poor fit that was not one. On the DTW phase the
model gave the demos, they lie on the mean.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from pvf_gym.guides import learn_library  # noqa: E402
from pvf_gym.guides.figure import learning_figure, plot_learning  # noqa: E402
from pvf_gym.guides.learn import demo_phases  # noqa: E402

START, END = np.array([0.6, -0.4, 0.35]), np.array([0.9, 0.0, 0.55])


def _reaches(n: int = 4, seed: int = 0) -> list[np.ndarray]:
    """Minimum-jerk straight reaches of different durations, with 1 mm of noise."""
    rng = np.random.default_rng(seed)
    demos = []
    for k in range(n):
        tau = np.linspace(0.0, 1.0, 120 + 20 * k)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5  # Flash & Hogan 1985
        demos.append(START + s[:, None] * (END - START) + rng.normal(0, 0.001, (len(tau), 3)))
    return demos


@pytest.fixture(scope="module")
def learned() -> tuple[list[np.ndarray], list[int], object]:
    demos = _reaches()
    library, labels = learn_library(demos, n_clusters=1, n_components=3, seed=0)
    return demos, labels.tolist(), library


def _deviation(lines: list, s: np.ndarray, mean: np.ndarray) -> float:
    """Largest distance (m) of the drawn demo curves from the guide's mean on their x data."""
    return max(float(np.max(np.abs(ln.get_ydata() - np.interp(ln.get_xdata(), s, mean)))) for ln in lines)


def test_demos_are_drawn_on_the_models_phase_and_lie_on_the_mean(learned: tuple) -> None:
    demos, labels, library = learned
    fig = learning_figure(demos, labels, library)
    ax = fig.axes[0]  # x against phase
    demo_lines = ax.get_lines()[: len(demos)]
    phases = demo_phases(demos, library)
    for line, phase in zip(demo_lines, phases, strict=True):
        np.testing.assert_array_equal(line.get_xdata(), phase)
    s = np.linspace(0.0, 1.0, 201)
    mean = np.array([library.evaluate(np.array([si]))[0][0, 0] for si in s])
    aligned = _deviation(demo_lines, s, mean)
    # Drawn against normalised time (as before), the same demos miss the mean by cm.
    timed = max(float(np.max(np.abs(d[:, 0] - np.interp(np.linspace(0, 1, len(d)), s, mean))))
                for d in demos)  # fmt: skip
    assert aligned < 0.006 < 0.02 < timed, (aligned, timed)
    plt.close(fig)


def test_the_side_view_has_equal_axes(learned: tuple) -> None:
    demos, labels, library = learned
    fig = learning_figure(demos, labels, library)
    side = fig.axes[3]
    fig.canvas.draw()
    box = side.get_window_extent()
    (x0, x1), (z0, z1) = side.get_xlim(), side.get_ylim()
    assert (x1 - x0) / box.width == pytest.approx((z1 - z0) / box.height, rel=1e-3)
    assert side.get_xlabel() == "x [m]" and side.get_ylabel() == "z [m]"
    plt.close(fig)


def test_plot_learning_writes_the_png(learned: tuple, tmp_path) -> None:  # noqa: ANN001
    demos, labels, library = learned
    path = plot_learning(tmp_path / "sub" / "guides.png", demos, labels, library)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_demo_phases_refuses_demos_of_another_library(learned: tuple) -> None:
    demos, _, library = learned
    with pytest.raises(ValueError, match="in no cluster of the library"):
        demo_phases([*demos, demos[0]], library)
