"""
The field planner: straight lanes a farm machine would drive, cut into sorties the battery allows.

Every row (or column) of free cells is split by the obstacles into lane segments (on a field read from geodata the
grid is already turned along the field's long axis). The planner drives them like a boustrophedon: from the end of a
lane to the nearest end of a lane not yet driven (usually the next lane over, one or two moves away: a U-turn), and
drives it to its other end. That battery-free covering walk is then cut into sorties by the sortie program
(:class:`~sb3_ecpp.planners.sorties.Recut`, the cells in the same order, each charger detour where it costs least),
so every sortie keeps the reserve. Lanes along the rows and along the columns are both planned and the shorter route
is kept; it is simulated before it is driven.

It scales to fields of 10 ha at 1 m cells: nothing in it is quadratic in the cells (the lanes are hundreds, the
sortie program is compiled).
"""

from __future__ import annotations

from typing import List, Optional, Tuple

import numpy as np

from sb3_ecpp.envs.grid import Cell, bfs_distances
from sb3_ecpp.planners.base import View, WalkPlanner, shortest_path
from sb3_ecpp.planners.sorties import Recut, charger_fields_of
from sb3_ecpp.planners.walks import InfeasibleMapError, moves_per_charge, simulate_walk

#: A lane segment: (line, first, last) -- the row (or column) and the first and last cell along it.
Segment = Tuple[int, int, int]


def lane_segments(free: np.ndarray) -> List[Segment]:
    """The maximal runs of free cells in each row of ``free``, as ``(row, first column, last column)``."""
    segments: List[Segment] = []
    padded = np.zeros((free.shape[0], free.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = free
    edges = np.diff(padded, axis=1)
    for row in range(free.shape[0]):
        starts = np.flatnonzero(edges[row] == 1)
        ends = np.flatnonzero(edges[row] == -1) - 1
        segments += [(row, int(a), int(b)) for a, b in zip(starts, ends)]
    return segments


def _straight_path(free: np.ndarray, a: Cell, b: Cell) -> Optional[List[Cell]]:
    """The cells after ``a`` up to ``b`` along one of the two L-shaped paths, if all its cells are free."""
    for corner in ((a[0], b[1]), (b[0], a[1])):
        path: List[Cell] = []
        for (r0, c0), (r1, c1) in ((a, corner), (corner, b)):
            step_r, step_c = int(np.sign(r1 - r0)), int(np.sign(c1 - c0))
            r, c = r0, c0
            while (r, c) != (r1, c1):
                r, c = r + step_r, c + step_c
                path.append((r, c))
        if all(free[cell] for cell in path):
            return path
    return None


def _path(free: np.ndarray, a: Cell, b: Cell) -> List[Cell]:
    """A shortest path's cells after ``a`` up to ``b`` (a straight L where it is free, else a search)."""
    if a == b:
        return []
    straight = _straight_path(free, a, b)
    return straight if straight is not None else shortest_path(free, a, b)


def lane_walk(free: np.ndarray, to_cover: np.ndarray, start: Cell, transpose: bool = False) -> List[Cell]:
    """
    The battery-free covering walk of straight lanes from ``start``: each lane of ``to_cover`` driven end to end,
    the next one the lane whose nearer end is nearest (by grid distance) to where the last one ended, the way there
    over ``free`` cells.

    :param free: bool grid of the cells the robot may stand on
    :param to_cover: bool grid of the cells to cover (all reachable from ``start``)
    :param transpose: lanes along the columns instead of the rows
    :return: cells from ``start`` on, one move apart
    """
    grid = free.T if transpose else free
    here = (start[1], start[0]) if transpose else start
    segments = np.array(lane_segments(to_cover.T if transpose else to_cover), dtype=np.int64).reshape(-1, 3)
    done = np.zeros(len(segments), dtype=bool)
    walk: List[Cell] = [here]
    for _ in range(len(segments)):
        lines, firsts, lasts = segments[:, 0], segments[:, 1], segments[:, 2]
        to_first = np.abs(lines - here[0]) + np.abs(firsts - here[1])
        to_last = np.abs(lines - here[0]) + np.abs(lasts - here[1])
        distance = np.where(done, np.iinfo(np.int64).max, np.minimum(to_first, to_last))
        k = int(np.argmin(distance))
        done[k] = True
        line, first, last = (int(v) for v in segments[k])
        entry, leave = ((line, first), (line, last)) if to_first[k] <= to_last[k] else ((line, last), (line, first))
        walk += _path(grid, here, entry)
        step = 1 if leave[1] >= entry[1] else -1
        walk += [(line, c) for c in range(entry[1] + step, leave[1] + step, step)]
        here = leave
    return [(c, r) for r, c in walk] if transpose else walk


class FieldPlanner(WalkPlanner):
    """
    Straight lanes, U-turns between neighbouring lanes, and sorties cut where the battery needs them: the route a
    farm machine drives, for fields of up to about 10 ha at 1 m cells (see the module's docstring).

    :param env: the env (as every planner)
    :param direction: ``"auto"`` (lanes along the rows and along the columns both planned, the shorter route
        kept), ``"rows"`` or ``"columns"``
    :param energy_aware: cut the walk into sorties (False: one battery-free walk, the unsafe baseline)
    :raises InfeasibleMapError: at an episode start, on a field the reserve makes infeasible
    """

    def __init__(self, env=None, direction: str = "auto", energy_aware: bool = True, seed: Optional[int] = None,
                 **kwargs) -> None:
        if direction not in ("auto", "rows", "columns"):
            raise ValueError(f"direction must be 'auto', 'rows' or 'columns', got {direction!r}")
        super().__init__(env, energy_aware=energy_aware, seed=seed, **kwargs)
        self.direction = direction

    def __repr__(self) -> str:
        return f"FieldPlanner(direction={self.direction!r}, energy_aware={self.energy_aware})"

    def on_recharged(self, plan, view: View) -> None:
        """The walk planned at the start already holds every recharge: keep following it (a robot found off it
        plans again, as every walk planner does)."""

    def directions(self) -> List[bool]:
        """The lane directions to plan (True: along the columns): both with ``"auto"``."""
        return [False, True] if self.direction == "auto" else [self.direction == "columns"]

    def plan_walk(self, view: View) -> List[Cell]:
        to_cover = view.free & ~view.covered
        to_cover[view.position] = True
        reachable = bfs_distances(view.free, [view.position]) >= 0
        # lanes over the cells still to cover; the way between two lanes may cross covered ground
        walks = [lane_walk(view.free, to_cover & reachable, view.position, along_columns)
                 for along_columns in self.directions()]
        if not self.energy_aware:
            return min(walks, key=len)
        moves = moves_per_charge(self.max_energy, self.energy_per_move, self.min_energy)
        start_moves = self.moves_used(view, moves)
        fields = charger_fields_of(view.free, view.chargers)
        cuts = [Recut(walk, view.free, view.chargers, view.covered, moves, start_moves, fields, battery_free=True)
                for walk in walks]
        cut = min(cuts, key=lambda c: c.length).walk()
        check = simulate_walk(cut, view.free, view.chargers, view.covered, moves, start_moves)
        if check["violations"] or not check["complete"] or not check["adjacent"]:
            raise InfeasibleMapError(f"the field planner's walk failed its own check ({check}); please report it")
        return cut
