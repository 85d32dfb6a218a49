"""The energy-aware coverage world: maps, generation, the Gymnasium env, wrappers and pictures."""

import gymnasium as gym

from sb3_ecpp.envs.energy_coverage import ACTION_NAMES, OBSERVATION_MODES, EnergyCoverageEnv
from sb3_ecpp.envs.generate import LAYOUTS, generate_map
from sb3_ecpp.envs.grid import MOVES, GridMap, MapError, bfs_distances
from sb3_ecpp.envs.maps import BUILTIN_MAPS, builtin_map, format_map, load_map, parse_map, read_map, write_map
from sb3_ecpp.envs.render import plot_episode, plot_maps
from sb3_ecpp.envs.wrappers import EgocentricView, FrameHistory, SafetyShield

ENTRY_POINT = "sb3_ecpp.envs.energy_coverage:EnergyCoverageEnv"

#: Registered ids and the map each one uses.
ENV_IDS = {
    "sb3_ecpp/EnergyCoverage-v0": "random",
    "sb3_ecpp/EnergyCoverage-Map1-v0": "map1",
    "sb3_ecpp/EnergyCoverage-Map2-v0": "map2",
    "sb3_ecpp/EnergyCoverage-Map3-v0": "map3",
}


def register_envs() -> None:
    """Register the environments with Gymnasium (done on ``import sb3_ecpp``; safe to call twice)."""
    for env_id, map_name in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs={"map": map_name})


__all__ = [
    "ACTION_NAMES",
    "BUILTIN_MAPS",
    "ENV_IDS",
    "LAYOUTS",
    "MOVES",
    "OBSERVATION_MODES",
    "EgocentricView",
    "EnergyCoverageEnv",
    "FrameHistory",
    "GridMap",
    "MapError",
    "SafetyShield",
    "bfs_distances",
    "builtin_map",
    "format_map",
    "generate_map",
    "load_map",
    "parse_map",
    "plot_episode",
    "plot_maps",
    "read_map",
    "register_envs",
    "write_map",
]


register_envs()  # the ids work after importing the envs alone, as after ``import sb3_ecpp``
