"""SB3 ``MlpPolicy`` actors as numpy networks, read from the model zip without torch.

Why: a benchmark worker that loads a trained operator through stable-baselines3 imports
torch, about 300 MB of resident memory per worker for a few small matrix products per
step. The deterministic action of the shipped policies is a plain MLP, so each one is
exported at load to its weight matrices and run in numpy; torch is needed only to train.

What is read, and from where (nothing about the network is assumed):

* the layers from the policy's ``state_dict`` in the zip's ``policy.pth`` (torch's zip
  format: a pickle whose tensors point at raw little-endian storages beside it), unpickled
  here by a restricted unpickler that builds numpy arrays and refuses any other global;
* the activation from the zip's ``data`` record (``policy_kwargs["activation_fn"]``),
  else SB3's default for the policy class: ``nn.Tanh`` for ``ActorCriticPolicy`` (PPO),
  ``nn.ReLU`` for ``SACPolicy`` (stable-baselines3 2.x, ``common/policies.py`` and
  ``sac/policies.py``);
* the action bounds from the record's action space.

The deterministic action is then SB3's: PPO's Gaussian mean ``action_net(pi(x))``; SAC's
squashed mean ``tanh(mu(latent_pi(x)))`` rescaled from [-1, 1] to the action bounds
(``BasePolicy.unscale_action``), on the observation rounded to float32 as SB3 feeds it.
``tests/test_numpy_policy.py`` holds the actions equal to SB3's ``policy.predict`` within
1e-6 on the observations the shipped policies see in episodes.

Each row is computed alone, in float64, by one small compiled loop (``_forward``), so
a row's action is the same bits wherever it sits in a batch and whatever the other rows
are. BLAS matrix products do not give that: measured here (OpenBLAS 0.3.31, one thread),
``x @ W.T`` in float32 gives 18-20 of 32 rows other bits when the row moves within a
32-row block, with or without the input padded to 16 columns. The loop also costs less
than torch's call: a few µs per row for these widths.
"""

from __future__ import annotations

import io
import json
import pickle
import re
import zipfile
from collections import OrderedDict
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float32]

ACTIVATIONS = {"Tanh": 0, "ReLU": 1}
"""The activations an SB3 MlpPolicy is built with here, by torch.nn class name: their codes
in ``_forward``."""

DEFAULT_ACTIVATION = {"ppo": "Tanh", "sac": "ReLU"}
"""SB3's default ``activation_fn`` per algorithm (``ActorCriticPolicy``, ``SACPolicy``)."""

# Per algorithm: the state_dict prefix of the actor's hidden layers and of its output layer.
_LAYOUT = {
    "ppo": ("mlp_extractor.policy_net.", "action_net."),
    "sac": ("actor.latent_pi.", "actor.mu."),
}
_STORAGE_DTYPES = {
    "FloatStorage": np.float32, "DoubleStorage": np.float64, "HalfStorage": np.float16,
    "BFloat16Storage": None, "LongStorage": np.int64, "IntStorage": np.int32,
    "ByteStorage": np.uint8, "BoolStorage": np.bool_,
}  # fmt: skip


