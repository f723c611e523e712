"""The controller is passive in the env: the arm settles by itself, and its storage H (plus
the tank's T) never rises with the operator's hands off."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from pvf_gym.envs import CupboardEnv

ZERO = np.zeros(3, dtype=np.float32)


def _starts() -> list[tuple[float, np.ndarray | None]]:
    """100 perturbed starts: joint noise 0.01 and 0.05 rad, and kicks up to 0.5 rad/s."""
    rng = np.random.default_rng(2026)
    starts: list[tuple[float, np.ndarray | None]] = [(0.01, None)] * 25 + [(0.05, None)] * 25
    starts += [(0.01, rng.uniform(-s, s, 7)) for s in np.linspace(0.1, 0.5, 50)]
    return starts


def test_none_mode_comes_to_rest_and_stays_from_100_perturbed_starts() -> None:
    envs = {noise: CupboardEnv(assistance="none", task="upper", reset_noise_scale=noise)
            for noise in (0.01, 0.05)}  # fmt: skip
    worst_rest, worst_creep = 0.0, 0.0
    for i, (noise, qvel) in enumerate(_starts()):
        env = envs[noise]
        _, info = env.reset(seed=i, options=None if qvel is None else {"qvel": qvel})
        H = [info["energy"]]
        rest_at = None
        for n in range(1, 251):  # 5 s
            _, _, terminated, _, info = env.step(ZERO)
            H.append(info["energy"])
            assert not terminated, f"start {i}: {info}"
            if np.linalg.norm(env.scene.data.qvel) < 1e-3:
                rest_at = n
                break
        assert rest_at is not None, f"start {i} (noise {noise}, kick {qvel}) still moving at 5 s"
        rest = info["ee_position"].copy()
        for _ in range(500):  # then 10 s more
            _, _, _, _, info = env.step(ZERO)
            H.append(info["energy"])
        creep = float(np.linalg.norm(info["ee_position"] - rest))
        assert creep < 1e-3, f"start {i}: wrist crept {1e3 * creep:.2f} mm after coming to rest"
        rises = np.diff(H) - 1e-4 * np.abs(H[:-1]) - 1e-9
        assert np.all(rises <= 0.0), f"start {i}: H rose by {np.max(np.diff(H)):.3g} J"
        worst_rest, worst_creep = max(worst_rest, rest_at * env.dt), max(worst_creep, creep)
    assert worst_rest < 5.0 and worst_creep < 1e-3


def _free_motion(env: gym.Env, seed: int, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Storage and tank energy at every control step of a zero-force run from a kicked start."""
    rng = np.random.default_rng(seed)
    u = env.unwrapped
    rails = u.rails
    # Start between the rails, 2-6 cm off one of them, with a small kick.
    rail = rails[seed % len(rails)]
    for _ in range(100):
        point = rail[rng.integers(20, 180)] + rng.normal(size=3) * 0.03
        try:
            _, info = env.reset(seed=seed, options={"wrist_position": point,
                                                    "qvel": rng.uniform(-0.1, 0.1, 7)})  # fmt: skip
        except ValueError:  # out of reach
            continue
        if u.scene.min_clearance()[0] > 0.03:
            break
    H, T = [info["energy"]], [info["tank_energy"]]
    for _ in range(int(seconds / u.dt)):
        _, _, terminated, _, info = env.step(ZERO)
        assert not info["collision"] and not info["physics_error"]
        H.append(info["energy"])
        T.append(info["tank_energy"])
    return np.array(H), np.array(T)


def _rises(S: np.ndarray) -> np.ndarray:
    """Steps where S rose beyond the integration tolerance (0.1 % per 2 ms step, as in
    ``pvf stability``, plus round-off)."""
    return np.flatnonzero(np.diff(S) > 1e-3 * np.abs(S[:-1]) + 1e-9)


def test_storage_never_rises_with_fixed_mechanisms() -> None:
    env = gym.make(pvf_gym.ENV_ID, assistance="multi", frozen_phases=True, frame_skip=1)
    for seed in range(6):
        H, T = _free_motion(env, seed, 1.0)
        assert np.all(T == 0.0)
        assert _rises(H).size == 0, f"seed {seed}: H rose at steps {_rises(H)}"
        assert H[-1] < 0.5 * H[0]


