"""The family's pooled comparison of methods: pairs are (scene, user, task, episode)."""

from __future__ import annotations

import numpy as np
import pytest

from pvf_gym.benchmark.family import POOLED_TASK, family_markdown, family_methods


def _rows() -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    for scene in (0, 7):
        for user in ("user0", "user1"):
            for task in ("a", "b"):
                for episode in (0, 1):
                    base = float(rng.uniform(1.0, 3.0))
                    key = {"scene_seed": scene, "user": user, "task": task, "episode": episode}
                    rows.append({**key, "mode": "single", "method": "paper", "tracking_error_cm": 0.1})
                    rows.append({**key, "mode": "multi", "method": "paper", "tracking_error_cm": base})
                    rows.append({**key, "mode": "multi", "method": "learned",
                                 "tracking_error_cm": base - 0.25 - 0.01 * episode})
    return rows


def test_family_methods_pairs_every_scene_user_task_and_episode() -> None:
    result = family_methods(_rows())
    assert result is not None and result["methods"] == ["paper", "learned"]
    (entry,) = [c for c in result["comparisons"] if c["measure"] == "tracking_error_cm"]
    assert entry["task"] == POOLED_TASK and entry["n_pairs"] == 16  # 2 scenes × 2 users × 2 tasks × 2 episodes
    assert entry["mean_diff"] == pytest.approx(-0.255, abs=1e-12)  # by hand: −0.25 − 0.01 × mean(0, 1)
    assert entry["p_value"] < 0.001  # every pair moves the same way
    text = family_markdown("pvf_gym/Shelves-v0", {}, {}, None, result)
    assert "### Methods compared pairwise in multi" in text and "paper → learned" in text


def test_one_method_has_no_pairwise_comparison() -> None:
    assert family_methods([r for r in _rows() if r["method"] == "paper"]) is None
