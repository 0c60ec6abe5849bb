"""shoal subpackage: the multi-AUV world and its RL environments.

Importing it registers the Gymnasium ids (:mod:`.registration`). The PettingZoo env is
:mod:`shoal.envs.union_boundary_v0`, the Stable-Baselines3 VecEnv
:class:`shoal.envs.vec_env.UnionBoundaryVecEnv`.
"""

from .registration import ENV_IDS, register_envs

register_envs()

__all__ = ["ENV_IDS", "register_envs"]
