"""Joint speed limits of the arm, from the scene file.

MJCF has attributes for joint position limits (``range``) and torque limits (the motors'
``ctrlrange``), but none for joint speed. A scene gives them as a custom numeric::

    <custom>
      <numeric name="joint_speed_limits" data="1.4835 1.4835 ..."/>
    </custom>

one value per arm joint in actuator order, rad/s for hinges (m/s for slides). The shipped
arms carry their data sheets' figures: the iiwa 14 R820's 85, 85, 100, 75, 130, 135 and
135 deg/s (``assets/iiwa14.xml``, from the Drake model it cites) and the UR5e's 180 deg/s
(``assets/arm6.xml``). A scene without the numeric has no speed limits: its reset velocities
are then only checked to be finite.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from pvf_gym.scene.cupboard import CupboardScene

SPEED_LIMITS_NUMERIC = "joint_speed_limits"
"""Name of the custom numeric that holds the arm's joint speed limits."""


def joint_speed_limits(scene: CupboardScene) -> NDArray[np.float64] | None:
    """The arm's joint speed limits (nv,), rad/s or m/s, or None if the scene gives none.

    Raises a ValueError naming the file when the numeric has the wrong length or a value
    that is not a positive number: a limit that silently failed to apply would be worse
    than none.
    """
    m = scene.model
    idx = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, SPEED_LIMITS_NUMERIC)
    if idx < 0:
        return None
    adr, size = int(m.numeric_adr[idx]), int(m.numeric_size[idx])
    values = np.array(m.numeric_data[adr : adr + size], dtype=np.float64)
    if size != scene.nv or not (np.isfinite(values).all() and (values > 0).all()):
        raise ValueError(
            f"{scene.xml_path}: numeric {SPEED_LIMITS_NUMERIC!r} must hold {scene.nv} positive "
            f"speeds (one per arm joint, in actuator order), got {values.tolist()}"
        )
    return values


def speed_units(scene: CupboardScene) -> list[str]:
    """Per arm joint, in actuator order: ``"rad/s"`` for a hinge, ``"m/s"`` for a slide."""
    m = scene.model
    slide = mujoco.mjtJoint.mjJNT_SLIDE
    return ["m/s" if m.joint(name).type == slide else "rad/s" for name in scene.joint_names]
