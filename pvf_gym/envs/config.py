"""The env's configuration: every keyword of ``CupboardEnv``, its default, check and line.

:class:`EnvConfig` is a frozen dataclass of named groups (physics and rates, controller
gains, the method and its parameters, the energy tank, rewards, limits, rendering). Each
group field is one of the env's keyword arguments and carries, in its metadata, the line of
the spec docstring's Arguments table that documents it. So a keyword is written once, here:
the env's signature, its ``EzPickle`` kwargs, its validation and its documentation are all
made from these fields (see :func:`arguments_table` and :func:`signature_parameters`).

Two ways to make the same env::

    gym.make("pvf_gym/Cupboard-v0", max_force=30.0, energy_tank=True)
    gym.make("pvf_gym/Cupboard-v0", config=EnvConfig.from_kwargs(max_force=30.0, energy_tank=True))

Keywords given beside ``config`` override its fields, so an id registered with its own
scene (``xml_file``, ``guides``) keeps it when a config is passed too.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, TypeVar

from pvf_gym import assist
from pvf_gym.control import ControllerGains, TankConfig, check_mode
from pvf_gym.conventions import DEFAULT_FRAME_SKIP, DEFAULT_MAX_FORCE
from pvf_gym.guides import GuideSet

RENDER_MODES = ("human", "rgb_array")
"""The env's ``metadata["render_modes"]``: ``render_mode`` is one of them or None."""

_GAINS = ControllerGains()
_TANK = TankConfig()


def _positive(name: str, value: float) -> None:
    if not value > 0:
        raise ValueError(f"{name}={value!r} must be > 0")


def _render_mode(name: str, value: str | None) -> None:
    if value is not None and value not in RENDER_MODES:
        raise ValueError(f"unknown {name} {value!r}; valid: {list(RENDER_MODES)} or None")


def _mode(name: str, value: str) -> None:
    check_mode(value)


def option(
    default: Any, doc: str, kind: type | None = None, check: Callable[[str, Any], None] | None = None
) -> Any:
    """A keyword of the env: its default, its docstring line, its type and its check.

    ``kind`` (float, int or bool) converts the given value, as the env always has
    (``max_force=30`` is 30.0); ``check(name, value)`` raises ValueError naming a bad one.
    """
    return field(default=default, metadata={"doc": doc, "kind": kind, "check": check})


class OptionGroup:
    """What every group does at construction: convert and check each keyword."""

    TITLE: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            kind = f.metadata["kind"]
            # The check sees the value as given (``max_force=-1`` is named as -1), then
            # the value is converted, as the env has always done.
            if f.metadata["check"] is not None:
                f.metadata["check"](f.name, value)
            if kind is not None:
                try:
                    value = kind(value)
                except (TypeError, ValueError) as err:
                    raise ValueError(
                        f"{f.name}={value!r} must be a {kind.__name__}"
                    ) from err
                object.__setattr__(self, f.name, value)


@dataclass(frozen=True)
class PhysicsOptions(OptionGroup):
    """The scene, its guides and tasks, and the rates."""

    TITLE: ClassVar[str] = "Scene, physics and rates"
    xml_file: str | os.PathLike[str] | None = option(
        None, "another MJCF scene meeting `pvf_gym.scene.SCENE_CONTRACT` (checked at load)"
    )
    guides: str | os.PathLike[str] | GuideSet | None = option(
        None, 'the shipped default, `"spline"`, `"learned"`, a file path, or a `GuideSet`'
    )
    task: str | None = option(
        None,
        "a task name (the guides' names, `env.unwrapped.tasks`), or `None` to draw one per reset",
    )
    frame_skip: int = option(
        DEFAULT_FRAME_SKIP, "physics steps per operator step", int, _positive
    )
    reset_noise_scale: float = option(0.01, "joint noise at reset, rad", float)


