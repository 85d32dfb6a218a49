"""Helpers of the order-based planners (PSO, ACO): path distances between cells and following a visit order."""

from __future__ import annotations

from typing import List, Sequence

import numpy as np

from sb3_ecpp.planners.base import EnvPlan, Planner, View
from sb3_ecpp.envs.grid import Cell, bfs_distances


def pairwise_distances(free: np.ndarray, cells: Sequence[Cell]) -> np.ndarray:
    """(len(cells), len(cells)) shortest-path lengths between the given cells."""
    index = np.array([r * free.shape[1] + c for r, c in cells])
    return np.stack([bfs_distances(free, [cell]).ravel()[index] for cell in cells]).astype(np.float64)


def tour_cost(order: np.ndarray, start_leg: np.ndarray, legs: np.ndarray, home: np.ndarray,
              energy: float, max_energy: float, eta: float, reserve: float) -> float:
    """
    Length of visiting ``order`` (indices) from the robot, with a recharge detour (to the nearest charger and
    back out, ``home[i] + home[j]``) inserted wherever the next leg would break the reserve.
    """
    total, cur = 0.0, -1
    for nxt in order:
        leg = start_leg[nxt] if cur < 0 else legs[cur, nxt]
        if energy - eta * (leg + home[nxt]) < reserve:
            back = 0.0 if cur < 0 else home[cur]
            total += back + home[nxt]
            energy = max_energy - eta * home[nxt]
        else:
            total += leg
            energy -= eta * leg
        cur = nxt
    return total


class OrderPlanner(Planner):
    """A planner that computes a visit order of the uncovered cells at the episode start and follows it."""

    def plan_order(self, view: View, cells: List[Cell]) -> List[Cell]:
        raise NotImplementedError

    def start_plan(self, plan: EnvPlan, view: View) -> None:
        cells = [tuple(c) for c in np.argwhere(view.uncovered)]
        plan.data["order"] = self.plan_order(view, cells) if cells else []  # type: ignore[arg-type]
        plan.data["next"] = 0

    def next_action(self, plan: EnvPlan, view: View) -> int:
        order: List[Cell] = plan.data["order"]
        index = plan.data["next"]
        while index < len(order) and view.covered[order[index]]:
            index += 1
        plan.data["next"] = index
        if index == len(order):
            goal = self.nearest_uncovered(view)  # anything the order missed
            if goal is None:
                return self.finish_action(plan, view)
        else:
            goal = order[index]
        action = self.hop_action(plan, view)  # on the way to a charger nearer the goal
        if action is not None:
            return action
        action = self.path_action(plan, view, goal)
        if self.energy_aware and action is not None and view.chargers[view.position]:
            # a goal out of range even on a full battery from this charger: going for it would turn back here
            # for ever; hop over the chargers to one from which it is in range
            there = len(plan.data["_path"]) + 1
            if self.max_energy - self.energy_per_move * (there + view.return_distance[goal]) < self.min_energy:
                target = np.zeros_like(view.free)
                target[goal] = True
                hop = plan.data["hop"] = self.hop_charger(view, target)
                action = self.path_action(plan, view, hop) if hop is not None else action
        return action if action is not None else self.retreat_action(view)

    def leg_tables(self, view: View, cells: List[Cell]):
        """Distances robot -> cell, cell -> cell and cell -> nearest charger for :func:`tour_cost`."""
        legs = pairwise_distances(view.free, cells)
        start = bfs_distances(view.free, [view.position])
        start_leg = np.array([start[c] for c in cells], dtype=np.float64)
        home = np.array([view.return_distance[c] for c in cells], dtype=np.float64)
        return start_leg, legs, home

    def cost(self, order: np.ndarray, tables, view: View) -> float:
        start_leg, legs, home = tables
        if self.energy_aware:
            return tour_cost(order, start_leg, legs, home, view.energy, self.max_energy, self.energy_per_move,
                             self.min_energy)
        return float(start_leg[order[0]] + legs[order[:-1], order[1:]].sum())


def nearest_neighbour_order(start_leg: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """The classic nearest-neighbour tour: always the closest unvisited cell next."""
    n = len(start_leg)
    visited = np.zeros(n, dtype=bool)
    order = [int(np.argmin(start_leg))]
    visited[order[0]] = True
    for _ in range(n - 1):
        row = np.where(visited, np.inf, legs[order[-1]])
        order.append(int(np.argmin(row)))
        visited[order[-1]] = True
    return np.array(order)
