"""Boustrophedon (back-and-forth) sweep with retreat-and-resume charging."""

from __future__ import annotations

from typing import List

import numpy as np

from sb3_ecpp.planners.base import View
from sb3_ecpp.planners.visit_order import OrderPlanner
from sb3_ecpp.envs.grid import Cell


class BoustrophedonPlanner(OrderPlanner):
    """
    Sweep the field row by row, left to right then right to left (the ox-turning pattern field robots
    drive), taking the shortest way around obstacles to the next uncovered cell of the sweep order. The
    shared energy rule interrupts the sweep to recharge; the sweep resumes at the first uncovered cell.

    Choset & Pignon, *Coverage Path Planning: The Boustrophedon Cellular Decomposition* (FSR 1998), drive
    such sweeps inside obstacle-free cells of a decomposition; on a grid, the cell-by-cell sweep with
    shortest-path transitions around obstacles is the usual discretisation of the same pattern.

    :param sweep: ``"rows"`` (default) or ``"columns"``
    See :class:`~sb3_ecpp.planners.base.Planner` for the other parameters.
    """

    def __init__(self, *args, sweep: str = "rows", **kwargs):
        super().__init__(*args, **kwargs)
        if sweep not in ("rows", "columns"):
            raise ValueError(f"sweep must be 'rows' or 'columns', got {sweep!r}")
        self.sweep = sweep

    def sweep_order(self, free: np.ndarray) -> List[Cell]:
        n_rows, n_cols = free.shape
        order: List[Cell] = []
        if self.sweep == "rows":
            for r in range(n_rows):
                cols = range(n_cols) if r % 2 == 0 else range(n_cols - 1, -1, -1)
                order += [(r, c) for c in cols if free[r, c]]
        else:
            for c in range(n_cols):
                rows = range(n_rows) if c % 2 == 0 else range(n_rows - 1, -1, -1)
                order += [(r, c) for r in rows if free[r, c]]
        return order

    def plan_order(self, view: View, cells: List[Cell]) -> List[Cell]:
        todo = set(cells)
        return [cell for cell in self.sweep_order(view.free) if cell in todo]
