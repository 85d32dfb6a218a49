"""Ant colony optimisation of coverage walks."""

from __future__ import annotations

from typing import List, Tuple

import numpy as np

from sb3_ecpp.planners.base import View, nearest_target
from sb3_ecpp.planners.visit_order import OrderPlanner
from sb3_ecpp.envs.grid import MOVES, Cell


class ACOPlanner(OrderPlanner):
    """
    Ant colony optimisation of a coverage walk.

    Adaptation to coverage (Dorigo & Gambardella, *Ant colony system*, IEEE TEC 1997): each ant walks the grid
    from the robot's cell. At a cell it moves to one of the uncovered 4-neighbours with probability
    proportional to ``pheromone[cell, move] ** alpha * heuristic ** beta``, where the heuristic prefers
    neighbours with fewer uncovered neighbours of their own (Warnsdorff's rule: sweep the edges first,
    leave no islands). At a dead end (no uncovered neighbour) the ant jumps by the shortest path to the
    nearest uncovered cell. The walk's cost is its length (jumps included, plus recharge detours when
    ``energy_aware``). After each iteration pheromone evaporates at rate ``evaporation`` and the
    iteration's best ant and the best-so-far ant deposit ``1 / cost`` on their moves. The robot follows
    the best walk found.

    :param n_ants: ants per iteration
    :param n_iterations: iterations
    :param alpha: weight of the pheromone
    :param beta: weight of the heuristic
    :param evaporation: evaporation rate rho
    See :class:`~sb3_ecpp.planners.base.Planner` for the other parameters.
    """

    def __init__(self, *args, n_ants: int = 10, n_iterations: int = 15, alpha: float = 1.0, beta: float = 2.0,
                 evaporation: float = 0.1, **kwargs):
        super().__init__(*args, **kwargs)
        self.n_ants = n_ants
        self.n_iterations = n_iterations
        self.alpha = alpha
        self.beta = beta
        self.evaporation = evaporation

    def plan_order(self, view: View, cells: List[Cell]) -> List[Cell]:
        n_rows, n_cols = view.free.shape
        pheromone = np.ones((n_rows * n_cols, len(MOVES)))
        index = {cell: i for i, cell in enumerate(cells)}
        tables = self.leg_tables(view, cells)
        best_order, best_cost, best_moves = None, np.inf, []
        for _ in range(self.n_iterations):
            iteration_best: Tuple[float, List[int], List[Tuple[int, int]]] = (np.inf, [], [])
            for _ in range(self.n_ants):
                order, moves = self._walk(view, pheromone)
                cost = self.cost(np.array([index[c] for c in order]), tables, view)
                if cost < iteration_best[0]:
                    iteration_best = (cost, order, moves)
            cost, order, moves = iteration_best
            if cost < best_cost:
                best_cost, best_order, best_moves = cost, order, moves
            pheromone *= 1.0 - self.evaporation
            for deposit_cost, deposit_moves in ((cost, moves), (best_cost, best_moves)):
                for flat, move in deposit_moves:
                    pheromone[flat, move] += 1.0 / deposit_cost
        return list(best_order or cells)

    def _walk(self, view: View, pheromone: np.ndarray) -> Tuple[List[Cell], List[Tuple[int, int]]]:
        free, n_cols = view.free, view.free.shape[1]
        uncovered = view.uncovered.copy()
        cell = view.position
        order: List[Cell] = []
        moves: List[Tuple[int, int]] = []
        remaining = int(uncovered.sum())
        while remaining:
            options = []
            for move, (dr, dc) in enumerate(MOVES):
                r, c = cell[0] + dr, cell[1] + dc
                if 0 <= r < free.shape[0] and 0 <= c < n_cols and uncovered[r, c]:
                    onward = sum(
                        1 for er, ec in MOVES
                        if 0 <= r + er < free.shape[0] and 0 <= c + ec < n_cols and uncovered[r + er, c + ec]
                    )
                    options.append((move, (r, c), 1.0 / (1.0 + onward)))
            if options:
                weights = np.array([pheromone[cell[0] * n_cols + cell[1], m] ** self.alpha * h ** self.beta
                                    for m, _, h in options])
                move, nxt, _ = options[int(self.rng.choice(len(options), p=weights / weights.sum()))]
                moves.append((cell[0] * n_cols + cell[1], move))
            else:  # dead end: jump to the nearest uncovered cell
                nxt = nearest_target(free, cell, uncovered)
                if nxt is None:
                    break  # the rest is unreachable
            uncovered[nxt] = False
            remaining -= 1
            order.append(nxt)  # type: ignore[arg-type]
            cell = nxt  # type: ignore[assignment]
        return order, moves
