"""sb3-ecpp: energy-aware coverage path planning for Stable-Baselines3."""

from typing import Any

from sb3_ecpp.envs import EnergyCoverageEnv, FrameHistory, GridMap, MapError, SafetyShield, register_envs

__version__ = "0.1.0"

register_envs()


def __getattr__(name: str) -> Any:
    # DiscreteSAC loads torch: import it on first use, so that the envs and planners import without it
    if name == "DiscreteSAC":
        from sb3_ecpp.discrete_sac import DiscreteSAC
        from sb3_ecpp import extractors  # noqa: F401  (registers CoveragePolicy)

        return DiscreteSAC
    raise AttributeError(f"module 'sb3_ecpp' has no attribute {name!r}")


__all__ = ["DiscreteSAC", "EnergyCoverageEnv", "FrameHistory", "GridMap", "MapError", "SafetyShield", "__version__", "register_envs"]
