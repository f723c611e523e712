"""The experimental design: users × tasks × modes (× methods) × episodes, seeds and run order.

As in the paper's pilot study, every user does every episode of every task in every
mode. The three modes of one (user, task, episode) share one seed, so they are the same
person with the same noise, and differ only by the assistance: the comparisons in
:mod:`pvf_gym.benchmark.stats` are paired on that. The assistance method
(``assistance_method`` of the env) is one more factor, crossed with "multi" only, the
mode it applies to: "none" and "single" run once per (user, task, episode) and record no
method, and every method's "multi" episode shares their seed. Each user's episodes run in an order
shuffled from the base seed (the paper randomised its users' order; scripted users have
no learning effects, so here it only guards against order-dependent bugs).
"""

from __future__ import annotations

import importlib
import inspect
import json
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pvf_gym import assist
from pvf_gym.benchmark.values import parse_query
from pvf_gym.control import ASSISTANCE_MODES

# Env kwargs the benchmark sets itself, with the reason a user may not: the design's
# modes and tasks are what the paired comparison is made of, and rendering would only
# slow every worker down.
RUNNER_ENV_KWARGS = {
    "assistance": "one env per mode of --modes",
    "assistance_method": "one env per method of --methods",
    "task": "per episode from --tasks, through reset",
    "render_mode": "None: the benchmark does not render",
}


DEFAULT_METHOD = assist.DEFAULT_METHOD
"""The env's default ``assistance_method`` (the one name in :mod:`pvf_gym.assist`)."""


@dataclass(frozen=True)
class OperatorSpec:
    """An operator named by an importable factory and its keyword arguments.

    Workers rebuild operators from specs (``"module:function"`` plus kwargs) rather than
    receiving live objects, so any operator a user can import can be benchmarked.
    """

    name: str
    factory: str
    kwargs: dict[str, Any] = field(default_factory=dict)

    def build(self) -> Any:
        """Import the factory and call it; errors name the spec and say what is wrong."""
        return resolve_factory(self.factory)(**self.kwargs)


POPULATION_FACTORY = "agents:population_member"
"""The factory of ``--operators population``: one person of the default population."""
SCRIPTED_FACTORY = "agents:scripted_member"
"""The factory of ``--operators scripted``: one of the older scripted styles."""


def population_specs(
    users: int,
    seed: int,
    factory: str = POPULATION_FACTORY,
    prefix: str = "user",
    change_of_mind: float | None = None,
) -> list[OperatorSpec]:
    """The population: ``user0 .. user{users-1}`` (the scripted styles: ``scripted0 ..``).

    ``change_of_mind`` (``--change-of-mind``, people only) becomes every person's factory
    kwarg, so it is in each operator's spec in ``design.json``.
    """
    if users < 1:
        raise ValueError(f"--users must be >= 1, got {users}")
    extra = {} if change_of_mind is None else {"change_of_mind": float(change_of_mind)}
    return [OperatorSpec(f"{prefix}{i}", factory, {"index": i, "n": users, "seed": seed, **extra})
            for i in range(users)]  # fmt: skip


def add_cwd_to_path() -> None:
    """Put the current folder first on ``sys.path``, as ``python -m`` does.

    ``pvf`` is a console script, whose ``sys.path`` starts with the script's folder, not
    the current one; without this, ``--operators my_ops:make`` would not find the
    ``my_ops.py`` beside the user. Spawned workers inherit the parent's ``sys.path``.
    """
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)