@dataclass(frozen=True)
class GainOptions(OptionGroup):
    """The controller's gains (:class:`~pvf_gym.control.ControllerGains`) and switches."""

    TITLE: ClassVar[str] = "Controller"
    k: float = option(_GAINS.k, "guide stiffness, N/m (the paper's)", float)
    b: float = option(_GAINS.b, "guide damping, N·s/m (the paper's)", float)
    b_vm_max: float = option(_GAINS.b_vm_max, "B_vm,max of eq. (8), N·s·m", float)
    b_vm_gamma: float = option(_GAINS.b_vm_gamma, "γ of eq. (8), m²", float)
    frozen_phases: bool = option(
        False,
        "keep the carts at their start phases (Section V.A, fixed virtual mechanisms)",
        bool,
    )
    orientation_stiffness: float = option(
        _GAINS.orientation_stiffness, "wrist rotational spring, N·m/rad", float
    )
    orientation_damping: float = option(
        _GAINS.orientation_damping, "wrist rotational damper, N·m·s/rad", float
    )
    posture_stiffness: float = option(
        _GAINS.posture_stiffness, "joint posture spring, N·m/rad", float
    )
    posture_damping: float = option(
        _GAINS.posture_damping, "self-motion damping rate, 1/s", float
    )
    wrist_damping: float = option(
        _GAINS.wrist_damping,
        "isotropic damper on the wrist, N·s/m: the robot's viscosity, so a kicked arm "
        "settles, in every mode",
        float,
    )
    coriolis_compensation: bool = option(
        False,
        "also compensate C q̇ (the whole `qfrc_bias`): not the paper's law, not passive; "
        "for comparison",
        bool,
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        self.gains()  # ControllerGains owns which gains may be zero

    def gains(self) -> ControllerGains:
        """The gains as the controller takes them."""
        names = [f.name for f in dataclasses.fields(ControllerGains)]
        return ControllerGains(**{n: getattr(self, n) for n in names})


@dataclass(frozen=True)
class MethodOptions(OptionGroup):
    """The assistance mode and how "multi" weights the guides."""

    TITLE: ClassVar[str] = "Assistance"
    assistance: str = option(
        "multi",
        'the default mode of each episode (reset option `assistance` overrides it): `"none"` '
        '(gravity compensation), `"single"` (the task\'s guide, p = 1), `"multi"` (all guides, '
        "weighted)",
        None,
        _mode,
    )
    assistance_method: str = option(
        assist.DEFAULT_METHOD,
        'how "multi" weights the guides: '
        + ", ".join(f'`"{name}"`' for name in assist.builtins())
        + " (see `pvf_gym.assist`; `pvf_gym.assist.available()` lists them), or "
        '`"MODULE:FACTORY"`, a Python method (slower: the env then runs its Python loop)',
    )
    assistance_params: dict[str, Any] | None = option(
        None,
        "the method's parameters as a dict, `None` for its defaults "
        "(`pvf_gym.assist.defaults(name)`); for `MODULE:FACTORY` the factory's kwargs",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.assistance_method, str):
            raise ValueError(
                "assistance_method must be a name or 'MODULE:FACTORY', "
                f"got {self.assistance_method!r}"
            )
        if self.assistance_params is not None and not isinstance(self.assistance_params, Mapping):
            raise ValueError(f"assistance_params must be a dict or None, got {self.assistance_params!r}")
        if self.assistance_method in assist.builtins():
            assist.resolve(self.assistance_method, self.assistance_params)


@dataclass(frozen=True)
class TankOptions(OptionGroup):
    """The energy tank (:class:`~pvf_gym.control.TankConfig`)."""

    TITLE: ClassVar[str] = "Energy tank"
    energy_tank: bool = option(
        _TANK.enabled,
        "route the weights' non-passive power through an energy tank (Ferraguti et al. 2013)",
        bool,
    )
    tank_min: float = option(_TANK.minimum, "tank floor, J", float)
    tank_max: float = option(_TANK.maximum, "tank cap, J", float)
    tank_initial: float = option(_TANK.initial, "tank energy at reset, J", float)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.tank()

    def tank(self) -> TankConfig:
        """The tank as the controller takes it (which checks its bounds)."""
        return TankConfig(self.energy_tank, self.tank_min, self.tank_max, self.tank_initial)


@dataclass(frozen=True)
class RewardOptions(OptionGroup):
    """The reward weights (the env's Rewards section)."""

    TITLE: ClassVar[str] = "Rewards"
    progress_weight: float = option(10.0, "reward per metre of path progress", float)
    success_bonus: float = option(10.0, "reward on the step that succeeds", float)
    collision_penalty: float = option(1.0, "penalty per new collision event", float)
    contact_penalty: float = option(0.1, "penalty per step spent in contact", float)
    effort_weight: float = option(0.01, "penalty per unit of ‖action‖²", float)


@dataclass(frozen=True)
class LimitOptions(OptionGroup):
    """The operator's force scale and the success test."""

    TITLE: ClassVar[str] = "Limits"
    max_force: float = option(
        DEFAULT_MAX_FORCE, "operator force at action 1, N", float, _positive
    )
    success_tolerance: float = option(0.03, "placement tolerance, m", float)
    success_speed: float = option(0.05, "wrist speed below which a placement succeeds, m/s", float)


@dataclass(frozen=True)
class RenderOptions(OptionGroup):
    """How frames are rendered."""

    TITLE: ClassVar[str] = "Rendering"
    render_mode: str | None = option(
        None,
        '`None`, `"rgb_array"` (`mujoco.Renderer`; headless with `MUJOCO_GL=egl`) or '
        '`"human"` (`pvf_gym.envs.viewer.HumanViewer`: MuJoCo\'s passive viewer on `camera`, '
        "paced to real time, with an overlay of mode, time, each guide's p, tracking error and "
        "the real-time factor; `NoDisplayError` at construction where no window can open; "
        "`env.unwrapped.viewer` once open)",
        None,
        _render_mode,
    )
    width: int = option(640, "frame width, pixels", int, _positive)
    height: int = option(480, "frame height, pixels", int, _positive)
    camera: str = option('overview', "the scene's camera rendered", str)
    show_guides: bool = option(
        True,
        "draw the guide rails, the carts (sized by p_i) and the goal in rendered frames",
        bool,
    )


@dataclass(frozen=True)
class EnvConfig:
    """Every keyword of :class:`~pvf_gym.envs.cupboard.CupboardEnv`, in named groups.

    Frozen: the env's ``config`` is what it was built with. :meth:`from_kwargs` takes the
    env's flat keywords, :meth:`kwargs` gives them back, :meth:`replace` changes some.
    """

    physics: PhysicsOptions = field(default_factory=PhysicsOptions)
    controller: GainOptions = field(default_factory=GainOptions)
    method: MethodOptions = field(default_factory=MethodOptions)
    tank: TankOptions = field(default_factory=TankOptions)
    rewards: RewardOptions = field(default_factory=RewardOptions)
    limits: LimitOptions = field(default_factory=LimitOptions)
    render: RenderOptions = field(default_factory=RenderOptions)

    @classmethod
    def groups(cls) -> dict[str, type[OptionGroup]]:
        """Group name → its dataclass, in the order of the documentation."""
        return {f.name: f.default_factory for f in dataclasses.fields(cls)}  # type: ignore[misc]

    @classmethod
    def keywords(cls) -> dict[str, str]:
        """Every env keyword → the name of its group."""
        return {
            f.name: group
            for group, kind in cls.groups().items()
            for f in dataclasses.fields(kind)  # type: ignore[arg-type]
        }

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """The config of the env's flat keywords; an unknown one is a TypeError naming it."""
        return cls().replace(**kwargs)

    @classmethod
    def build(cls, config: EnvConfig | None, kwargs: Mapping[str, Any]) -> EnvConfig:
        """The env's config from its ``config`` and keyword arguments (keywords win)."""
        if config is not None and not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig or None, got {type(config).__name__}")
        return (config or cls()).replace(**kwargs)

    def replace(self, **kwargs: Any) -> EnvConfig:
        """A copy with the given flat keywords changed (and checked)."""
        where = self.keywords()
        unknown = sorted(set(kwargs) - set(where))
        if unknown:
            raise TypeError(
                f"CupboardEnv got unknown keyword arguments {unknown}; valid: {', '.join(where)}"
            )
        if not kwargs:
            return self
        changes: dict[str, dict[str, Any]] = {}
        for name, value in kwargs.items():
            changes.setdefault(where[name], {})[name] = value
        return dataclasses.replace(
            self,
            **{g: dataclasses.replace(getattr(self, g), **c) for g, c in changes.items()},
        )

    def kwargs(self) -> dict[str, Any]:
        """The env's flat keywords of this config, every one of them."""
        return {
            name: getattr(getattr(self, group), name) for name, group in self.keywords().items()
        }


T = TypeVar("T")


class ConfigValue(Generic[T]):
    """A read-only attribute of the env that is one keyword of its config (``env.max_force``).

    Assigning it raises: the env was built with its config, and a changed value would not
    reach what was built from it (the controller, the bound kernels, ``EzPickle``).
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name
        self.group = EnvConfig.keywords()[name]

    def __get__(self, env: Any, owner: type | None = None) -> T:
        if env is None:
            return self  # type: ignore[return-value]
        return getattr(getattr(env.config, self.group), self.name)  # type: ignore[no-any-return]

    def __set__(self, env: Any, value: T) -> None:
        raise AttributeError(
            f"{self.name} is read-only: make the env with {self.name}={value!r} "
            f"(its config, env.unwrapped.config.{self.group}.{self.name}, is frozen)"
        )


def _default_text(value: Any) -> str:
    """A default as the Arguments table writes it: strings, None and bools in code."""
    if isinstance(value, str):
        return f'`"{value}"`'
    if value is None or isinstance(value, bool):
        return f"`{value}`"
    return repr(value)


CONFIG_ROW = (
    "| `config` | `None` | an `EnvConfig` (`pvf_gym.envs.EnvConfig`) holding any of the "
    "keywords below; keywords given beside it override its fields |"
)


def arguments_table() -> str:
    """The spec docstring's Arguments section: one table per group, one row per keyword."""
    parts = ["| kwarg | default | meaning |", "|---|---|---|", CONFIG_ROW, ""]
    for kind in EnvConfig.groups().values():
        parts += [f"### {kind.TITLE}", "", "| kwarg | default | meaning |", "|---|---|---|"]
        for f in dataclasses.fields(kind):  # type: ignore[arg-type]
            parts.append(f"| `{f.name}` | {_default_text(f.default)} | {f.metadata['doc']} |")
        parts.append("")
    return "\n".join(parts).rstrip("\n")


SIGNATURE_ORDER = (
    "assistance", "task", "guides", "max_force", "k", "b", "b_vm_max", "b_vm_gamma",
    "frozen_phases", "orientation_stiffness", "orientation_damping", "posture_stiffness",
    "posture_damping", "wrist_damping", "coriolis_compensation", "energy_tank", "tank_min",
    "tank_max", "tank_initial", "frame_skip", "reset_noise_scale", "success_tolerance",
    "success_speed", "progress_weight", "success_bonus", "collision_penalty",
    "contact_penalty", "effort_weight", "render_mode", "width", "height", "camera",
    "xml_file", "show_guides", "assistance_method", "assistance_params",
)  # fmt: skip
"""The env's keywords in the order its signature has always listed them (the docs group
them instead): messages that list the valid keywords, such as ``pvf benchmark``'s, keep
their order. Held equal to the groups' fields at import."""


def signature_parameters() -> list[inspect.Parameter]:
    """Every keyword with its default, then ``config``, as the env's signature shows them."""
    fields = {
        f.name: f
        for kind in EnvConfig.groups().values()
        for f in dataclasses.fields(kind)  # type: ignore[arg-type]
    }
    if set(fields) != set(SIGNATURE_ORDER) or len(fields) != len(SIGNATURE_ORDER):
        raise RuntimeError(
            "SIGNATURE_ORDER must list every EnvConfig keyword once; differs by "
            f"{sorted(set(fields) ^ set(SIGNATURE_ORDER))}"
        )
    keyword = inspect.Parameter.KEYWORD_ONLY
    params = [
        inspect.Parameter(n, keyword, default=fields[n].default, annotation=fields[n].type)
        for n in SIGNATURE_ORDER
    ]
    params.append(inspect.Parameter("config", keyword, default=None, annotation="EnvConfig | None"))
    return params
