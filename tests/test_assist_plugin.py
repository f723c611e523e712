"""A compiled assistance method added from outside the package, as a user's plug-in would be.

The plug-in is a module in a temporary folder with a distribution's metadata naming it in
the ``pvf_gym.assist`` entry-point group: nothing in ``pvf_gym`` changes, yet it is listed
by ``pvf_gym.assist.available()`` and in the CLI's help, runs compiled in the env's physics
loop (equal to its numpy reference) and is run by the benchmark's worker processes.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from pvf_gym import assist
from pvf_gym.assist import compiled
from pvf_gym.assist.base import PLUGIN
from pvf_gym.assist.reference import reference_weigh
from pvf_gym.benchmark.results import read_episodes
from pvf_gym.cli import main

NAME = "toy_smooth"

# q = the paper's p; w = gain × q smoothed over ticks (state), the first tick unsmoothed.
PLUGIN_SOURCE = '''
import numpy as np
from numba import carray, cfunc

from pvf_gym.assist.plugins import SIGNATURE

DEFAULTS = {"gain": 0.8, "smoothing": 0.5}


def check(params):
    if not 0.0 < float(params["gain"]) <= 1.0:
        raise ValueError(f"gain={params['gain']!r} must lie in (0, 1]")


def pack(params, lengths):
    return np.array([float(params["gain"]), float(params["smoothing"])])


def state_size(n):
    return n


def reference(params, state, fresh, dt, maha, eps_sq, phases, xd):
    p = np.exp(-0.5 * (maha - maha.min()))
    p /= p.sum()
    state[:] = p if fresh else state + params[1] * (p - state)
    return p, params[0] * state


@cfunc(SIGNATURE, cache=True)
def step(params, state, maha, eps_sq, phases, xd, q, w, n, fresh, dt):
    par, st = carray(params, 2), carray(state, n)
    m, qq, ww = carray(maha, n), carray(q, n), carray(w, n)
    lo = m[0]
    for i in range(n):
        lo = min(lo, m[i])
    total = 0.0
    for i in range(n):
        qq[i] = np.exp(-0.5 * (m[i] - lo))
        total += qq[i]
    for i in range(n):
        qq[i] /= total
        st[i] = qq[i] if fresh else st[i] + par[1] * (qq[i] - st[i])
        ww[i] = par[0] * st[i]
'''


@pytest.fixture
def installed_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The plug-in module and its distribution's entry point, on this process's and workers' path."""
    (tmp_path / "toy_smooth_plugin.py").write_text(PLUGIN_SOURCE)
    info = tmp_path / "toy_smooth_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-smooth-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[pvf_gym.assist]\n{NAME} = toy_smooth_plugin\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    return tmp_path


def test_a_plugin_is_available_and_equals_its_reference(installed_plugin: Path) -> None:
    assert NAME in assist.available() and NAME not in assist.builtins()
    assert assist.defaults(NAME) == {"gain": 0.8, "smoothing": 0.5}
    choice = assist.resolve(NAME, {"gain": 0.6})
    assert choice.compiled and choice.code == PLUGIN
    with pytest.raises(ValueError, match="unknown assistance_params .*'nope'.*gain, smoothing"):
        assist.resolve(NAME, {"nope": 1.0})
    with pytest.raises(ValueError, match="gain=2.0 must lie in"):
        assist.resolve(NAME, {"gain": 2.0})
    rng = np.random.default_rng(3)
    n = 3
    params = choice.pack(np.ones(n))
    fast, ref = np.zeros(choice.state_size(n)), np.zeros(choice.state_size(n))
    for t in range(20):
        maha, eps_sq = rng.uniform(0, 8, n), rng.uniform(0, 0.01, n)
        phases, xd = rng.uniform(0, 1, n), rng.normal(size=3)
        # Strided columns, as the kernel passes them.
        cols = np.zeros((n, 2))
        q, w = cols[:, 0], cols[:, 1]
        compiled.weigh(PLUGIN, params, fast, t == 0, 0.002, maha, eps_sq, phases, xd, xd, xd,
                       phases, np.zeros((n, 3)), q, w)  # fmt: skip
        q_ref, w_ref = reference_weigh(PLUGIN, params, ref, t == 0, 0.002, maha, eps_sq, phases, xd)
        np.testing.assert_allclose(q, q_ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(w, w_ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-15)
    # By hand, a first tick: p of eq. (22), and w = gain × p.
    maha = np.array([0.5, 2.0, 4.0])
    q, w = np.zeros(n), np.zeros(n)
    compiled.weigh(PLUGIN, params, fast, True, 0.002, maha, maha, maha, np.zeros(3), np.zeros(3),
                   np.zeros(3), maha, np.zeros((n, 3)), q, w)  # fmt: skip
    p = np.exp(-0.5 * maha) / np.exp(-0.5 * maha).sum()
    np.testing.assert_allclose(q, p, rtol=1e-12)
    np.testing.assert_allclose(w, 0.6 * p, rtol=1e-12)
    env = gym.make(pvf_gym.ENV_ID, assistance_method=NAME, task="upper")
    assert env.unwrapped.compiled
    env.reset(seed=0)
    for _ in range(5):
        *_, info = env.step(np.full(3, 0.2, np.float32))
    w_env, q_env = info["guide_weights"], info["guide_probabilities"]
    assert q_env.sum() == pytest.approx(1.0)
    # Multi mode without the tank applies the method's weights: gain × a distribution.
    assert w_env.sum() == pytest.approx(0.8, rel=1e-9)


def test_the_cli_lists_the_plugin_and_the_benchmark_runs_it(
    installed_plugin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        main(["benchmark", "--help"])
    assert NAME in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["stability", "--help"])
    assert NAME in capsys.readouterr().out
    out = tmp_path / "run"
    flags = ["benchmark", "--out", str(out), "--operators", "population", "--users", "1",
             "--episodes", "1", "--modes", "multi", "--methods", f"paper,{NAME}",
             "--tasks", "upper", "--workers", "1", "--no-progress"]  # fmt: skip
    assert main(flags) == 0
    rows = read_episodes(out / "episodes.csv")
    assert {r["method"] for r in rows} == {"paper", NAME}
    by = {r["method"]: r for r in rows}
    assert by["paper"]["seed"] == by[NAME]["seed"]