def resolve_factory(path: str) -> Any:
    """The callable ``module:attr`` names; a clear ValueError if it does not import.

    Modules are looked up with the current folder on ``sys.path`` (:func:`add_cwd_to_path`).
    """
    module_name, sep, attr = path.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"operator factory {path!r} must look like 'package.module:function'")
    add_cwd_to_path()
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(
            f"operator factory {path!r}: cannot import {module_name!r} ({exc})"
        ) from exc
    except Exception as exc:  # noqa: BLE001 - a module that fails at import is user code
        raise ValueError(
            f"operator factory {path!r}: importing {module_name!r} raised "
            f"{type(exc).__name__}: {' '.join(str(exc).split())}"
        ) from exc
    try:
        factory = getattr(module, attr)
    except AttributeError as exc:
        raise ValueError(f"operator factory {path!r}: {module_name!r} has no {attr!r}") from exc
    if not callable(factory):
        raise ValueError(f"operator factory {path!r} is not callable")
    return factory


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of the design; ``key`` identifies it in ``episodes.csv``."""

    user: str
    user_index: int
    task: str
    mode: str
    episode: int
    seed: int
    order: int
    method: str = ""
    """The assistance method of a "multi" episode; empty in the other modes."""

    @property
    def key(self) -> tuple[str, str, str, int, str]:
        """(user, task, mode, episode, method): unique within a run."""
        return (self.user, self.task, self.mode, self.episode, self.method)


def episode_seed(base_seed: int, user_index: int, task_index: int, episode: int) -> int:
    """The seed of one (user, task, episode), shared by its three modes.

    ``task_index`` is the task's place among the env's tasks (its guide's index), so a run
    of some of the tasks repeats the same episodes as a run of all of them.
    """
    state = np.random.SeedSequence([base_seed, user_index, task_index, episode])
    return int(state.generate_state(1, dtype=np.uint32)[0])


def check_choices(values: tuple[str, ...], valid: tuple[str, ...], what: str) -> tuple[str, ...]:
    """Return ``values`` if all are valid and not empty, else a ValueError listing the valid ones."""
    if not values:
        raise ValueError(f"no {what} given; valid: {', '.join(valid)}")
    bad = [v for v in values if v not in valid]
    if bad:
        raise ValueError(f"unknown {what} {bad}; valid: {', '.join(valid)}")
    if len(set(values)) != len(values):
        raise ValueError(f"repeated {what} in {list(values)}")
    return values


def make_design(
    users: list[OperatorSpec],
    tasks: tuple[str, ...],
    modes: tuple[str, ...] = ASSISTANCE_MODES,
    episodes: int = 10,
    seed: int = 0,
    all_tasks: tuple[str, ...] | None = None,
    methods: tuple[str, ...] = (DEFAULT_METHOD,),
) -> list[EpisodeSpec]:
    """All episodes, each user's in a shuffled order (users interleaved for the workers).

    ``all_tasks`` are the env's tasks (default: ``tasks``); ``tasks`` must be among them.
    The tasks come from the env's guides (see :mod:`pvf_gym.envs.tasks`), so the caller
    passes them rather than this module listing any. ``methods`` cross "multi" (module
    docstring); with the one default method the design is the one from before methods,
    episode for episode and in the same order.
    """
    universe = tasks if all_tasks is None else all_tasks
    check_choices(tasks, universe, "tasks")
    check_choices(modes, ASSISTANCE_MODES, "modes")
    if not methods or len(set(methods)) != len(methods):
        raise ValueError(f"methods {list(methods)} must be given, each once")
    if episodes < 1:
        raise ValueError(f"episodes={episodes} must be >= 1")
    if not users:
        raise ValueError("no operators to benchmark")
    names = [u.name for u in users]
    if len(set(names)) != len(names):
        raise ValueError(f"operator names must be unique, got {names}")
    per_user = []
    for ui, user in enumerate(users):
        rows = [
            (task, mode, e, episode_seed(seed, ui, universe.index(task), e), method)
            for task in tasks
            for e in range(episodes)
            for mode in modes
            for method in (methods if mode == "multi" else ("",))
        ]
        order = np.random.default_rng([seed, ui]).permutation(len(rows))
        per_user.append(
            [
                EpisodeSpec(user.name, ui, *rows[j][:4], order=k, method=rows[j][4])
                for k, j in enumerate(order)
            ]
        )
    return [spec for group in zip(*per_user, strict=True) for spec in group]


def available_methods() -> tuple[str, ...]:
    """The registered assistance methods (``pvf_gym.assist.available()``), names only.

    A ``MODULE:FACTORY`` method is valid as well; the env checks it when it is built.
    """
    return tuple(assist.available())


def method_entry(label: str) -> tuple[str, dict[str, Any]]:
    """A ``--methods`` entry ``NAME[?KEY=VALUE&...]`` as (the method, its own parameters).

    The entry itself is the method's label in the design, ``episodes.csv`` and the reports,
    so two entries of one method with different parameters are two arms of the comparison
    (``escape,escape?escape_factor=50``). The parameters are the env's
    ``assistance_params`` for that method alone (:func:`make_kwargs`).
    """
    name, mark, query = label.partition("?")
    where = f"--methods entry {label!r}"
    if mark and not query.strip("&"):
        raise ValueError(f"{where}: nothing after '?'; write NAME?KEY=VALUE&KEY=VALUE")
    return name.strip(), parse_query(query, where, "method parameter")


def check_methods(methods: tuple[str, ...]) -> tuple[str, ...]:
    """``methods`` if each is a registered name or ``MODULE:FACTORY``; else a ValueError.

    Each may carry its own parameters (:func:`method_entry`). A ``MODULE:FACTORY`` is
    imported (by the env) with the current folder on ``sys.path``, as an operator factory
    is (:func:`add_cwd_to_path`).
    """
    valid = available_methods()
    names = [method_entry(m)[0] for m in methods]
    if any(":" in n for n in names):
        add_cwd_to_path()
    if not methods:
        raise ValueError(f"no --methods given; valid: {', '.join(valid)} or MODULE:FACTORY")
    bad = [m for m, n in zip(methods, names, strict=True) if n not in valid and ":" not in n]
    if bad:
        raise ValueError(f"unknown --methods {bad}; valid: {', '.join(valid)} or MODULE:FACTORY")
    if len(set(methods)) != len(methods):
        raise ValueError(f"repeated --methods in {list(methods)}")
    return methods


def check_env_id(env_id: str) -> str:
    """``env_id`` if Gymnasium knows it (``import pvf_gym`` registers ours); else a ValueError."""
    from gymnasium.envs.registration import registry

    if env_id not in registry:
        ours = sorted(k for k in registry if k.startswith("pvf_gym/"))
        raise ValueError(f"unknown --env-id {env_id!r}; registered: {', '.join(ours)}")
    return env_id


def make_kwargs(env_kwargs: Mapping[str, Any], mode: str, method: str) -> dict[str, Any]:
    """The kwargs of ``gym.make`` for one (mode, method) env of a job.

    The method and its ``assistance_params`` apply to "multi" only, so the other modes
    are built without them (the same env whatever methods the run compares); the default
    method is not passed, so an env's default is what "paper" means. A method's own
    parameters (``escape?escape_factor=50``, :func:`method_entry`) update the run's
    ``assistance_params`` for that method only.
    """
    kwargs = {"assistance": mode, **env_kwargs}
    if mode != "multi":
        kwargs.pop("assistance_params", None)
        return kwargs
    name, params = method_entry(method) if method else ("", {})
    if name and name != DEFAULT_METHOD:
        kwargs["assistance_method"] = name
    if params:
        kwargs["assistance_params"] = {**(kwargs.get("assistance_params") or {}), **params}
    return kwargs


def nest_dotted(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``{"assistance_params.escape_factor": 100}`` → ``{"assistance_params": {"escape_factor": 100}}``.

    A dotted key sets one entry of a dict-valued env kwarg (``pvf sweep --param``,
    ``--env-kwarg``); several dotted keys with one head fill one dict.
    """
    out: dict[str, Any] = {k: v for k, v in flat.items() if "." not in k}
    for key, value in flat.items():
        head, dot, rest = key.partition(".")
        if not dot:
            continue
        if not head or not rest:
            raise ValueError(f"{key!r} must be KWARG.KEY (e.g. assistance_params.escape_factor)")
        inner = out.get(head, {})
        if not isinstance(inner, dict):
            raise ValueError(f"{key!r}: {head!r} is given both as a value and as a dict")
        out[head] = {**inner, rest: value}
    return out


def env_keywords() -> tuple[str, ...]:
    """The keyword arguments ``CupboardEnv.__init__`` takes, read from its signature, and a
    scene family's (``scene_seed``, ``n_goals``: :data:`pvf_gym.envs.shelves.FAMILY_KWARGS`).

    Read rather than listed here, so a kwarg added to the env later is valid at once.
    The env module is imported only when asked, keeping this module free of MuJoCo. An env
    id that does not take a family's kwargs rejects them when
    :func:`pvf_gym.benchmark.runner.check_env` builds it.
    """
    from pvf_gym.envs.cupboard import CupboardEnv
    from pvf_gym.envs.shelves import FAMILY_KWARGS

    kinds = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    params = list(inspect.signature(CupboardEnv.__init__).parameters.values())[1:]
    return tuple(p.name for p in params if p.kind in kinds) + FAMILY_KWARGS


def check_env_kwargs(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``env_kwargs`` as a dict if every key is one a user may set, else a ValueError.

    Only the keys are checked here; whether the env accepts the values is for the env to
    say (see :func:`pvf_gym.benchmark.runner.check_env`). Dotted keys (``KWARG.KEY``) are
    entries of a dict-valued kwarg and come back nested (:func:`nest_dotted`).
    """
    valid = env_keywords()
    for dotted in env_kwargs:
        key = dotted.partition(".")[0]
        if key in RUNNER_ENV_KWARGS:
            raise ValueError(
                f"env kwarg {key!r} is set by the benchmark itself ({RUNNER_ENV_KWARGS[key]})"
            )
        if key not in valid:
            settable = [k for k in valid if k not in RUNNER_ENV_KWARGS]
            raise ValueError(
                f"unknown env kwarg {key!r}; valid: {', '.join(settable)} "
                "(the keywords of pvf_gym.envs.cupboard.CupboardEnv, and a scene family's)"
            )
    return nest_dotted(env_kwargs)


def check_same_env_kwargs(
    previous: Mapping[str, Any], env_kwargs: Mapping[str, Any], where: str
) -> None:
    """Refuse to resume a run whose recorded design used other env kwargs.

    The episode keys do not contain the env kwargs, so without this check a resumed run
    would silently mix episodes of two different envs in one table. Values are compared
    as canonical JSON, so ``20`` and ``20.0`` or ``true`` and ``1`` count as different, as
    they are on the command line. A design recorded before env kwargs existed used none.
    """
    before = previous.get("env_kwargs", {})
    if json.dumps(before, sort_keys=True) != json.dumps(dict(env_kwargs), sort_keys=True):
        raise ValueError(
            f"{where} was run with env kwargs {format_env_kwargs(before)}, "
            f"not {format_env_kwargs(env_kwargs)}; "
            "rerun with the same --env-kwarg flags or use another --out folder"
        )


def format_env_kwargs(env_kwargs: Mapping[str, Any]) -> str:
    """``{guides='lib.npz', max_force=20}``: near the command line, with the types visible.

    Keys are sorted, as design.json stores them, so a recorded and a new set of kwargs
    print in the same order and their difference is easy to spot.
    """
    if not env_kwargs:
        return "{} (none)"
    return "{" + ", ".join(f"{k}={v!r}" for k, v in sorted(env_kwargs.items())) + "}"


def scene_folders(out: Path, env_ids: Sequence[str]) -> dict[str, Path]:
    """Each scene's run folder: ``out`` itself for one scene, else ``out/<env id>/``.

    The env id's ``/`` becomes ``_`` (``pvf_gym_Fork-v0``), so every scene's folder is one
    level below ``out``, beside the leaderboard.
    """
    if len(env_ids) == 1:
        return {env_ids[0]: out}
    return {e: out / e.replace("/", "_") for e in env_ids}


def check_same_scene(previous: Mapping[str, Any], env_id: str, where: str) -> None:
    """Refuse to resume a run of another env id (its episode keys would look the same)."""
    from pvf_gym import ENV_ID

    before = previous.get("env_id", ENV_ID)
    if before != env_id:
        raise ValueError(
            f"{where} was run on {before}, not {env_id}; rerun with the same --env-id or use "
            "another --out folder"
        )
