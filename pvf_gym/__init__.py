"""pvf_gym: parallel guiding virtual fixtures as a MuJoCo + Gymnasium benchmark.

Importing the package registers ``pvf_gym/Cupboard-v0`` with Gymnasium, so both
``gym.make("pvf_gym/Cupboard-v0")`` (after ``import pvf_gym``) and
``gym.make("pvf_gym:pvf_gym/Cupboard-v0")`` work.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from pvf_gym.jit import drop_stale_caches

# Before any compiled module loads: numba would otherwise reuse machine code built from
# older versions of the functions a cached function calls (see drop_stale_caches).
drop_stale_caches()

__version__ = "0.1.0"

ENV_ID = "pvf_gym/Cupboard-v0"
MAX_EPISODE_STEPS = 500

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="pvf_gym.envs.cupboard:CupboardEnv",
        vector_entry_point="pvf_gym.envs.vector:CupboardVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
    )

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "__version__"]
