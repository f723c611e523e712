"""``pvf_gym/Cupboard-v0``: the operator's side of parallel guiding virtual fixtures."""

from __future__ import annotations

import copy
import inspect
import math
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded
from gymnasium.utils import EzPickle
from numpy.typing import NDArray

from pvf_gym.control import ParallelGuideController, check_mode
from pvf_gym.control.interface import GuideEval, RobotState
from pvf_gym.conventions import OBS_SIZE
from pvf_gym.envs import markers
from pvf_gym.envs.config import (
    RENDER_MODES,
    ConfigValue,
    EnvConfig,
    arguments_table,
    signature_parameters,
)
from pvf_gym.envs.core import R_TOTAL, BatchItem, RewardWeights, StepCore
from pvf_gym.envs.observe import O_TRACKING, ObserveInputs
from pvf_gym.envs.physics import LoopArrays, MujocoHandles, PhysicsLoop, simulate_python
from pvf_gym.envs.reference import ReferencePath
from pvf_gym.envs.reset_options import check_qvel, reach_hint, unreachable_message
from pvf_gym.envs.snapshot import copy_state
from pvf_gym.envs.tasks import Task, arm_reach, check_guides_belong, check_workspace, resolve_tasks
from pvf_gym.envs.viewer import HumanViewer, camera_id, check_display
from pvf_gym.guides import GuideSet, load_guides
from pvf_gym.guides.compiled import compile_guides
from pvf_gym.paths import asset_path
from pvf_gym.scene import CupboardScene
from pvf_gym.scene.limits import joint_speed_limits, speed_units
from pvf_gym.scene.mujoco_log import counter_text
from pvf_gym.scene.native import mujoco_functions

FloatArray = NDArray[np.float64]

DEFAULT_GUIDES = {"spline": "spline_guides.json", "learned": "cupboard_guides.npz"}
# Finite bounds well beyond anything the arm can do (reach ~1.3 m, wrist speeds < 3 m/s,
# guide forces of 700 N/m over metres); observations are clipped to them.
OBS_BOUNDS = np.array([2.0] * 3 + [10.0] * 3 + [2.0] * 3 + [4.0] * 3 + [50.0] * 3)
_RAIL_SAMPLES = 201
_NO_DENSE_M = np.zeros((0, 0))
"""The env's ``RobotState.M``: the tick needs only M⁻¹ Jᵀ and M q̇, which MuJoCo gives."""
RESET_OPTIONS = ("assistance", "task", "wrist_position", "qvel")


class CupboardEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]], EzPickle):
    """
    ## Description

    A 7-DoF KUKA LBR iiwa 14 arm stands in front of a cupboard with an **upper** and a
    **lower** shelf, holding an object. The agent is the **human operator**: it pushes at
    the robot's wrist to carry the object onto one shelf. Each guide is a task, named as the
    guide is: any number of guides with any names, on this scene or on a user's own
    (`xml_file=`, any arm meeting `pvf_gym.scene.SCENE_CONTRACT`); a task's goal and
    placement point come from the scene's `goal_<task>`/`place_<task>` sites, or else from
    the guide's end point (see `pvf_gym.envs.tasks`). Guides the arm cannot reach are
    refused at construction. Inside the env, the controller of
    Raiola et al., *Parallel Guiding Virtual Fixtures: Control and Stability* (ISIC 2015),
    couples the wrist by spring-dampers to one virtual cart per guide, weights each cart's
    force by the probability that the operator follows that guide (eq. 21-22), and
    compensates gravity, g(q) only (MuJoCo's gravcomp, applied by the actuators). The three
    assistance modes are those of the paper's Fig. 4. The controller is passive: with no
    operator force the storage `info["energy"]` never rises with fixed mechanisms, and with
    `energy_tank=True` neither does `info["energy"] + info["tank_energy"]`.

    ## Action Space

    `Box(-1, 1, (3,), float32)`: the operator's force at the `wrist` site, in the world
    frame, in units of `max_force` newtons. It is applied through `qfrc_applied` as J_pᵀ F
    (what `mj_applyFT` computes) and held for the whole env step. Finite actions outside [-1, 1] are
    clipped; wrong shapes and NaN or inf raise `ValueError`.

    ## A person as the operator

    The scene has a mocap body `hand` (`pvf_gym.scene.cupboard.HAND_BODY`: visible in the
    viewer, massless, colliding with nothing), put on the wrist at every reset. A person
    moves it in the `render_mode="human"` viewer (double-click, then Ctrl+right-drag in the
    vertical plane facing the camera, Shift+Ctrl+right-drag in the horizontal plane), or
    with the keys through `pvf_gym.envs.hand.KeyboardOperator`. Their force on the robot is
    a human-arm coupling between hand and wrist,
    F = K_h (x_hand − x_wrist) − D_h ẋ_wrist with K_h = 400 N/m, D_h = 25 N·s/m, its norm
    clipped at `max_force`; `pvf_gym.envs.hand.HandOperator` computes it, and it **is**
    the action, so `info["operator_force"]`, the effort reward and every benchmark measure
    count it. The viewer's own mouse spring never acts on the arm: the viewer zeroes
    `xfrc_applied` after each sync, and the hand stays its selection (a drag begun on a
    link drags the hand). See `pvf_gym.envs.viewer` for the viewer's facts this relies on.

    ## Observation Space

    `Box(-bounds, bounds, (15,), float32)`, all in the world frame, clipped to bounds far
    beyond the arm's reach and speed (2 m, 10 m/s, 2 m, 4 m and 50):

    | index | observation | unit |
    |---|---|---|
    | 0-2 | wrist position x_r | m |
    | 3-5 | wrist linear velocity ẋ_r | m/s |
    | 6-8 | goal position of the intended task (the person knows where they go) | m |
    | 9-11 | goal − wrist | m |
    | 12-14 | assistance force felt at the wrist, F_res of eq. (10), / `max_force` | 1 |

    ## Rewards

    For training operators; every term is reported in `info`:

    * `reward_progress`: `progress_weight` × decrease of the path length still to go
      (arc length along the task's reference path from the wrist's closest point, plus
      the distance to it), in metres;
    * `reward_success`: `success_bonus` on the step that succeeds;
    * `reward_collision`: −`collision_penalty` per new collision event, and
      −`contact_penalty` per step spent in contact;
    * `reward_effort`: −`effort_weight` × ‖action‖².

    ## Starting State

    The arm starts at the `home` keyframe with uniform noise of ±`reset_noise_scale` rad
    on each joint and zero velocity. The orientation and posture held during the episode
    are those of the start. Each cart starts at the point of its rail nearest the wrist.
    With `task=None` the intended task is drawn at each reset. `reset(options=...)` takes
    `assistance` (the episode's mode, `"none"`, `"single"` or `"multi"`; the kwarg is the
    default, and `env.unwrapped.assistance` reads the current one from the controller),
    `task`, `wrist_position` (start there by IK, orientation held; a point the IK cannot
    reach with that orientation is refused with the reachable range) and `qvel` (nv,),
    within the arm's joint speed limits (the scene file's numeric `joint_speed_limits`; the
    iiwa 14's data sheet: 85-135 deg/s).

    ## Episode End

    * `terminated`: success — the object is within `success_tolerance` m of its
      placement point on the intended shelf and the wrist moves slower than
      `success_speed` m/s (the robot then "releases" it, as in the paper); or a physics
      error (see `info["physics_error"]`).
    * `truncated`: after `max_episode_steps` = 500 steps (10 s) when made with
      `gym.make`.

    ## Rates

    Physics and controller at 500 Hz (`timestep` 0.002 s): the controller ticks between
    `mj_step1` and `mj_step2` at every physics step. The operator acts at 50 Hz
    (`frame_skip` = 10 physics steps per env step).

    ## Info

    Every step (and after `reset`): `ee_position` (3,), `goal_position` (3,), `task`
    (str), `assistance` (str: the episode's mode, as the experimenter tells a user the
    condition of a trial), `tracking_error` (m, distance from the wrist to the intended task's reference
    path, identical in all modes), `collision` (bool: any cupboard contact during this
    step), `n_collisions` (int: collision events — transitions into contact, checked at
    500 Hz — since reset), `guide_probabilities` (N,) (the assistance method's intent
    estimate q, summing to 1: p of eq. 21-22 for `"paper"`) and `guide_phases` (N,) (in
    "none" mode the values the multi controller would compute, unapplied), `guide_weights`
    (N,) (the weights applied to each guide's spring-damper in eq. 10, each >= 0, any sum:
    the method's in "multi" after the energy tank's share, the one-hot of the task's guide
    in "single", zeros in "none"), `operator_force` (3,)
    and `assistance_force` (3,) in N, `success` (bool), `lyapunov` (V of eq. 12 with MuJoCo's M,
    by `mj_mulM`, and the applied weights), `energy` (the storage H = V + the orientation and
    posture springs' potentials, J), `tank_energy` (T of the energy tank, J; 0 when the tank
    is off), `physics_error` (bool), `physics_warning` (str: the text of MuJoCo's warnings
    during this step, e.g. "Nan, Inf or huge value in QACC at DOF 0. The simulation is
    unstable. Time = 0.0120.", else ""; MuJoCo neither prints it nor writes
    `MUJOCO_LOG.TXT`), plus `object_position`, `distance_to_goal`,
    `torque_saturated` and the four reward terms. `info` is a `dict` whose values are
    computed from the step's state when first read (`pvf_gym.envs.lazy_info.LazyInfo`), so
    a key nobody reads costs nothing; `pickle` and `copy` of it give a plain `dict`.

    ## Arguments

    {arguments}

    ## Copies

    `copy.deepcopy(env)` (also of the `gym.make` wrapper stack) carries the whole
    simulation: MuJoCo's state, the controller's (phases, weights, tank), the episode's
    counters and the random generator, so original and copy continue identically (for
    planning and search). `pickle` does not: as Gymnasium's MuJoCo envs (`EzPickle`), it
    rebuilds a fresh env from the kwargs, which needs `reset` before `step`. `step` before the
    first `reset` raises `gymnasium.error.ResetNeeded`. `env.unwrapped.model` and
    `env.unwrapped.data` are the `MjModel` and `MjData`, as in every Gymnasium MuJoCo env.

    ## Vector Envs

    `gym.make_vec("pvf_gym/Cupboard-v0", num_envs=N)` builds the native vector env
    (`pvf_gym.envs.vector.CupboardVectorEnv`): the copies step in one compiled call through
    the same step core as this env (`pvf_gym.envs.core`), so each copy is bit for bit this
    env. Reset options may be given per copy (`assistance` and `task` as lists,
    `wrist_position` and `qvel` as rows), `reset_mask` resets some copies, and
    `render_mode="rgb_array"` renders one frame per copy. `vectorization_mode="sync"` or
    `"async"` gives Gymnasium's own vector envs of this env.

    ## Version History

    * v0: initial release. Since then, and still v0 (no release was published): the
      controller compensates g(q) only and is passive (rotational spring, self-motion and
      wrist dampers, optional energy tank); `info` gained `energy`, `tank_energy`,
      `guide_weights` and `assistance`; the mode became a reset option (`assistance`); assistance methods as
      plug-ins (`assistance_method`, `assistance_params`, default `"paper"`); the default
      guides are learned from demonstrations by people of the person model (one world, as
      in the paper), no longer from a scripted teacher.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(self, *, config: EnvConfig | None = None, **kwargs: Any) -> None:
        # Every keyword, its default and its check belong to EnvConfig (the Arguments table).
        cfg = EnvConfig.build(config, kwargs)
        # Pickling rebuilds the env from its keywords (Gymnasium's EzPickle convention).
        EzPickle.__init__(self, **cfg.kwargs())
        self._config = cfg
        self.render_mode = cfg.render.render_mode
        self.scene = CupboardScene(cfg.physics.xml_file)
        if self.render_mode == "human":
            # Fail here, as a Python error, rather than at the first render (see viewer.py).
            camera_id(self.scene.model, cfg.render.camera)
            check_display()
        self._load_guides(cfg.physics.guides)
        task = cfg.physics.task
        if task is not None and task not in self._tasks:
            raise ValueError(f"unknown task {task!r}; valid tasks: {self.tasks} or None")
        self.dt = self.scene.dt * self.frame_skip
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.controller = self._build_controller(cfg)
        self._references = {
            t.name: ReferencePath(self._rails[t.guide]) for t in self._tasks.values()
        }
        self._bind_buffers()
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        bounds = OBS_BOUNDS.astype(np.float32)
        self.observation_space = spaces.Box(-bounds, bounds, dtype=np.float32)
        self._renderer: mujoco.Renderer | None = None
        self._viewer: HumanViewer | None = None
        self._current_task = self.tasks[0]
        r = cfg.rewards
        weights = RewardWeights(
            r.progress_weight, r.success_bonus, r.collision_penalty, r.contact_penalty,
            r.effort_weight, cfg.limits.max_force,
        )  # fmt: skip
        # The step itself (rewards, success, counters, physics errors, info) is the core's.
        self.core = StepCore([self], self.tasks, len(self.guides), weights)
        self._obs_row = self.core.obs[0]
        self._action_row = self.core.actions[0]
        self._reward_row = self.core.rewards[0]
        # The episode counters exist only from reset on; step refuses to run before it.
        self._needs_reset = True

    def _load_guides(self, guides: str | os.PathLike[str] | GuideSet | None) -> None:
        """The guides, their rails and the tasks they define, checked against the arm."""
        self.guides = _resolve_guides(guides)
        self._rails = _sample_rails(self.guides, np.linspace(0.0, 1.0, _RAIL_SAMPLES))
        self._drawn_rails = [markers.simplify_polyline(r) for r in self._rails]
        source = guides if isinstance(guides, (str, os.PathLike)) else type(self.guides).__name__
        check_workspace(self.scene, self.guides.names, self._rails, str(source or "default"))
        check_guides_belong(self.scene, self.guides.names, self._rails, str(source or "default"))
        self._tasks: dict[str, Task] = resolve_tasks(self.scene, self.guides.names, self._rails)
        self._speed_limits = joint_speed_limits(self.scene)
        self.scene.reset()
        self._reach_hint = reach_hint(
            *arm_reach(self.scene), self._rails,
            [("the start", self.scene.wrist_position)]
            + [(f"the goal of {t!r}", task.goal) for t, task in self._tasks.items()],
        )  # fmt: skip

    def _build_controller(self, cfg: EnvConfig) -> ParallelGuideController:
        """The paper's controller over this env's guides, with the config's gains and method."""
        m = cfg.method
        return ParallelGuideController(
            len(self.guides),
            self.scene.torque_limits,
            self.scene.dt,
            cfg.controller.gains(),
            # The kwarg is only the default of reset's "assistance" option: the episode's
            # mode itself lives once, in the controller's state (see ``assistance``).
            mode=m.assistance,
            frozen_phases=cfg.controller.frozen_phases,
            coriolis_compensation=cfg.controller.coriolis_compensation,
            tank=cfg.tank.tank(),
            method=m.assistance_method,
            method_params=m.assistance_params,
            guide_lengths=np.array([np.linalg.norm(np.diff(r, axis=0), axis=1).sum()
                                    for r in self._rails]),
            guide_ends=np.array([r[-1] for r in self._rails]),
            operator_ticks=cfg.physics.frame_skip,
        )  # fmt: skip

    def _bind_buffers(self) -> None:
        """Everything the compiled loop and the observation kernel read or write, bound once.

        Views into mjData and the controller's buffers stay valid for the env's lifetime.
        """
        n, nv = len(self.guides), self.scene.model.nv
        # J = [J_p; J_r] in one (6, nv) array, so one mj_solveM gives M⁻¹ Jᵀ for all six rows.
        self._jac = np.zeros((6, nv))
        self._jacp, self._jacr = self._jac[:3], self._jac[3:]
        self._minv_jt = np.zeros((6, nv))
        self._m_qd = np.zeros(nv)
        self._means = np.zeros((n, 3))
        self._jac_vm = np.zeros((n, 3))
        self._cov = np.zeros((n, 3, 3))
        self._force = np.zeros(3)
        self._obs32 = np.zeros(OBS_SIZE, dtype=np.float32)
        self._measures = np.zeros(4)
        self._goal = np.zeros(3)
        self._place = np.zeros(3)
        # The compiled loop needs guides and an assistance method with compiled forms.
        self._compiled_guides = compile_guides(self.guides) if self.controller.compiled else None
        if not np.array_equal(self.scene.dof_ids, np.arange(nv)):
            raise ValueError(f"{self.scene.xml_path}: the arm's dofs must be the model's only dofs")
        self._contact_state = np.zeros(1, dtype=np.int64)
        data = self.scene.data
        site = self.scene.wrist_site_id
        self._robot = RobotState(
            data.site_xpos[site], data.site_xmat[site].reshape(3, 3), self._jacp, self._jacr,
            _NO_DENSE_M, self.scene.gravity, self.scene.bias, data.qpos, data.qvel,
            self.controller.torque_limits, self._minv_jt, self._m_qd, self._force,
        )  # fmt: skip
        self._guide_eval = GuideEval(self._means, self._jac_vm, self._cov)
        self._loop_args = self._compiled_loop_args()
        self._observe_args = {t: self._bind_observe_args(t) for t in self.tasks}

    @property
    def config(self) -> EnvConfig:
        """The configuration this env was built with (frozen; read-only here too)."""
        return self._config

    # The keywords the env has always shown as attributes: read-only views of its config.
    task: ConfigValue[str | None] = ConfigValue()
    max_force: ConfigValue[float] = ConfigValue()
    frame_skip: ConfigValue[int] = ConfigValue()
    reset_noise_scale: ConfigValue[float] = ConfigValue()
    success_tolerance: ConfigValue[float] = ConfigValue()
    success_speed: ConfigValue[float] = ConfigValue()
    width: ConfigValue[int] = ConfigValue()
    height: ConfigValue[int] = ConfigValue()
    camera: ConfigValue[str] = ConfigValue()
    show_guides: ConfigValue[bool] = ConfigValue()

    def __deepcopy__(self, memo: dict[int, Any]) -> CupboardEnv:
        """A new env of the same kwargs that continues exactly as this one (see Copies).

        The default deep copy would go through EzPickle (a fresh, un-reset env) or, without
        it, copy the compiled loop's addresses of this env's ``mjData``.
        """
        clone = type(self)(**copy.deepcopy(self._ezpickle_kwargs, memo))
        memo[id(self)] = clone
        clone.spec = copy.deepcopy(self.spec, memo)
        copy_state(self, clone, memo)
        return clone

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickle as ``EzPickle`` does (a fresh env from the kwargs), then own its step core.

        ``EzPickle`` builds a new env and takes over its attributes, so the step core would
        still step that other object.
        """
        EzPickle.__setstate__(self, state)
        self.core.copies[0] = self

    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model (``self.scene.model``), named as in Gymnasium's MuJoCo envs."""
        return self.scene.model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo simulation state (``self.scene.data``), as in Gymnasium's MuJoCo envs."""
        return self.scene.data

    # ------------------------------------------------------------------ episode
    @property
    def assistance(self) -> str:
        """The episode's assistance mode, read from the controller's state (its one holder).

        Set it per episode with ``reset(options={"assistance": ...})``; the ``assistance``
        kwarg is the default for resets without that option.
        """
        return self.controller.mode

    @assistance.setter
    def assistance(self, value: str) -> None:
        raise AttributeError(
            "CupboardEnv.assistance is read-only: set the episode's mode with "
            f"env.reset(options={{'assistance': {value!r}}})"
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode.

        ``options`` may hold ``assistance`` (the episode's mode; the kwarg is the default),
        ``task`` (overrides the kwarg for this episode), ``wrist_position`` (3,) (the arm
        starts there by IK, with the start orientation held) and ``qvel`` (nv,) initial joint
        velocities: the settling and stability trials start from such states.
        """
        super().reset(seed=seed)
        self._needs_reset = True  # until this reset has succeeded
        opts = options or {}
        unknown = set(opts) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(
                f"unknown reset options {sorted(unknown)}; valid: {', '.join(RESET_OPTIONS)}"
            )
        mode = check_mode(opts.get("assistance", self._config.method.assistance))
        task = opts.get("task", self.task)
        if task is None:
            task = self.tasks[int(self.np_random.integers(len(self.tasks)))]
        elif task not in self._tasks:
            raise ValueError(f"unknown task {task!r}; valid tasks: {self.tasks} or None")
        self._current_task = task
        self._goal[:] = self._tasks[task].goal
        self._place[:] = self._tasks[task].place
        self.controller.set_mode(mode, self._tasks[task].guide)

        scale = self._config.physics.reset_noise_scale
        noise = self.np_random.uniform(-scale, scale, self.scene.nq)
        qpos = self.scene.home_qpos + noise
        self.scene.reset(qpos=qpos)
        hold = self.scene.wrist_rotation.copy()
        if "wrist_position" in opts:
            target = _vector_option(opts, "wrist_position", 3)
            qpos, converged = self.scene.solve_ik(target, hold, q_init=qpos)
            if not converged:
                self.scene.reset(qpos=qpos)
                reached = self.scene.wrist_position
                raise ValueError(unreachable_message(target, reached, self._reach_hint))
        qvel = None
        if "qvel" in opts:
            qvel = check_qvel(
                _vector_option(opts, "qvel", self.scene.nv), self._speed_limits,
                self.scene.joint_names, speed_units(self.scene),
            )  # fmt: skip
        self.scene.reset(qpos=qpos, qvel=qvel)
        x0 = self.scene.wrist_position
        self.controller.reset(self.scene.home_qpos, hold, self._nearest_phases(x0))
        self._force[:] = 0.0
        self._contact_state[0] = int(self.scene.in_collision())
        self._tick()
        self.core.begin(0)
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return self._obs_row.copy(), self.core.info(0)

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Hold the operator's force for ``frame_skip`` physics steps, controller at each.

        The step's arithmetic (clipping, rewards, success, physics errors, info) is the step
        core's (:mod:`pvf_gym.envs.core`), shared with the native vector env.
        """
        if self._needs_reset:
            raise ResetNeeded("CupboardEnv: call reset() before step()")
        act = np.asarray(action, dtype=np.float64)
        if act.shape != (3,):
            raise ValueError(f"action must have shape (3,), got {act.shape}")
        # Plain floats: three scalars are checked faster than by numpy calls.
        a = act.tolist()
        if not (math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])):
            raise ValueError(f"action must be finite, got {a}")
        self._action_row[:] = act
        core = self.core
        core.step(self.frame_skip)
        info = core.info(0)
        if self.render_mode == "human":
            self.render()
        terminated = info["success"] or info["physics_error"]
        return self._obs_row.copy(), self._reward_row[R_TOTAL].item(), terminated, False, info

    # ------------------------------------------------------------------ the step core's copy
    @property
    def compiled(self) -> bool:
        """Whether the physics loop runs compiled: the guides have a compiled form."""
        return self._compiled_guides is not None

    def kernel_arguments(self, task: str) -> BatchItem:
        """The bound arguments of the step core's kernels for episodes of ``task``.

        Views into this env's ``mjData`` and controller buffers, valid for the env's life;
        the step core (:mod:`pvf_gym.envs.core`) of this env or of a vector env over it
        steps the env through them.
        """
        return BatchItem(self._loop_args, self._observe_args[task], self.controller.outputs)

    def episode_start(self) -> tuple[str, FloatArray, bool, int, str]:
        """The episode the last reset began: task, goal, contact at the start, warning count,
        assistance mode."""
        return (
            self._current_task, self._goal.copy(), bool(self._contact_state[0]),
            self.scene.warning_count(), self.assistance,
        )  # fmt: skip

    def simulate_in_python(self, force: FloatArray) -> tuple[int, bool, int]:
        """``frame_skip`` physics steps under ``force`` (N) through the Python bindings.

        The loop of :func:`~pvf_gym.envs.physics.simulate_python`, for guide sets without a
        compiled form. Returns (new collision events, any contact, MuJoCo's warning count).
        """
        scene = self.scene
        self._force[:] = force
        new, collided = simulate_python(
            self.frame_skip, scene.data, lambda: scene.apply_wrist_force(self._force),
            scene.step1, scene.step2, scene.in_collision, self._tick,
            self.controller.torque, self._contact_state,
        )  # fmt: skip
        return new, collided, scene.warning_count()

    def restart_from_home(self) -> int:
        """Restart at the home pose after a physics error, so every reported number is finite.

        MuJoCo has already reset its data; the controller keeps its held orientation, the
        carts start nearest the wrist. Returns the warning count after the restart.
        """
        self.scene.reset(qpos=self.scene.home_qpos)
        x0 = self.scene.wrist_position
        self.controller.reset(self.scene.home_qpos, self.controller.R_des, self._nearest_phases(x0))
        self._tick()
        return self.scene.warning_count()

    def warning_text(self) -> str:
        """MuJoCo's warnings of this env's data in MuJoCo's words, from its counters."""
        w = self.scene.data.warning
        return counter_text(w.number, w.lastinfo)

    # ------------------------------------------------------------------ physics
    def _compiled_loop_args(self) -> PhysicsLoop | None:
        """Everything :func:`simulate_compiled` takes after ``n_steps``, bound once.

        The arrays are views into mjData and the controller's buffers, valid for the env's
        lifetime.
        """
        scene, data, fn = self.scene, self.scene.data, mujoco_functions()
        if self._compiled_guides is None:
            return None
        mj = MujocoHandles(
            scene.model._address, data._address, fn.step1, fn.step2, fn.mul_m, fn.jac_site,
            fn.solve_m, scene.wrist_site_id, scene.contact_sensor_adr,
        )  # fmt: skip
        io = LoopArrays(
            data.ctrl, data.qfrc_applied, data.sensordata, self._force,
            self._contact_state, scene.warning_numbers,
        )  # fmt: skip
        c = self.controller
        return PhysicsLoop(
            mj, io, self._compiled_guides, c.params, self._robot, self._guide_eval, c.state,
            c.outputs, c.workspace,
        )  # fmt: skip

    def _tick(self) -> None:
        """Evaluate all guides at their phases and run the controller on the current state."""
        scene = self.scene
        scene.wrist_jacobian(self._jacp, self._jacr)
        scene.solve_mass(self._minv_jt, self._jac)
        scene.mass_times(self._m_qd, scene.data.qvel)
        self.guides.evaluate_into(self.controller.phases, self._means, self._jac_vm, self._cov)
        self.controller.tick(self._robot, self._guide_eval)

    def _nearest_phases(self, x: FloatArray) -> FloatArray:
        """For each guide, the sampled phase whose cart position is nearest the wrist."""
        grid = np.linspace(0.0, 1.0, _RAIL_SAMPLES)
        return np.array([grid[int(np.argmin(np.linalg.norm(r - x, axis=1)))] for r in self._rails])

    # ------------------------------------------------------------------ outputs
    def _bind_observe_args(self, task: str) -> ObserveInputs:
        """The arguments of :func:`observe` for episodes of ``task``, bound once."""
        c, scene, lim = self.controller, self.scene, self._config.limits
        return ObserveInputs(
            scene.data.site_xpos[scene.wrist_site_id], c.wrist_velocity, self._goal,
            c.assistance_force, scene.data.site_xpos[scene.object_site_id], self._place,
            1.0 / self.max_force, OBS_BOUNDS, lim.success_tolerance, lim.success_speed,
            self._references[task].arrays, self._obs32, self._measures,
        )  # fmt: skip

    @property
    def tasks(self) -> tuple[str, ...]:
        """The task names: the guides' names, in guide order (see :mod:`pvf_gym.envs.tasks`)."""
        return tuple(self._tasks)

    def task_goal(self, task: str) -> FloatArray:
        """Goal (wrist position at placement) of ``task``, m; a copy."""
        if task not in self._tasks:
            raise ValueError(f"unknown task {task!r}; valid tasks: {self.tasks}")
        return self._tasks[task].goal.copy()

    def task_place(self, task: str) -> FloatArray:
        """Placement point of ``task``: where its object belongs (success is measured there), m."""
        if task not in self._tasks:
            raise ValueError(f"unknown task {task!r}; valid tasks: {self.tasks}")
        return self._tasks[task].place.copy()

    @property
    def guide_names(self) -> list[str]:
        """Names of the guides, in the order of ``info["guide_probabilities"]``."""
        return list(self.guides.names)

    @property
    def rails(self) -> list[FloatArray]:
        """Each guide's mean sampled on a uniform phase grid, (201, 3) per guide."""
        return [r.copy() for r in self._rails]

    # ------------------------------------------------------------------ rendering
    def _draw_markers(self, scn: mujoco.MjvScene) -> None:
        if not self._config.render.show_guides:
            return
        carts = self._means.copy()
        p = self.controller.probabilities
        shown = markers.visible_guides(self.assistance, len(self._rails), self.controller.active)
        markers.add_guides(scn, self._drawn_rails, carts, p, self._goal, shown)

    def render(self) -> NDArray[np.uint8] | None:
        """``rgb_array``: an (height, width, 3) image; ``human``: update the viewer window."""
        r = self._config.render
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.scene.model, r.height, r.width)
            self._renderer.update_scene(self.scene.data, camera=r.camera)
            self._draw_markers(self._renderer.scene)
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                self._viewer = HumanViewer(
                    self.scene.model, self.scene.data, r.camera, self.scene.hand_body_id
                )
            self._viewer.show(self._draw_markers, self._overlay(), float(self.scene.data.time))
        return None

    @property
    def viewer(self) -> HumanViewer | None:
        """The window of ``render_mode="human"`` once the first render opened it, else None."""
        return self._viewer

    def _overlay(self) -> list[tuple[str, str]]:
        """The viewer's status lines: mode, task, time, each visible guide's p, error, force.

        Only the guides the mode shows (none unassisted, the task's in "single") have a
        line, and the tracking error (the distance to the task's guide) only where a guide
        is shown: unassisted, it would point the person at the hidden guide.
        """
        p = self.controller.probabilities
        names = self.guides.names
        shown = markers.visible_guides(self.assistance, len(names), self.controller.active)
        error = [("tracking error", f"{100.0 * self._measures[O_TRACKING]:.1f} cm")] if shown else []
        return [
            ("mode", self.assistance), ("task", self._current_task),
            ("time", f"{self.scene.data.time:.2f} s"),
            *((f"p({names[i]})", f"{p[i]:.2f}") for i in shown), *error,
            ("operator force", f"{np.linalg.norm(self._force):.1f} N"),
        ]  # fmt: skip

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def _vector_option(options: dict[str, Any], key: str, size: int) -> FloatArray:
    """A finite float vector of ``size`` from the reset options, or a ValueError naming it."""
    value = np.asarray(options[key], dtype=np.float64)
    if value.shape != (size,) or not np.isfinite(value).all():
        raise ValueError(
            f"reset option {key!r} must be {size} finite numbers, got {options[key]!r}"
        )
    return value


