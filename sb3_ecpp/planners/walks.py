"""
What a walk may do on a field, for every planner: the moves one charge allows, whether any safe walk covers the
field, and an independent replay that checks a walk against the env's rules.
"""

from __future__ import annotations

from typing import Dict, Sequence

import numpy as np

from sb3_ecpp.envs.grid import Cell, GridMap, bfs_distances


class InfeasibleMapError(ValueError):
    """No energy-safe covering walk exists (the message names the cells out of the battery's reach)."""


def moves_per_charge(max_energy: float, energy_per_move: float, min_energy: float) -> int:
    """``L``: the most moves a stretch between two charger visits may have."""
    return int(np.floor((max_energy - min_energy) / energy_per_move + 1e-9))


def check_coverable(grid_map: GridMap, moves: int) -> None:
    """
    Refuse a field that no safe walk covers: a free cell ``c`` with ``2 * D(c) > L`` (``L`` moves per charge) cannot
    be visited and left for a charger with the reserve kept, whatever the planner.

    :raises InfeasibleMapError: naming how many cells and the first of them
    """
    check_cells_coverable(grid_map.free, grid_map.return_distance, moves)


def check_cells_coverable(free: np.ndarray, distance: np.ndarray, moves: int) -> None:
    """:func:`check_coverable` on the free cells and their path distances to the nearest charger."""
    far = np.argwhere(free & (2 * distance > moves))
    if len(far):
        shown = ", ".join(str((int(r), int(c))) for r, c in far[:10])
        raise InfeasibleMapError(
            f"{len(far)} cells cannot be covered safely with {moves} moves per charge: visiting one and getting back "
            f"to a charger takes more (e.g. {shown}); raise max_energy, lower min_energy or add chargers")


def simulate_walk(walk: Sequence[Cell], free: np.ndarray, chargers: np.ndarray, covered: np.ndarray,
                  moves: int, start_moves: int = 0) -> Dict[str, object]:
    """
    Replay a walk under the env's rules in moves: a charger resets the moves since the last charge, and a state
    is unsafe when those moves plus the way home exceed ``L``.

    :return: ``length``, ``violations``, ``complete`` (every free cell covered), ``ends_on_charger``, ``adjacent``
        (every step is one move onto a free cell)
    """
    home = bfs_distances(free, [tuple(c) for c in np.argwhere(chargers)])
    seen = covered.copy()
    k = 0 if chargers[walk[0]] else start_moves
    violations, adjacent = 0, True
    for here, nxt in zip(walk[:-1], walk[1:]):
        adjacent &= abs(here[0] - nxt[0]) + abs(here[1] - nxt[1]) == 1 and bool(free[nxt])
        k = 0 if chargers[nxt] else k + 1
        violations += int(k + home[nxt] > moves)
        seen[nxt] = True
    return {
        "length": len(walk) - 1,
        "violations": violations,
        "complete": bool(seen[free].all()),
        "ends_on_charger": bool(chargers[walk[-1]]),
        "adjacent": bool(adjacent),
    }
