"""Trained operators: stable-baselines3 policies behind the operator interface.

Where the models live
---------------------
Shipped models are folders in the repo's ``assets/operators/<name>/``, which the wheel
installs as ``pvf_gym/assets/operators/<name>/`` (package data ``operators/**/*``);
:func:`pvf_gym.paths.asset_path` finds them in both cases. Each folder holds:

* ``model.zip`` — the SB3 model (``PPO``/``SAC`` ``.save``), deterministic at load;
* ``model.json`` — its record, written by ``pvf train`` (:mod:`agents.training`): the
  exact command, seed, algorithm, env kwargs, library versions, wall time and
  evaluation results;
* ``vecnormalize.npz`` — the frozen observation statistics (mean, var) when the run
  used ``VecNormalize``; plain arrays rather than SB3's pickle, so loading a shipped
  model never unpickles anything but the model's own zip.

``available()`` lists the shipped names; ``load(name)`` takes a name or the path of any
model folder (or its ``model.zip``), e.g. the ``--out`` folder of a ``pvf train`` run.

Errors name the file: a missing ``model.zip``/``model.json``/``vecnormalize.npz``
raises ``FileNotFoundError``; a damaged zip, a zip that is not an SB3 model, a model of
another algorithm than its JSON says, a bad JSON or wrong spaces raise ``ValueError``.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from agents.body import BodyOperator
from agents.limits import LimitRows, Limits
from agents.person import PersonParams
from pvf_gym import files
from pvf_gym.benchmark.operator import BoundOperator, EnvFacts
from pvf_gym.conventions import DEFAULT_MAX_FORCE, OBS_FORCE
from pvf_gym.numpy_policy import NumpyActor, actor_from_model, read_actor
from pvf_gym.paths import asset_path

FORMAT_VERSION = 1
MODEL_FILE = "model.zip"
META_FILE = "model.json"
NORM_FILE = "vecnormalize.npz"
OPERATORS_DIR = "operators"
OBS_SHAPE = (15,)
ACTION_SHAPE = (3,)
# Entries SB3 writes into a model zip, per algorithm: the optimizer files tell PPO
# (one optimizer for the actor-critic) and SAC (actor, critic, entropy) apart.
_ZIP_SIGNATURE = {"ppo": {"policy.optimizer.pth"}, "sac": {"actor.optimizer.pth"}}
_REQUIRED_META = ("algo", "format_version", "command")


def trained_max_force(metadata: dict[str, Any]) -> float:
    """The ``max_force`` (N per unit action) a model was trained with, from its ``model.json``.

    The limits record holds it; otherwise the training env's kwargs, else the env's default.
    """
    limits = metadata.get("limits") or metadata.get("body") or {}
    if "max_force" in limits:
        return float(limits["max_force"])
    env_kwargs = (metadata.get("config") or {}).get("env_kwargs") or {}
    return float(env_kwargs.get("max_force", DEFAULT_MAX_FORCE))


def to_training_units(obs: NDArray[np.float32], scale: float) -> NDArray[np.float32]:
    """``obs`` with its felt force in the training env's units: times env / training max_force.

    ``scale`` is 1 when the env is the one the model was trained in; the observation is then
    returned unchanged (the same object), so nothing differs from an unbound operator.
    Works on one observation (15,) or on rows of them (n, 15), elementwise.
    """
    if scale == 1.0:
        return obs
    out = np.array(obs, dtype=np.float32, copy=True)
    out[..., OBS_FORCE] *= np.float32(scale)
    return out


def to_env_units(action: NDArray[np.float32], scale: float) -> NDArray[np.float32]:
    """An action in the training env's units as one of the env driven: times training / env
    max_force, clipped to the env's box (the force in newtons is kept where the box allows).

    Works on one action (3,) or on rows of them (n, 3), elementwise.
    """
    if scale == 1.0:
        return action
    return np.clip(np.asarray(action, dtype=np.float64) * scale, -1.0, 1.0).astype(np.float32)


INFERENCE_ROWS = 32
"""Rows of every forward pass of a trained policy: inference runs in blocks of at most this.

