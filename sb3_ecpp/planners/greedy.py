"""Energy-aware greedy frontier planner: the strong classical reference."""

from __future__ import annotations

from typing import Optional, Tuple


from sb3_ecpp.planners.base import EnvPlan, Planner, View
from sb3_ecpp.envs.grid import Cell, nearest_by_path



class GreedyPlanner(Planner):
    """
    Go by the shortest path to the nearest uncovered cell from which a charger can still be reached with the
    remaining energy and the reserve; when no such cell exists, recharge. From a charger with a full battery,
    when even then no uncovered cell is in range, hop to the charger from which the nearest uncovered cell is
    in range (over chargers one battery apart).

    A cell ``c`` is in range from position ``p`` with energy ``e`` when
    ``e - eta * (dist(p, c) + D(c)) >= e_min``: the trip there and back to the nearest charger keeps the
    reserve, and, by the triangle inequality, so does every cell on the shortest path to ``c``.

    This is the frontier-based exploration idea (Yamauchi, *A frontier-based approach for autonomous
    exploration*, CIRA 1997) with an energy-feasibility filter, as commonly used for energy-constrained
    coverage. With ``energy_aware=False`` it simply goes to the nearest uncovered cell.
    See :class:`~sb3_ecpp.planners.base.Planner` for the parameters.
    """

    def _nearest_target(self, view: View) -> Optional[Tuple[Cell, int]]:
        """
        The nearest uncovered cell in range -- there and home to a charger with the reserve (any uncovered cell
        when not energy-aware) -- and its distance, searched outward (ties: row-major order).

        The search stops growing where the trip there and home already breaks the reserve: ``d + D(c)`` never
        decreases along a shortest path from here, so no cell in range lies beyond such a cell.
        """
        uncovered = view.uncovered.ravel().tolist()
        if not self.energy_aware:
            return nearest_by_path(view.free, view.position, lambda idx, d: uncovered[idx])
        home = view.return_distance.ravel().tolist()
        energy, eta, reserve = view.energy, self.energy_per_move, self.min_energy
        in_range = lambda idx, d: energy - eta * (d + home[idx]) - reserve >= 0  # noqa: E731
        return nearest_by_path(view.free, view.position, lambda idx, d: uncovered[idx] and in_range(idx, d), in_range)

    def next_action(self, plan: EnvPlan, view: View) -> int:
        if not view.uncovered.any():
            return self.finish_action(plan, view)
        action = self.hop_action(plan, view)
        if action is not None:
            return action
        found = self._nearest_target(view)
        if found is not None:
            action = self.path_action(plan, view, *found)
            if action is not None:
                return action
        if not view.chargers[view.position]:
            return self.retreat_action(view)
        hop = plan.data["hop"] = self.hop_charger(view, view.uncovered)
        action = self.path_action(plan, view, hop) if hop is not None else None
        return action if action is not None else self.retreat_action(view)