class NumpyActor(NamedTuple):
    """A deterministic MLP actor: ``layers`` of (W (out, in), b (out,)), float32 as trained.

    The activation follows every layer but the last; ``squash`` applies tanh to the last
    layer's output and maps [-1, 1] onto [``low``, ``high``] (SAC); otherwise the output is
    the action (PPO's mean). ``packed`` holds every layer as float64 Wᵀ then b, one flat
    array, the form ``_forward`` reads.
    """

    layers: tuple[tuple[FloatArray, FloatArray], ...]
    activation: str
    squash: bool
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    packed: NDArray[np.float64]

    def __call__(self, obs: NDArray[Any]) -> FloatArray:
        """The actions of (n, obs_dim) observations, (n, act_dim) float32."""
        x = np.ascontiguousarray(np.asarray(obs, dtype=np.float32), dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.sizes[0]:
            raise ValueError(f"observations must have shape (n, {self.sizes[0]}), got {x.shape}")
        out = np.empty((len(x), self.sizes[-1]))
        _forward(
            x, np.array(self.sizes, np.int64), self.packed, ACTIVATIONS[self.activation],
            self.squash, self.low, self.high, out,
        )  # fmt: skip
        return out.astype(np.float32)

    @property
    def sizes(self) -> tuple[int, ...]:
        """Input width, then every layer's output width."""
        return (self.layers[0][0].shape[1], *(w.shape[0] for w, _ in self.layers))


def _pack(layers: tuple[tuple[FloatArray, FloatArray], ...]) -> NDArray[np.float64]:
    """Every layer's Wᵀ (in, out) then b (out,), as one flat float64 array."""
    parts = [p for w, b in layers for p in (w.T.astype(np.float64).ravel(), b.astype(np.float64))]
    return np.ascontiguousarray(np.concatenate(parts))


@njit(cache=True, nogil=True)
def _forward(
    x: NDArray[np.float64],
    sizes: NDArray[np.int64],
    packed: NDArray[np.float64],
    activation: int,
    squash: bool,
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled; checked against SB3 in the tests
    """The MLP on each row of ``x`` alone: the same operations in the same order for every
    row, so a row's result does not depend on the batch."""
    widest = 0
    for s in sizes:
        widest = max(widest, s)
    h = np.empty(widest)
    nxt = np.empty(widest)
    n_layers = sizes.shape[0] - 1
    for r in range(x.shape[0]):
        width = sizes[0]
        for j in range(width):
            h[j] = x[r, j]
        at = 0
        for layer in range(n_layers):
            n_in, n_out = sizes[layer], sizes[layer + 1]
            acc = nxt[:n_out]
            acc[:] = 0.0
            for j in range(n_in):
                # acc += x_j times row j of Wᵀ: one slice per row lets the loop vectorise
                # across outputs (each output's sum keeps its order, so its bits).
                xj = h[j]
                w = packed[at + j * n_out : at + (j + 1) * n_out]
                for o in range(n_out):
                    acc[o] += w[o] * xj
            bias = at + n_in * n_out
            for o in range(n_out):
                v = acc[o] + packed[bias + o]
                if layer < n_layers - 1:
                    v = np.tanh(v) if activation == 0 else max(v, 0.0)
                h[o] = v
            at = bias + n_out
        for o in range(sizes[n_layers]):
            v = h[o]
            if squash:
                v = low[o] + 0.5 * (np.tanh(v) + 1.0) * (high[o] - low[o])
            out[r, o] = v


def algo_of(state: Mapping[str, Any]) -> str:
    """Which algorithm's policy a state dict is, by its output layer's key (SAC's ``actor.mu``,
    PPO's ``action_net``)."""
    for algo, (_, head) in _LAYOUT.items():
        if f"{head}weight" in state:
            return algo
    raise ValueError(
        f"the state dict has no output layer of a known policy ({', '.join(h for _, h in _LAYOUT.values())})"
    )


def actor_from_state(
    state: Mapping[str, NDArray[Any]],
    algo: str,
    activation: str,
    low: NDArray[Any],
    high: NDArray[Any],
) -> NumpyActor:
    """The actor of an SB3 PPO/SAC ``MlpPolicy`` state dict (numpy arrays by key).

    The hidden layers are the Linear layers under the algorithm's prefix, in index order
    (SB3's ``nn.Sequential`` puts an activation between them); their number and widths
    are whatever the state dict holds. A state dict of another algorithm, a feature
    extractor with weights of its own, an unknown activation or a gap in the layer chain is
    a ValueError.
    """
    if algo not in _LAYOUT:
        raise ValueError(f"unknown algo {algo!r}; valid: {sorted(_LAYOUT)}")
    if algo_of(state) != algo:
        raise ValueError(f"the weights are a {algo_of(state).upper()} policy's, not {algo.upper()}'s")
    if activation not in ACTIVATIONS:
        raise ValueError(
            f"activation {activation!r} is not supported; valid: {sorted(ACTIVATIONS)}"
        )
    if any(k.startswith(("features_extractor.", "pi_features_extractor.")) for k in state):
        raise ValueError("a policy whose feature extractor has weights is not an MlpPolicy")
    hidden, head = _LAYOUT[algo]
    index = sorted({int(m.group(1)) for k in state if (m := re.match(re.escape(hidden) + r"(\d+)\.weight$", k))})
    keys = [f"{hidden}{i}." for i in index] + [head]
    layers = []
    for key in keys:
        if f"{key}weight" not in state or f"{key}bias" not in state:
            raise ValueError(f"the policy's state dict has no {key}weight/{key}bias")
        w = np.ascontiguousarray(state[f"{key}weight"], dtype=np.float32)
        b = np.ascontiguousarray(state[f"{key}bias"], dtype=np.float32)
        if layers and w.shape[1] != layers[-1][0].shape[0]:
            raise ValueError(f"{key}weight {w.shape} does not follow the previous layer")
        layers.append((w, b))
    frozen = tuple(layers)
    return NumpyActor(
        frozen, activation, algo == "sac", np.asarray(low, np.float64),
        np.asarray(high, np.float64), _pack(frozen),
    )  # fmt: skip


def actor_from_model(model: Any) -> NumpyActor:
    """The actor of a live SB3 PPO/SAC model, its weights as they are now (a copy).

    torch is already imported wherever such a model exists (training, its evaluation).
    """
    state = {k: v.detach().cpu().numpy() for k, v in model.policy.state_dict().items()}
    algo = algo_of(state)
    activation = getattr(model.policy, "activation_fn", None)
    name = activation.__name__ if activation is not None else DEFAULT_ACTIVATION[algo]
    space = model.action_space
    return actor_from_state(state, algo, name, space.low, space.high)


def read_actor(path: Path, algo: str) -> tuple[NumpyActor, tuple[int, ...], tuple[int, ...]]:
    """The actor of an SB3 model zip, and its observation and action shapes; no torch.

    Raises ValueError naming ``path`` when the zip's record or weights cannot be read.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            record = json.loads(archive.read("data"))
            state = _read_state_dict(archive.read("policy.pth"))
        obs_shape = tuple(record["observation_space"]["_shape"])
        space = record["action_space"]
        act_shape = tuple(space["_shape"])
        low, high = _space_vector(space["low"]), _space_vector(space["high"])
        kwargs = record.get("policy_kwargs") or {}
        if kwargs.get("use_sde") or kwargs.get("squash_output"):
            raise ValueError("gSDE policies (use_sde / squash_output) are not supported")
        activation = _activation_name(kwargs.get("activation_fn"), algo)
        actor = actor_from_state(state, algo, activation, low, high)
    except (KeyError, TypeError, ValueError, pickle.UnpicklingError, zipfile.BadZipFile,
            json.JSONDecodeError, EOFError) as exc:  # fmt: skip
        raise ValueError(
            f"{path}: cannot be read as a stable-baselines3 {algo.upper()} MlpPolicy "
            f"({type(exc).__name__}: {exc})"
        ) from exc
    if actor.sizes[0] != int(np.prod(obs_shape)) or actor.sizes[-1] != int(np.prod(act_shape)):
        raise ValueError(
            f"{path}: the actor maps {actor.sizes[0]} to {actor.sizes[-1]} values, not "
            f"{obs_shape} to {act_shape}"
        )
    return actor, obs_shape, act_shape


def _space_vector(text: Any) -> NDArray[np.float32]:
    """A Box bound as SB3's record writes it (numpy's ``str`` of the array)."""
    return np.array(str(text).strip("[] \n").split(), dtype=np.float32)


def _activation_name(value: Any, algo: str) -> str:
    """The torch.nn class name of a recorded ``activation_fn``, or SB3's default.

    SB3's record keeps a class it cannot write as JSON as its ``repr``
    (``"<class 'torch.nn.modules.activation.ReLU'>"``) beside the pickled dict, so the name
    is read from that text and nothing is unpickled (which would import torch).
    """
    if value is None:
        return DEFAULT_ACTIVATION[algo]
    found = re.fullmatch(r"<class '(?:[\w]+\.)*(\w+)'>", str(value))
    if found is None or found.group(1) not in ACTIVATIONS:
        raise ValueError(f"activation_fn {value!r} is not supported; valid: {sorted(ACTIVATIONS)}")
    return found.group(1)


class _StateUnpickler(pickle.Unpickler):
    """Unpickle a torch ``state_dict`` into numpy arrays; any other global is refused."""

    def __init__(self, data: bytes, storages: Mapping[str, bytes]) -> None:
        super().__init__(io.BytesIO(data))
        self._storages = storages

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) == ("collections", "OrderedDict"):
            return OrderedDict
        if (module, name) in (("torch._utils", "_rebuild_tensor_v2"), ("torch._utils", "_rebuild_tensor")):
            return _rebuild_tensor
        if module == "torch" and name in _STORAGE_DTYPES and _STORAGE_DTYPES[name] is not None:
            return np.dtype(_STORAGE_DTYPES[name])
        raise pickle.UnpicklingError(f"global {module}.{name} is not part of a weights file")

    def persistent_load(self, pid: Any) -> Any:
        kind, dtype, key, _location, numel = pid
        if kind != "storage" or not isinstance(dtype, np.dtype):
            raise pickle.UnpicklingError(f"unsupported storage {pid!r}")
        raw = self._storages[str(key)]
        return np.frombuffer(raw, dtype=dtype.newbyteorder("<"), count=int(numel))


def _rebuild_tensor(
    storage: NDArray[Any], offset: int, size: tuple[int, ...], stride: tuple[int, ...], *_: Any
) -> NDArray[Any]:
    """torch's ``_rebuild_tensor_v2`` over a numpy storage: a strided copy."""
    item = storage.itemsize
    view = np.lib.stride_tricks.as_strided(
        storage[offset:], shape=tuple(size), strides=tuple(s * item for s in stride)
    )
    return np.array(view)


def _read_state_dict(blob: bytes) -> dict[str, NDArray[Any]]:
    """The state dict of a ``torch.save`` zip (``<folder>/data.pkl`` and ``<folder>/data/<key>``)."""
    with zipfile.ZipFile(io.BytesIO(blob)) as archive:
        names = archive.namelist()
        pkl = next((n for n in names if n.endswith("/data.pkl")), None)
        if pkl is None:
            raise ValueError("policy.pth is not a torch zip file (no data.pkl)")
        folder = pkl[: -len("data.pkl")]
        order = archive.read(folder + "byteorder").decode().strip() if folder + "byteorder" in names else "little"
        if order != "little":
            raise ValueError(f"policy.pth is {order}-endian; only little-endian is read")
        storages = {
            n[len(folder) + len("data/"):]: archive.read(n)
            for n in names if n.startswith(folder + "data/")
        }  # fmt: skip
        state = _StateUnpickler(archive.read(pkl), storages).load()
    if not isinstance(state, Mapping):
        raise ValueError("policy.pth does not hold a state dict")
    return {str(k): v for k, v in state.items()}
