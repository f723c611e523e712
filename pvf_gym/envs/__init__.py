"""Gymnasium environments: the MuJoCo scene and the controller wired together."""

from pvf_gym.envs.config import EnvConfig
from pvf_gym.envs.cupboard import CupboardEnv

__all__ = ["CupboardEnv", "EnvConfig"]
