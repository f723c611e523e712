"""``info`` is built lazily (pvf_gym.envs.lazy_info) and must be the plain dict of the same values.

Two parts: the dict protocol of :class:`LazyInfo` on a toy table whose getters count their
calls, and the envs' infos read late (after later steps) against the same step's info
materialized at once and against the env's own state.
"""

from __future__ import annotations

import copy
import json
import pickle
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import pvf_gym
from pvf_gym.control.interface import E_STORAGE, G_W
from pvf_gym.envs import CupboardEnv
from pvf_gym.envs.core import INFO_KEYS
from pvf_gym.envs.lazy_info import LazyInfo

MODES = ("none", "single", "multi")


def _toy() -> tuple[LazyInfo, dict[str, int], dict[str, Any]]:
    """A LazyInfo over keys a, b, c (c an array), its getters' call counts, the plain dict."""
    calls = {"a": 0, "b": 0, "c": 0}

    def getter(key: str) -> Any:
        def get(snap: dict[str, Any]) -> Any:
            calls[key] += 1
            value = snap[key]
            return value.copy() if isinstance(value, np.ndarray) else value

        return get

    snapshot = {"a": 1.5, "b": True, "c": np.arange(3.0)}
    getters = {k: getter(k) for k in "abc"}

    def whole(snap: dict[str, Any]) -> dict[str, Any]:
        return {k: get(snap) for k, get in getters.items()}

    return LazyInfo(getters, whole, snapshot), calls, dict(snapshot)


def test_a_value_is_computed_once_when_first_read_and_kept() -> None:
    info, calls, plain = _toy()
    assert calls == {"a": 1, "b": 0, "c": 0}  # the first key at construction (module docstring)
    assert info["c"] is info["c"] and calls["c"] == 1
    info["c"][0] = 7.0  # a change to a value persists, as in a dict
    assert info["c"][0] == 7.0
    assert info.get("b") is True and calls["b"] == 1
    assert "b" in info and "zzz" not in info
    assert info.get("zzz", 3) == 3 and calls == {"a": 1, "b": 1, "c": 1}
    with pytest.raises(KeyError):
        info["zzz"]


def test_an_unknown_key_looked_up_computes_nothing() -> None:
    info, calls, _ = _toy()
    assert info.get("episode") is None and "episode" not in info  # what SB3 asks each step
    assert calls == {"a": 1, "b": 0, "c": 0}


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return list(a) == list(b) and all(
        np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k] for k in a
    )


@pytest.mark.parametrize(
    "use",
    [
        dict, lambda x: {**x}, lambda x: (lambda **k: k)(**x), lambda x: pickle.loads(pickle.dumps(x)),
        copy.copy, copy.deepcopy, lambda x: x.copy(), lambda x: dict(x.items()),
        lambda x: dict(zip(x.keys(), x.values(), strict=True)), lambda x: x | {},
        lambda x: {} | x,
    ],
)  # fmt: skip
def test_every_way_of_reading_it_whole_gives_the_plain_dict(use: Any) -> None:
    info, _, plain = _toy()
    info["b"]  # one key read first: the order must still be the table's
    out = use(info)
    assert type(out) is dict and _same(out, plain)


def test_comparison_length_repr_and_json_see_every_key() -> None:
    info, _, plain = _toy()
    assert len(info) == 3 and list(reversed(info)) == ["c", "b", "a"]
    scalars = {"a": 1.5, "b": True}  # == of dicts holding arrays raises, lazy or not
    getters = {k: (lambda key: lambda snap: snap[key])(k) for k in scalars}
    lazy = LazyInfo(getters, dict, scalars)
    assert lazy == scalars and scalars == lazy and not (lazy != scalars)
    assert lazy != {"a": 1.5} and lazy == LazyInfo(getters, dict, scalars)
    fresh, _, _ = _toy()
    assert repr(fresh) == repr(plain)
    fresh, _, _ = _toy()
    listed = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in plain.items()}
    assert json.loads(json.dumps(fresh, default=lambda v: v.tolist())) == listed


def test_mutations_keep_the_key_order_of_a_dict() -> None:
    info, _, _ = _toy()
    info["episode"] = {"r": 1.0}  # a wrapper's key, added before any value is read
    info["c"] = "mine"  # a user's value for a key not yet computed wins
    assert list(info) == ["a", "b", "c", "episode"] and info["c"] == "mine"
    info, _, _ = _toy()
    del info["b"]
    assert list(info) == ["a", "c"] and "b" not in info
    info, _, _ = _toy()
    assert info.pop("c")[2] == 2.0 and info.setdefault("b", False) is True
    assert info.setdefault("d", 4) == 4 and list(info) == ["a", "b", "d"]
    info |= {"e": 5}
    assert info["e"] == 5 and info.popitem() == ("e", 5)
    info.clear()
    assert info == {} and len(info) == 0