The batched benchmark must write the same bytes at any batch size, so a row's action may
not depend on how many rows come with it. torch's float32 kernels, and the BLAS under
numpy, choose their blocking by the shape of the batch and the row's place in it (torch
2.13: ``model.predict`` on n rows differed from n one-row calls by 6e-8 to 2e-6). The
policies now run in :mod:`pvf_gym.numpy_policy`, which computes every row alone with the
same operations, so a row's bits depend on nothing else and a block is only a bound on
the work of one call (no padding rows).
"""


class Policy(Protocol):
    """What :class:`LimitedOperator` wraps: a deterministic ``predict`` with a name.

    A policy may also have ``predict_batch(obs) -> actions``, (n, 15) -> (n, 3), which must
    give row k exactly what ``predict(obs[k])`` gives (as :class:`TrainedOperator`'s does);
    the batched operator then makes one call per step instead of one per row.
    """

    name: str
    metadata: dict[str, Any]

    def predict(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """The command for one (delayed) observation, in units of ``max_force``."""
        ...


def _one_row(obs: NDArray[np.float32]) -> NDArray[np.float32]:
    """One observation as a batch of one row, checked for the env's shape."""
    obs = np.asarray(obs)
    if obs.shape != OBS_SHAPE:
        raise ValueError(f"observation must have shape {OBS_SHAPE}, got {obs.shape}")
    return obs[None]


def _rows(obs: NDArray[np.float32]) -> NDArray[np.float32]:
    """A batch of observations, checked: (n, 15)."""
    obs = np.asarray(obs)
    if obs.ndim != 2 or obs.shape[1:] != OBS_SHAPE:
        raise ValueError(f"observations must have shape (n, {OBS_SHAPE[0]}), got {obs.shape}")
    return obs


def _check_mask(seeds: Sequence[int | None], mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``reset_batch``'s mask as a 1-D bool array with one seed per row."""
    rows = np.asarray(mask, dtype=np.bool_)
    if rows.ndim != 1 or len(seeds) != len(rows):
        raise ValueError(
            f"reset_batch needs one seed per row of a 1-D mask, got {len(seeds)} seeds "
            f"for a mask of shape {rows.shape}"
        )
    return rows


class TrainedOperator(BoundOperator):
    """A trained policy as an operator: ``reset(seed)`` and ``__call__(obs, info)``.

    The policy acts deterministically (the Gaussian's mean, or SAC's squashed mean), so
    the same observation always gives the same action and the operator has no state to
    reset. Observations are normalised with the training run's frozen statistics first,
    exactly as ``VecNormalize`` did during evaluation.

    ``model`` is an SB3 model, whose actor is exported to numpy here, or an exported
    :class:`~pvf_gym.numpy_policy.NumpyActor` (what :func:`load` reads, without torch); the
    policy runs in numpy either way.

    It is also a batch operator (:class:`~pvf_gym.benchmark.operator.BatchOperator`):
    ``act_batch`` acts for n copies in one call. Every call, single or batched, runs the
    policy in blocks of :data:`INFERENCE_ROWS` rows, so a row's action is the same bits
    whatever the batch size and the other rows.
    """

    def __init__(
        self,
        model: Any,
        name: str,
        metadata: dict[str, Any] | None = None,
        obs_mean: NDArray[np.float64] | None = None,
        obs_var: NDArray[np.float64] | None = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
    ) -> None:
        self.model = model
        self.actor = model if isinstance(model, NumpyActor) else actor_from_model(model)
        self.name = name
        self.metadata = metadata or {}
        self.obs_mean = obs_mean
        self.obs_std = None if obs_var is None else np.sqrt(obs_var + epsilon)
        self.clip_obs = float(clip_obs)
        self.train_max_force = trained_max_force(self.metadata)
        self.env_max_force = self.train_max_force

    def on_bind(self, facts: EnvFacts) -> None:
        """Act in the env's force units: its ``max_force`` may differ from the training env's."""
        self.env_max_force = facts.max_force

    @classmethod
    def from_files(
        cls, folder: Path, model: Any, norm_meta: dict[str, Any] | None
    ) -> TrainedOperator:
        """An operator around an in-memory ``model`` and the stats saved in ``folder``."""
        mean = var = None
        kwargs: dict[str, float] = {}
        if norm_meta:
            mean, var = _read_stats(folder / NORM_FILE)
            kwargs = {"clip_obs": norm_meta["clip_obs"], "epsilon": norm_meta["epsilon"]}
        return cls(model, folder.name, None, mean, var, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        """Nothing to reset: the deterministic policy has no memory or randomness."""

    def reset_batch(self, seeds: Sequence[int | None], mask: NDArray[np.bool_]) -> None:
        """Nothing to reset in any row (see :meth:`reset`); the arguments are checked."""
        _check_mask(seeds, mask)

    def normalize(self, obs: NDArray[np.float32]) -> NDArray[np.float64]:
        """The observation the policy was trained on (VecNormalize's formula), elementwise."""
        x = np.asarray(obs, dtype=np.float64)
        if self.obs_mean is None or self.obs_std is None:
            return x
        return np.clip((x - self.obs_mean) / self.obs_std, -self.clip_obs, self.clip_obs)

    def predict_batch(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """The deterministic actions for (n, 15) observations, as (n, 3) float32 in [-1, 1].

        The policy runs on blocks of at most :data:`INFERENCE_ROWS` rows, each row alone
        (:mod:`pvf_gym.numpy_policy`), so row k's action does not depend on n or on the other rows.
        """
        x = self.normalize(_rows(obs))
        n = len(x)
        actions = np.empty((n, *ACTION_SHAPE), dtype=np.float32)
        for start in range(0, n, INFERENCE_ROWS):
            rows = x[start : start + INFERENCE_ROWS]
            actions[start : start + len(rows)] = self.actor(rows).reshape(len(rows), *ACTION_SHAPE)
        return np.clip(actions, -1.0, 1.0)

    def predict(self, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """The deterministic action for one observation: :meth:`predict_batch` of one row."""
        return self.predict_batch(_one_row(obs))[0]

    def act_batch(self, obs: NDArray[np.float32], infos: dict[str, Any]) -> NDArray[np.float32]:
        """The (n, 3) actions for n copies; ``infos`` is unused (the policy sees only the observation, as in ``__call__``)."""
        rows = to_training_units(_rows(obs), self.env_max_force / self.train_max_force)
        return to_env_units(self.predict_batch(rows), self.train_max_force / self.env_max_force)

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        """The action for ``obs``; ``info`` is unused (the policy sees only the observation)."""
        return self.act_batch(_one_row(obs), {})[0]

    def __repr__(self) -> str:
        return f"TrainedOperator({self.name!r}, algo={self.metadata.get('algo')!r})"


def _predict_rows(policy: Policy, seen: NDArray[np.float32]) -> NDArray[np.float64]:
    """The policy's (n, 3) commands for n observations: one ``predict_batch`` if it has one.

    Float64 holds every command exactly (float32 or not), as :meth:`LimitRows.limit <agents.limits.LimitRows.limit>`
    reads it, so a policy without ``predict_batch`` acts as it did one row at a time.
    """
    predict_batch = getattr(policy, "predict_batch", None)
    if callable(predict_batch):
        commands = np.asarray(predict_batch(seen), dtype=np.float64)
    else:
        commands = np.array([np.asarray(policy.predict(row), dtype=np.float64) for row in seen])
    return commands.reshape(len(seen), *ACTION_SHAPE)


class LimitedOperator(BoundOperator):
    """A trained policy acting as the limited person it was trained as (:mod:`agents.limits`).

    ``pvf benchmark`` hands operators the env's raw observations; the policy was trained
    on delayed ones and its force was rate- and norm-limited by the training wrapper.
    This operator applies the same :class:`~agents.limits.LimitState` itself, so the
    benchmark measures the policy under the limits it learned with. It has state (the
    observation FIFO, the last force), cleared by :meth:`reset`; the first call after a
    reset takes the episode's first observation.

    As a batch operator it keeps the limits of every row in one
    :class:`~agents.limits.LimitRows`, started by ``reset_batch``, vectorised like the
    policy call, which runs once per step for all rows. The
    single-env ``reset``/``__call__`` is the same step on a one-row set of its own, so
    checking an operator with both interfaces (``check_operator``) does not mix them.
    """

    def __init__(self, policy: Policy, limits: Limits, dt: float, max_force: float) -> None:
        self.policy = policy
        self.name = policy.name
        self.metadata = policy.metadata
        self.limits = limits
        self.train_max_force = float(max_force)
        self.env_max_force = float(max_force)
        self._dt = float(dt)
        self._single = LimitRows(limits, self._dt, self.train_max_force)
        self._batch = LimitRows(limits, self._dt, self.train_max_force)

    def on_bind(self, facts: EnvFacts) -> None:
        """Act in the env: the limits at its ``dt``, the forces in its ``max_force`` units.

        The policy keeps the units it was trained in: the felt force it sees and the force
        it commands are converted, so the newtons it applies do not change with the env's
        ``max_force`` (up to the env's box). Every row starts afresh, and the number of
        batch rows is fixed again by the next batch call.
        """
        self.env_max_force = facts.max_force
        self._dt = facts.dt
        self._single = LimitRows(self.limits, self._dt, self.train_max_force)
        self._batch = LimitRows(self.limits, self._dt, self.train_max_force)

    def reset(self, seed: int | None = None) -> None:
        """Forget the previous episode: the next call starts a new delay FIFO and force."""
        self._single.reset(np.ones(1, dtype=np.bool_))

    def reset_batch(self, seeds: Sequence[int | None], mask: NDArray[np.bool_]) -> None:
        """Start new episodes in the rows of ``mask`` (their next observations come first).

        ``len(mask)`` is the number of copies, fixed by the first call; the seeds are unused
        (the policy and the limits are deterministic).
        """
        self._batch.reset(_check_mask(seeds, mask))

    def _step(self, rows: LimitRows, obs: NDArray[np.float32]) -> NDArray[np.float32]:
        """One step of ``rows``: delay each row's observation, one policy call, limit each."""
        obs = to_training_units(_rows(obs), self.env_max_force / self.train_max_force)
        applied = rows.limit(_predict_rows(self.policy, rows.observe(obs)))
        return to_env_units(applied, self.train_max_force / self.env_max_force)

    def act_batch(self, obs: NDArray[np.float32], infos: dict[str, Any]) -> NDArray[np.float32]:
        """The (n, 3) limited forces for n copies; ``infos`` is unused."""
        return self._step(self._batch, obs)

    def __call__(self, obs: NDArray[np.float32], info: dict[str, Any]) -> NDArray[np.float32]:
        """The limited force for the observation ``delay`` steps old."""
        return self._step(self._single, _one_row(obs))[0]

    def __repr__(self) -> str:
        return f"LimitedOperator({self.name!r}, limits={self.limits})"


def limited(policy: TrainedOperator, record: dict[str, Any]) -> LimitedOperator:
    """``policy`` under the limits of a ``model.json`` ``limits`` record."""
    limits = Limits(
        force_limit_n=float(record["force_limit_n"]),
        delay_s=float(record["delay_s"]),
        max_force_rate_n_per_s=float(record["max_force_rate_n_per_s"]),
        # A record written before the arm's damping was modelled was trained without it.
        arm_damping_ns_per_m=float(record.get("arm_damping_ns_per_m", 0.0)),
    )
    return LimitedOperator(policy, limits, float(record["dt"]), float(record["max_force"]))


def embodied(policy: TrainedOperator, record: dict[str, Any]) -> BodyOperator:
    """``policy`` in the human body of a ``model.json`` ``body`` record (:mod:`agents.body`)."""
    return BodyOperator(
        policy,
        PersonParams(**record["person"]),
        float(record["reach"]),
        list(record["scenes"]),
        float(record["max_force"]),
    )


def operators_root() -> Path | None:
    """The shipped ``operators/`` folder, or None when no model is shipped."""
    try:
        return asset_path(OPERATORS_DIR)
    except FileNotFoundError:
        return None


def available() -> list[str]:
    """Names of the shipped trained operators (folders with a model and its JSON)."""
    root = operators_root()
    if root is None:
        return []
    return sorted(
        p.name for p in root.iterdir() if (p / MODEL_FILE).is_file() and (p / META_FILE).is_file()
    )


def load(
    name: str | os.PathLike[str], device: str = "cpu"
) -> TrainedOperator | LimitedOperator | BodyOperator:
    """Load a shipped operator by name, or any model folder (or its ``model.zip``) by path.

    A model trained in a human body (``model.json`` has ``body``) comes back as a
    :class:`~agents.body.BodyOperator` acting through that body, on the scenes it was
    trained on; one trained under a person's limits (``limits``) as a
    :class:`LimitedOperator` that applies them; others as a :class:`TrainedOperator`.
    The policy's actor is read from the zip into numpy (:mod:`pvf_gym.numpy_policy`): loading
    and acting import neither torch nor stable-baselines3, and ``device`` is unused.

    Raises ``FileNotFoundError`` or ``ValueError`` naming the missing or bad file (see
    the module docstring).
    """
    folder = _resolve(name)
    meta = _read_meta(folder / META_FILE)
    algo = meta["algo"]
    model_path = folder / MODEL_FILE
    _check_zip(model_path, algo)
    model, obs_shape, act_shape = read_actor(model_path, algo)
    if obs_shape != OBS_SHAPE or act_shape != ACTION_SHAPE:
        raise ValueError(
            f"{model_path}: spaces {obs_shape} -> {act_shape} are not Cupboard-v0's "
            f"{OBS_SHAPE} -> {ACTION_SHAPE}"
        )

    mean = var = None
    kwargs: dict[str, float] = {}
    norm = meta.get("normalize")
    if norm:
        mean, var = _read_stats(folder / NORM_FILE)
        kwargs = {"clip_obs": float(norm["clip_obs"]), "epsilon": float(norm["epsilon"])}
    policy = TrainedOperator(model, folder.name, meta, mean, var, **kwargs)
    if meta.get("body"):
        try:
            return embodied(policy, meta["body"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{folder / META_FILE}: bad body record: {exc}") from exc
    if meta.get("limits"):
        try:
            return limited(policy, meta["limits"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{folder / META_FILE}: bad limits record: {exc}") from exc
    return policy


def _resolve(name: str | os.PathLike[str]) -> Path:
    """The model folder for a shipped name or a path."""
    shipped = available()
    if isinstance(name, str) and name in shipped:
        root = operators_root()
        assert root is not None
        return root / name
    path = Path(name)
    if path.is_file() and path.name == MODEL_FILE:
        return path.parent
    if path.is_dir():
        return path
    if path.suffix == ".zip" or path.parent != Path("."):
        raise FileNotFoundError(f"trained operator {str(path)!r} not found")
    raise FileNotFoundError(
        f"unknown trained operator {str(name)!r}; shipped operators: {shipped or 'none'} "
        "(or pass the path of a model folder holding model.zip and model.json)"
    )


def _read_meta(path: Path) -> dict[str, Any]:
    """The model's JSON record, checked for the keys loading needs."""
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: a trained operator needs its JSON record beside {MODEL_FILE}"
        )
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict):
        raise ValueError(f"{path} must hold a JSON object, got {type(meta).__name__}")
    missing = [k for k in _REQUIRED_META if k not in meta]
    if missing:
        raise ValueError(f"{path} lacks the keys {missing} of a trained-operator record")
    if meta["format_version"] != FORMAT_VERSION:
        raise ValueError(
            f"{path}: format_version {meta['format_version']!r} is not the supported "
            f"{FORMAT_VERSION}"
        )
    if meta["algo"] not in _ZIP_SIGNATURE:
        raise ValueError(f"{path}: unknown algo {meta['algo']!r}; valid: {sorted(_ZIP_SIGNATURE)}")
    return meta


def _check_zip(path: Path, algo: str) -> None:
    """Fail early, naming ``path``, on a missing, damaged, foreign or other-algorithm zip."""
    if not path.is_file():
        raise FileNotFoundError(f"model file {path} not found")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            bad = archive.testzip()
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError) as exc:
        raise ValueError(f"{path} is not a valid zip file (damaged?): {exc}") from exc
    if bad is not None:
        raise ValueError(f"{path} is damaged: member {bad!r} fails its CRC check")
    if not {"data", "policy.pth"} <= names:
        raise ValueError(f"{path} is not a stable-baselines3 model (no 'data'/'policy.pth')")
    for other, signature in _ZIP_SIGNATURE.items():
        if signature <= names and other != algo:
            raise ValueError(
                f"{path} holds a {other.upper()} model but its {META_FILE} says algo={algo!r}"
            )


def _read_stats(path: Path) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Observation mean and variance from ``vecnormalize.npz``, checked."""
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: the model was trained on normalised observations and "
            "needs these statistics"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            mean = np.array(data["mean"], dtype=np.float64)
            var = np.array(data["var"], dtype=np.float64)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path} is not a valid statistics file: {exc}") from exc
    if mean.shape != OBS_SHAPE or var.shape != OBS_SHAPE or not (np.isfinite(mean).all()):
        raise ValueError(f"{path}: mean/var must be finite arrays of shape {OBS_SHAPE}")
    if not (np.isfinite(var).all() and (var >= 0).all()):
        raise ValueError(f"{path}: var must be finite and non-negative")
    return mean, var


def write_json_atomic(path: Path, record: dict[str, Any]) -> None:
    """Write ``record`` as JSON atomically (see :mod:`pvf_gym.files`)."""
    files.write_json_atomic(path, record)
