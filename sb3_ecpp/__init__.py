"""sb3-ecpp: energy-aware coverage path planning for Stable-Baselines3."""

from sb3_ecpp.discrete_sac import DiscreteSAC
from sb3_ecpp.envs import EnergyCoverageEnv, FrameHistory, GridMap, MapError, SafetyShield, register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["DiscreteSAC", "EnergyCoverageEnv", "FrameHistory", "GridMap", "MapError", "SafetyShield", "__version__", "register_envs"]