def _assert_same_info(late: dict[str, Any], eager: dict[str, Any], rng: Any = None) -> None:
    """Key by key (each read alone, in ``rng``'s order): the same types and dtypes and equal
    values; then the same keys in the same order."""
    keys = list(eager)
    if rng is not None:
        rng.shuffle(keys)
    for key in keys:
        want = eager[key]
        got = late[key]
        assert type(got) is type(want), key
        if isinstance(want, np.ndarray):
            assert got.dtype == want.dtype and got.shape == want.shape, key
            assert got.flags.c_contiguous and got.flags.writeable, key
            np.testing.assert_array_equal(got, want, err_msg=key)
        else:
            assert got == want, key
    assert list(late) == list(eager) == list(INFO_KEYS)


@pytest.mark.parametrize("mode", MODES)
def test_the_env_info_read_late_equals_the_info_built_at_once(mode: str) -> None:
    """Every step's info, each key read alone only after two more steps (in an order of its
    own), equals the same step's info read whole at once, and that one the env's state."""
    env = CupboardEnv(assistance=mode)
    rng = np.random.default_rng(3)
    _, info = env.reset(seed=3)
    held: list[tuple[dict[str, Any], dict[str, Any]]] = []
    core = env.core
    for _ in range(40):
        action = rng.uniform(-1.2, 1.2, 3).astype(np.float32)
        _, reward, terminated, _, info = env.step(action)
        eager = dict(core.info(0))  # the same step's info, every value computed now
        assert terminated == (eager["success"] or eager["physics_error"])
        assert reward == pytest.approx(sum(eager[k] for k in INFO_KEYS[-4:]), abs=1e-12)
        np.testing.assert_array_equal(eager["ee_position"], env.scene.wrist_position)
        np.testing.assert_array_equal(
            eager["operator_force"], np.clip(action.astype(np.float64), -1, 1) * env.max_force
        )
        out = env.controller.outputs
        np.testing.assert_array_equal(eager["guide_weights"], out.guide[:, G_W])
        assert eager["energy"] == out.energy[E_STORAGE] and eager["task"] == env.episode_start()[0]
        held.append((info, eager))
        if len(held) > 2:
            late, want = held.pop(0)
            _assert_same_info(late, want, rng)
        if terminated:
            break


def test_a_pickled_or_copied_info_is_the_plain_dict() -> None:
    env = CupboardEnv(assistance="multi")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.4, 0.0, 0.3], np.float32))
    want = dict(env.core.info(0))
    for out in (pickle.loads(pickle.dumps(info)), copy.deepcopy(info), info.copy()):
        assert type(out) is dict
        _assert_same_info(out, want)


def test_the_vector_info_read_late_equals_sync_vector_env() -> None:
    """The native vector env's lazy info, read two steps late, equals SyncVectorEnv's."""
    n = 3
    native = gym.make_vec(pvf_gym.ENV_ID, n, num_threads=1, assistance="multi")
    sync = gym.make_vec(pvf_gym.ENV_ID, n, vectorization_mode="sync", assistance="multi")
    native.reset(seed=5)
    sync.reset(seed=5)
    rng = np.random.default_rng(5)
    held = []
    for _ in range(12):
        actions = rng.uniform(-1.0, 1.0, (n, 3)).astype(np.float32)
        got = native.step(actions)[4]
        want = sync.step(actions)[4]
        held.append((got, dict(want)))
        if len(held) > 2:
            late, expected = held.pop(0)
            assert list(late) == list(expected)
            for key, value in expected.items():
                mine = late[key]
                assert type(mine) is type(value) and mine.dtype == value.dtype, key
                assert mine.flags.c_contiguous, key
                np.testing.assert_array_equal(mine, value, err_msg=key)
    native.close()
    sync.close()


def test_info_tells_the_episode_assistance_mode_single_and_vector() -> None:
    """``info["assistance"]`` is the mode the reset chose, after reset and every step, in
    the single env and per copy in the native vector env (with its ``_assistance`` mask)."""
    env = gym.make(pvf_gym.ENV_ID)
    vec = gym.make_vec(pvf_gym.ENV_ID, num_envs=3)
    try:
        for mode in ("none", "single", "multi"):
            _, info = env.reset(seed=1, options={"assistance": mode})
            assert info["assistance"] == mode
            *_, info = env.step(np.zeros(3, np.float32))
            assert info["assistance"] == mode and dict(info)["assistance"] == mode
        modes = ["multi", "none", "single"]
        _, infos = vec.reset(seed=1, options={"assistance": modes})
        assert list(infos["assistance"]) == modes and infos["_assistance"].all()
        *_, infos = vec.step(np.zeros((3, 3), np.float32))
        assert list(infos["assistance"]) == modes
    finally:
        env.close()
        vec.close()
