"""
The contracts every layer above the env reads the same way: the layout of the observation's planes, and the rules
of the energy parameters. The env writes its observation by these indices, the wrappers and the planners read it
by them, and the env and the planners check their energy parameters with one function.
"""

from __future__ import annotations

import math
from typing import Any, Tuple

import numpy as np

#: Plane indices of :class:`~sb3_ecpp.envs.EnergyCoverageEnv`'s observation (see its "Observation Space"):
#: obstacles (1: blocked or outside), chargers, the robot, coverage; then, in the "energy" and "frontier" modes, the
#: energy fraction ``energy / max_energy`` everywhere, and in "frontier" mode the frontier distances.
OBSTACLES, CHARGERS, ROBOT, COVERAGE, ENERGY, FRONTIER = range(6)

#: The energy parameters a planner must share with the env it acts on.
ENERGY_PARAMETERS = ("max_energy", "energy_per_move", "min_energy")


def finite(name: str, value: Any) -> float:
    """``value`` as a finite float, or a ValueError naming the argument."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(float(value)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


def check_energy_parameters(max_energy: Any, energy_per_move: Any, min_energy: Any) -> Tuple[float, float, float]:
    """
    The battery ``max_energy`` (E_max), the cost of a move ``energy_per_move`` (eta_m) and the reserve
    ``min_energy`` (e_min) as floats, or a ValueError naming the argument that is not a finite number in range.
    """
    max_energy = finite("max_energy", max_energy)
    energy_per_move = finite("energy_per_move", energy_per_move)
    min_energy = finite("min_energy", min_energy)
    if not max_energy > 0:
        raise ValueError(f"max_energy (E_max) must be > 0, got {max_energy}")
    if not energy_per_move > 0:
        raise ValueError(f"energy_per_move (eta_m) must be > 0, got {energy_per_move}")
    if not min_energy >= 0:
        raise ValueError(f"min_energy (e_min) must be >= 0, got {min_energy}")
    return max_energy, energy_per_move, min_energy
