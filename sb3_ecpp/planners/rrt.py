"""Rapidly-exploring random tree (RRT) adapted to coverage."""

from __future__ import annotations

from typing import Dict, List, Optional

import numpy as np

from sb3_ecpp.planners.base import EnvPlan, Planner, View, neighbors
from sb3_ecpp.envs.grid import Cell


class RRTPlanner(Planner):
    """
    Grow a rapidly-exploring random tree over the free cells from the robot's cell and drive along the
    branch to the first uncovered cell the tree reaches; grow a new tree from there.

    Adaptation to coverage (LaValle, *Rapidly-exploring random trees: a new tool for path planning*, 1998):
    the configuration space is the set of free cells, a tree edge is one 4-connected move, and *extend*
    moves one cell from the tree node nearest (Euclidean) to the sample toward it, along the axis with the
    larger offset (the other axis when that cell is blocked or already in the tree). With probability
    ``goal_bias`` the sample is a random uncovered cell, otherwise a random free cell; the goal region is
    "any uncovered cell". The branch found is a valid but generally not shortest path — RRT's known trait.
    If ``max_iterations`` extensions reach no uncovered cell, the robot takes the shortest path to the
    nearest one.

    :param goal_bias: probability of sampling an uncovered cell
    :param max_iterations: extension attempts per tree
    See :class:`~sb3_ecpp.planners.base.Planner` for the other parameters.
    """

    def __init__(self, *args, goal_bias: float = 0.2, max_iterations: int = 2_000, **kwargs):
        super().__init__(*args, **kwargs)
        if not 0.0 <= goal_bias <= 1.0:
            raise ValueError(f"goal_bias must lie in [0, 1], got {goal_bias}")
        self.goal_bias = goal_bias
        self.max_iterations = max_iterations

    def grow_tree(self, view: View) -> Optional[List[Cell]]:
        """Branch (cells after the root) from the robot to the first uncovered cell the tree reaches."""
        free_cells = np.argwhere(view.free)
        uncovered_cells = np.argwhere(view.uncovered)
        if len(uncovered_cells) == 0:
            return None
        root = view.position
        parent: Dict[Cell, Optional[Cell]] = {root: None}
        nodes = np.array([root], dtype=float)
        node_list: List[Cell] = [root]
        for _ in range(self.max_iterations):
            pool = uncovered_cells if self.rng.random() < self.goal_bias else free_cells
            sample = pool[self.rng.integers(len(pool))]
            nearest = node_list[int(np.argmin(((nodes - sample) ** 2).sum(axis=1)))]
            new = self._extend(view, parent, nearest, sample)
            if new is None:
                continue
            parent[new] = nearest
            node_list.append(new)
            nodes = np.vstack([nodes, new])
            if view.uncovered[new]:
                branch = [new]
                while parent[branch[-1]] != root:
                    branch.append(parent[branch[-1]])  # type: ignore[arg-type]
                return branch[::-1]
        return None

    @staticmethod
    def _extend(view: View, parent: Dict[Cell, Optional[Cell]], node: Cell, sample: np.ndarray) -> Optional[Cell]:
        dr, dc = int(sample[0]) - node[0], int(sample[1]) - node[1]
        steps = [(int(np.sign(dr)), 0), (0, int(np.sign(dc)))]
        if abs(dc) > abs(dr):
            steps.reverse()
        options = {n for _, n in neighbors(view.free, node)}
        for step in steps:
            if step == (0, 0):
                continue
            cell = (node[0] + step[0], node[1] + step[1])
            if cell in options and cell not in parent:
                return cell
        return None

    def next_action(self, plan: EnvPlan, view: View) -> int:
        if not view.uncovered.any():
            return self.finish_action(plan, view)
        branch: List[Cell] = plan.data.get("branch", [])
        adjacent = {n: a for a, n in neighbors(view.free, view.position)}
        if not branch or branch[0] not in adjacent or not view.uncovered[branch[-1]]:
            branch = self.grow_tree(view) or []
        if branch:
            plan.data["branch"] = branch[1:]
            return adjacent[branch[0]]
        plan.data["branch"] = []
        goal = self.nearest_uncovered(view)
        action = self.path_action(plan, view, goal) if goal is not None else None
        return action if action is not None else self.retreat_action(view)