def test_storage_plus_tank_never_rises_with_moving_carts_and_the_tank() -> None:
    env = gym.make(pvf_gym.ENV_ID, assistance="multi", energy_tank=True, frame_skip=1,
                   tank_min=0.1, tank_max=1.5, tank_initial=0.5)  # fmt: skip
    for seed in range(6):
        H, T = _free_motion(env, seed, 1.0)
        assert np.all((T >= 0.1 - 1e-12) & (T <= 1.5 + 1e-12))
        assert _rises(H + T).size == 0, f"seed {seed}: H + T rose at steps {_rises(H + T)}"


def test_an_empty_tank_phases_the_guides_in_as_it_refills() -> None:
    # Switching "none" -> "multi" with the wrist 3 cm off the guides adds ½ k p ‖ε‖² ≈ 0.3 J
    # of spring energy at once; a tank holding a few mJ lets the weights in only as its
    # dampers refill it, and H + T still never rises.
    env = CupboardEnv(assistance="multi", task="upper", energy_tank=True, frame_skip=1,
                      tank_min=0.0, tank_max=0.02, tank_initial=0.005)  # fmt: skip
    start = env.rails[0][100] + np.array([0.0, 0.0, 0.03])
    env.reset(seed=0, options={"wrist_position": start})
    c = env.controller
    c.set_mode("none")
    env.step(ZERO)
    assert np.all(c.weights == 0.0)
    c.set_mode("multi")
    S, total = [], []
    for _ in range(400):
        _, _, _, _, info = env.step(ZERO)
        S.append(info["energy"] + info["tank_energy"])
        total.append(c.weights.sum())
    assert 0.0 < total[0] < 0.1, "the first step may only spend what the tank holds"
    assert np.all(np.diff(total) >= -1e-12) and total[-1] > 0.9
    assert _rises(np.array(S)).size == 0


def test_coriolis_compensation_reproduces_the_former_torque() -> None:
    # The former law: u = qfrc_bias + J_pᵀ F_res (plus redundancy terms, zeroed here).
    off = {"orientation_stiffness": 0.0, "orientation_damping": 0.0, "posture_damping": 0.0,
           "wrist_damping": 0.0}  # fmt: skip
    for coriolis in (True, False):
        env = CupboardEnv(assistance="multi", task="lower", coriolis_compensation=coriolis, **off)
        env.reset(seed=4, options={"qvel": np.full(7, 0.3)})
        for _ in range(3):
            env.step(np.array([0.5, 0.2, 0.1], dtype=np.float32))
        s, c = env.scene, env.controller
        jacp, jacr = np.zeros((3, 7)), np.zeros((3, 7))
        s.wrist_jacobian(jacp, jacr)
        u = c.torque + s.gravity
        expected = (s.bias if coriolis else s.gravity) + jacp.T @ c.assistance_force
        np.testing.assert_allclose(u, expected, rtol=1e-10, atol=1e-10)
        assert np.linalg.norm(s.bias - s.gravity) > 1e-3, "the arm must be moving"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"energy_tank": True, "tank_min": -0.1}, "tank_min=-0.1"),
        ({"energy_tank": True, "tank_max": float("nan")}, "tank_max=nan"),
        ({"tank_initial": 9.0}, "tank_initial=9.0"),
        ({"orientation_stiffness": -1.0}, "orientation_stiffness=-1.0"),
        ({"wrist_damping": float("inf")}, "wrist_damping=inf"),
    ],
)
def test_bad_gains_and_tank_bounds_raise_naming_the_value(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        CupboardEnv(**kwargs)


def test_energy_terms_are_reported_every_step() -> None:
    env = CupboardEnv(task="upper", energy_tank=True)
    _, info = env.reset(seed=0)
    assert info["tank_energy"] == pytest.approx(1.0)
    for _ in range(5):
        _, _, _, _, info = env.step(np.array([0.3, 0.3, 0.0], dtype=np.float32))
        assert info["energy"] >= info["lyapunov"] >= 0.0
        assert 0.05 <= info["tank_energy"] <= 2.0
    plain = CupboardEnv(task="upper")
    _, info = plain.reset(seed=0)
    assert info["tank_energy"] == 0.0


def test_integer_and_float_gains_give_the_same_trajectory() -> None:
    # k=700 and k=700.0 must not select differently compiled (differently rounding) code.
    runs = []
    for k in (700, 700.0):
        env = CupboardEnv(assistance="multi", task="upper", k=k, energy_tank=True, tank_min=0)
        env.reset(seed=1)
        rng = np.random.default_rng(0)
        for _ in range(20):
            env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        runs.append(env.scene.data.qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
