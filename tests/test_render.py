"""rgb_array frames: the guide markers' geoms, their simplified rails and ``show_guides``."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from pvf_gym.envs import CupboardEnv
from pvf_gym.envs.markers import RAIL_TOLERANCE, simplify_polyline


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's distance to the nearest segment of ``line``."""
    a, b = line[:-1], line[1:]
    ab = b - a
    rel = points[:, None, :] - a[None]
    t = np.clip((rel * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * ab, axis=-1).min(axis=1)


def test_simplify_keeps_corners_and_drops_collinear_points() -> None:
    # An L: 0..1 along x, then 0..1 along y, 11 points per leg; the corner is (1, 0, 0).
    leg = np.linspace(0.0, 1.0, 11)
    points = np.concatenate(
        [np.stack([leg, 0 * leg, 0 * leg], 1), np.stack([1 + 0 * leg[1:], leg[1:], 0 * leg[1:]], 1)]
    )
    kept = simplify_polyline(points, 1e-9)
    np.testing.assert_array_equal(kept, [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    # A bump of 2 mm in the middle of a straight line survives a 1 mm tolerance only.
    line = np.stack([leg, 0 * leg, 0 * leg], 1)
    line[5, 2] = 0.002
    assert len(simplify_polyline(line, 0.001)) == 5  # ends, the bump and its two neighbours
    assert len(simplify_polyline(line, 0.003)) == 2


def test_drawn_rails_stay_within_tolerance_with_few_segments() -> None:
    env = CupboardEnv()
    for rail in env.rails:
        drawn = simplify_polyline(rail)
        # a shipped rail's 201 samples need 8-13 segments at 2 mm (the people's guides)
        assert len(drawn) - 1 <= 20, f"{len(drawn) - 1} segments for {len(rail)} samples"
        assert _distance_to_polyline(rail, drawn).max() <= RAIL_TOLERANCE + 1e-12
        np.testing.assert_array_equal(drawn[[0, -1]], rail[[0, -1]])


def _frame(env: CupboardEnv) -> tuple[np.ndarray, int]:
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # pragma: no cover - depends on the machine's GL
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    assert frame is not None
    return frame, env._renderer.scene.ngeom


def test_markers_add_few_geoms_and_show_guides_false_draws_none() -> None:
    size = {"render_mode": "rgb_array", "width": 160, "height": 120}
    guided = CupboardEnv(**size)
    bare_env = CupboardEnv(show_guides=False, **size)
    with_guides, n_guided = _frame(guided)
    without, n_bare = _frame(bare_env)
    plain = mujoco.Renderer(bare_env.model, 120, 160)
    plain.update_scene(bare_env.data, camera="overview")
    reference = plain.render()
    n_scene = plain.scene.ngeom
    plain.close()
    np.testing.assert_array_equal(without, reference)
    assert n_bare == n_scene
    segments = sum(len(simplify_polyline(r)) - 1 for r in guided.rails)
    # One capsule per drawn segment, one sphere per cart, one for the goal: a tenth of the
    # 400 + 3 geoms of one capsule per rail sample.
    assert n_guided - n_scene == segments + len(guided.rails) + 1 <= 40
    assert np.any(with_guides != reference, axis=2).mean() > 0.002
    guided.close()
    bare_env.close()