def _sample_rails(guides: GuideSet, grid: FloatArray) -> list[FloatArray]:
    """Every guide's mean on the phase ``grid``: a list of (len(grid), 3) polylines."""
    points = np.stack([guides.evaluate(np.full(len(guides), s))[0] for s in grid], axis=1)
    return [np.ascontiguousarray(p) for p in points]


def _resolve_guides(guides: str | os.PathLike[str] | GuideSet | None) -> GuideSet:
    """Turn the ``guides`` kwarg into a guide set (see the Arguments table)."""
    if isinstance(guides, GuideSet):
        return guides
    if guides is None:
        learned = DEFAULT_GUIDES["learned"]
        try:
            return load_guides(asset_path(learned))
        except FileNotFoundError:
            return load_guides(asset_path(DEFAULT_GUIDES["spline"]))
    if isinstance(guides, str) and guides in DEFAULT_GUIDES:
        return load_guides(asset_path(DEFAULT_GUIDES[guides]))
    path = Path(guides)
    if not path.exists():
        raise FileNotFoundError(
            f"guides file {str(path)!r} not found; pass None, 'spline', 'learned', "
            "a .json spline file or a .npz guide library"
        )
    return load_guides(path)


def _document_config() -> None:
    """Write the Arguments table and the signature from :class:`EnvConfig` (their one owner)."""
    indented = arguments_table().replace("\n", "\n    ")
    CupboardEnv.__doc__ = (CupboardEnv.__doc__ or "").replace("{arguments}", indented)
    self_param = inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)
    CupboardEnv.__init__.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
        [self_param, *signature_parameters()]
    )


_document_config()
