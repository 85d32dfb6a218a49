"""
The field planner: straight lanes a farm machine would drive, cut into sorties the battery allows.

Every row (or column) of free cells is split by the obstacles into lane segments (on a field read from geodata the
grid is already turned along the field's long axis). The planner drives them like a boustrophedon: from the end of a
lane to the nearest end of a lane not yet driven (usually the next lane over, one or two moves away: a U-turn), and
drives it to its other end. That battery-free covering walk is then cut into sorties by the sortie program
(:class:`~sb3_ecpp.planners.sorties.Recut`, the cells in the same order, each charger detour where it costs least),
so every sortie keeps the reserve. Lanes along the rows and along the columns are both planned and the shorter route
is kept.

Where the battery binds, the order of the lanes matters more than the U-turns: far lanes cost a transit each way.
On fields of up to :data:`ROUTED_CELLS` cells the lanes are therefore also cut into pieces and routed into sorties
as a vehicle-routing problem (:func:`routed_lane_order`, PyVRP), each piece driven the way a boustrophedon drives
its lane (neighbouring lanes in opposite directions, so a sortie can go out along one lane and come back along the
next) and a turn priced; the sortie program cuts that order too, and the shorter walk is kept. Either is simulated
before it is driven.

It scales to fields of 10 ha at 1 m cells: nothing in it is quadratic in the cells (the lanes are hundreds, the
sortie program is compiled, the routing is bounded in pieces and seconds).
"""

from __future__ import annotations

import importlib.util
from typing import List, Optional, Sequence, Tuple

import numpy as np
from numba import njit

from sb3_ecpp.envs.grid import Cell, bfs_distances
from sb3_ecpp.extras import require
from sb3_ecpp.planners.base import View, WalkPlanner
from sb3_ecpp.planners.grid_paths import breadth_first, shortest_path
from sb3_ecpp.planners.sorties import Recut, charger_fields_of
from sb3_ecpp.planners.walks import InfeasibleMapError, moves_per_charge, simulate_walk

#: A lane segment: (line, first, last) -- the row (or column) and the first and last cell along it.
Segment = Tuple[int, int, int]

#: The most cells to cover for which the field planner routes its lane pieces: beyond, the pieces grow too long
#: for one charge to reach and drive the far ones, and the lanes are cut into sorties as they are.
ROUTED_CELLS = 40_000

#: The routing's default seconds where PyVRP is installed: this many per cell to cover, at most
#: ``DEFAULT_ROUTING_TIME`` (see :class:`FieldPlanner`).
ROUTING_SECONDS_PER_CELL = 0.004
DEFAULT_ROUTING_TIME = 40.0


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


def walk_turns(walk: Sequence[Cell]) -> int:
    """The 90-degree heading changes of a walk, a reversal counting two (as the env counts ``info["turns"]``)."""
    steps = np.diff(np.asarray(walk, dtype=np.int64).reshape(-1, 2), axis=0)
    if len(steps) < 2:
        return 0
    before, after = steps[:-1], steps[1:]
    same = (before == after).all(axis=1)
    reverse = (before == -after).all(axis=1)
    return int((~same & ~reverse).sum() + 2 * reverse.sum())


def lane_pieces(segments: np.ndarray, piece_length) -> np.ndarray:
    """
    Each ``(line, first, last)`` segment cut into pieces of at most ``piece_length`` cells (one number, or one per
    segment), as equal as may be.
    """
    pieces = []
    limits = np.broadcast_to(np.asarray(piece_length, dtype=np.int64), (len(segments),))
    for (line, first, last), limit in zip(segments, limits):
        n = int(last - first + 1)
        k = -(-n // int(limit))
        bounds = first + (np.arange(k + 1) * n) // k
        pieces += [(int(line), int(bounds[i]), int(bounds[i + 1] - 1)) for i in range(k)]
    return np.array(pieces, dtype=np.int64).reshape(-1, 3)


@njit(cache=True)
def _point_distances(free, n_cols, points, limit):  # pragma: no cover - compiled
    """Path distances between the flat cells ``points`` over ``free``; -1 where farther than ``limit`` or cut off."""
    n_cells = free.shape[0]
    out = np.full((points.shape[0], points.shape[0]), -1, dtype=np.int64)
    dist = np.full(n_cells, -1, dtype=np.int64)
    queue = np.empty(n_cells, dtype=np.int64)
    for i in range(points.shape[0]):
        dist[:] = -1
        breadth_first(free, n_cols, points[i], limit, -1, dist, queue)
        for j in range(points.shape[0]):
            out[i, j] = dist[points[j]]
    return out


def lane_tasks(pieces: np.ndarray) -> Tuple[List[List[Cell]], List[List[int]]]:
    """
    The ways to drive the lane pieces ``(line, first, last)``: each the way a boustrophedon drives its line (even
    lines towards higher indices, odd lines back).

    One way per piece, rather than a choice of two, halves the routing problem's clients, so the search gets much
    further in the same seconds; neighbouring lanes still run in opposite directions, which is what a sortie that
    goes out along one lane and back along the next needs.

    :return: the tasks (cells in driving order) and the groups of tasks of which exactly one is driven (one task
        each)
    """
    tasks: List[List[Cell]] = []
    for line, first, last in pieces:
        forward = [(int(line), c) for c in range(int(first), int(last) + 1)]
        tasks.append(forward if line % 2 == 0 else forward[::-1])
    return tasks, [[i] for i in range(len(tasks))]


def _tasks_in_walk_order(tasks: List[List[Cell]], groups: List[List[int]], walk: Sequence[Cell]) -> List[int]:
    """Of each group, the task that drives its piece the way ``walk`` first reaches its ends, in that order."""
    first_seen = {}
    for i, cell in enumerate(walk):
        first_seen.setdefault(cell, i)
    chosen = []
    for group in groups:
        ways = [tasks[t] for t in group]
        a, b = first_seen.get(ways[0][0], len(walk)), first_seen.get(ways[0][-1], len(walk))
        chosen.append((min(a, b), group[0] if a <= b or len(group) == 1 else group[1]))
    return [task for _, task in sorted(chosen)]


def routed_lane_order(free: np.ndarray, to_cover: np.ndarray, chargers: np.ndarray, start: Cell, moves: int,
                      transpose: bool = False, piece_length: Optional[int] = None, time_limit: float = 10.0,
                      turn_weight: int = 2, seed: int = 0, walk: Optional[Sequence[Cell]] = None,
                      max_iterations: Optional[int] = None) -> Optional[List[Cell]]:
    """
    The lanes of ``to_cover`` cut into pieces and routed into sorties as a vehicle-routing problem: the chargers are
    depots, each piece is a client driven its lane's way (:func:`lane_tasks`), a route is at most ``moves`` long
    from a charger to a charger, and a turn between two tasks (anything but driving on along the same lane) costs
    ``turn_weight`` moves per 90-degree turn in the objective, not in the battery
    (:func:`~sb3_ecpp.planners.sortie_routing.route_sorties`, PyVRP).

    :param start: the robot's cell, a charger
    :param transpose: lanes along the columns instead of the rows
    :param piece_length: the most cells of a piece (default: per lane segment, a quarter of what a sortie from the
        nearest charger has left after the way out to the segment's farthest cell and back --
        ``(moves - 2 * farthest way home) / 4`` -- and at least a tenth of a charge: long pieces where the chargers
        are near, shorter ones far from them, so that a sortie fills its charge with a few of them)
    :param time_limit: seconds for PyVRP
    :param walk: a covering walk of these lanes (:func:`lane_walk`'s) whose order of the pieces, split into
        sorties, the search starts from
    :param max_iterations: PyVRP's iterations at most, besides the time limit (see
        :func:`~sb3_ecpp.planners.sortie_routing.route_sorties`)
    :return: the cells to cover in the order the routes drive them (``start`` first), for the sortie program to cut;
        None when PyVRP found no feasible routes
    """
    from sb3_ecpp.planners.sortie_routing import charger_sequence, route_sorties, split_into_closed_routes

    grid, cover, charger_grid = (free.T, to_cover.T, chargers.T) if transpose else (free, to_cover, chargers)
    here = (start[1], start[0]) if transpose else start
    segments = np.array(lane_segments(cover), dtype=np.int64).reshape(-1, 3)
    if piece_length is None:
        home = bfs_distances(grid, [tuple(int(v) for v in c) for c in np.argwhere(charger_grid & grid)])
        farthest = np.array([home[line, first:last + 1].max() for line, first, last in segments], dtype=np.int64)
        piece_length = np.maximum(max(4, moves // 10), (moves - 2 * farthest) // 4)
    pieces = lane_pieces(segments, piece_length)
    tasks, groups = lane_tasks(pieces)
    charger_cells = [tuple(int(v) for v in c) for c in np.argwhere(charger_grid & grid)]
    m, n = len(charger_cells), len(tasks)
    n_cols = grid.shape[1]
    # points: the chargers, then each task's first cell, then each task's last cell
    cells = charger_cells + [t[0] for t in tasks] + [t[-1] for t in tasks]
    points = np.array([r * n_cols + c for r, c in cells], dtype=np.int64)
    between = _point_distances(np.ascontiguousarray(grid, dtype=np.bool_).ravel(), n_cols, points, moves)
    entry = np.concatenate([np.arange(m), m + np.arange(n)])
    leave = np.concatenate([np.arange(m), m + n + np.arange(n)])
    service = np.array([0] * m + [len(t) - 1 for t in tasks], dtype=np.int64)
    gap = between[np.ix_(leave, entry)]
    distance = np.where(gap < 0, 10**7, gap + service[None, :])
    np.fill_diagonal(distance, 0)
    # driving on: the next task starts one cell further along the heading the last one ended on
    def heading(a: Cell, b: Cell) -> Tuple[int, int]:
        return b[0] - a[0], b[1] - a[1]
    out_heading = [heading(t[-2], t[-1]) if len(t) > 1 else None for t in tasks]
    in_heading = [heading(t[0], t[1]) if len(t) > 1 else None for t in tasks]
    penalty = np.full((m + n, m + n), 2 * turn_weight, dtype=np.int64)
    penalty[:m, :] = 0
    penalty[:, :m] = 0
    for u, task in enumerate(tasks):
        if out_heading[u] is None:
            continue
        ahead = (task[-1][0] + out_heading[u][0], task[-1][1] + out_heading[u][1])
        for v, other in enumerate(tasks):
            if other[0] == ahead and in_heading[v] in (None, out_heading[u]):
                penalty[m + u, m + v] = 0
    np.fill_diagonal(penalty, 0)
    robot = charger_cells.index(here)
    initial = None
    if walk is not None:
        sequence = _tasks_in_walk_order(tasks, groups, [(c, r) for r, c in walk] if transpose else walk)
        initial = split_into_closed_routes(sequence, distance, m, moves)
    routes = route_sorties(distance, m, moves, time_limit, seed, links=True, first=robot, groups=groups,
                           penalty=penalty, initial=initial, max_iterations=max_iterations)
    if routes is None:
        return None
    closed: dict = {}
    links = {}
    for a, b, visits in routes:
        if a != b:
            links[a] = visits
        elif visits:
            closed.setdefault(a, []).append(visits)
    chain = []
    for charger in charger_sequence(distance[:m, :m], moves, robot):
        chain += closed.pop(charger, [])
        if charger in links:
            chain.append(links[charger])
    chain += [visits for left in closed.values() for visits in left]
    order: List[Cell] = [here] + [cell for visits in chain for task in visits for cell in tasks[task]]
    return [(c, r) for r, c in order] if transpose else order


class FieldPlanner(WalkPlanner):
    """
    Straight lanes, U-turns between neighbouring lanes, and sorties cut where the battery needs them: the route a
    farm machine drives, for fields of up to about 10 ha at 1 m cells (see the module's docstring).

    :param env: the env (as every planner)
    :param direction: ``"auto"`` (lanes along the rows and along the columns both planned, the shorter route
        kept), ``"rows"`` or ``"columns"``
    :param routing_time: seconds for routing the lane pieces into sorties with PyVRP (:func:`routed_lane_order`)
        at a mission's start on a charger, on fields of up to :data:`ROUTED_CELLS` cells to cover; the routed walk
        is kept where it is shorter. ``None`` (default): where PyVRP is installed (``pip install "sb3-ecpp[tour]"``),
        4 ms per cell to cover up to :data:`DEFAULT_ROUTING_TIME`, else none; 0: no routing
    :param turn_weight: what one 90-degree turn costs in moves in the routing's objective and in choosing between
        the routed and the plain lanes (not in the battery)
    :param energy_aware: cut the walk into sorties (False: one battery-free walk, the unsafe baseline)
    :raises InfeasibleMapError: at an episode start, on a field the reserve makes infeasible
    """

    def __init__(self, env=None, direction: str = "auto", routing_time: Optional[float] = None, turn_weight: int = 2,
                 energy_aware: bool = True, seed: Optional[int] = None, **kwargs) -> None:
        if direction not in ("auto", "rows", "columns"):
            raise ValueError(f"direction must be 'auto', 'rows' or 'columns', got {direction!r}")
        if routing_time is None and importlib.util.find_spec("pyvrp") is None:
            routing_time = 0.0
        if routing_time is not None and not (np.isfinite(routing_time) and routing_time >= 0):
            raise ValueError(f"routing_time must be >= 0 seconds, got {routing_time}")
        if int(turn_weight) != turn_weight or turn_weight < 0:
            raise ValueError(f"turn_weight must be a whole number of moves >= 0, got {turn_weight}")
        if routing_time is None or routing_time > 0:
            require("pyvrp", "tour", "routing the field planner's lanes (routing_time > 0)")
        super().__init__(env, energy_aware=energy_aware, seed=seed, **kwargs)
        self.direction = direction
        self.routing_time = None if routing_time is None else float(routing_time)
        self.turn_weight = int(turn_weight)

    def __repr__(self) -> str:
        return (f"FieldPlanner(direction={self.direction!r}, routing_time={self.routing_time}, "
                f"turn_weight={self.turn_weight}, energy_aware={self.energy_aware})")

    def on_recharged(self, plan, view: View) -> None:
        """The walk planned at the start already holds every recharge: keep following it (a robot found off it
        plans again, as every walk planner does)."""

    def walk_cost(self, walk: List[Cell]) -> int:
        """A walk's moves plus its turns priced at ``turn_weight`` moves each."""
        return len(walk) - 1 + self.turn_weight * walk_turns(walk)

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
        best = int(np.argmin([c.length for c in cuts]))
        cut = cuts[best]
        lanes = to_cover & reachable
        n_lanes = int(lanes.sum())
        seconds = (min(DEFAULT_ROUTING_TIME, ROUTING_SECONDS_PER_CELL * n_lanes) if self.routing_time is None
                   else self.routing_time)
        walk = cut.walk()
        if seconds > 0 and view.chargers[view.position] and start_moves == 0 and 1 < n_lanes <= ROUTED_CELLS:
            order = routed_lane_order(view.free, lanes, view.chargers, view.position, moves, self.directions()[best],
                                      time_limit=seconds, turn_weight=self.turn_weight,
                                      seed=0 if self.seed is None else self.seed, walk=walks[best])
            if order is not None:  # kept where its moves and priced turns cost less
                routed = Recut(order, view.free, view.chargers, view.covered, moves, start_moves, fields,
                               battery_free=True, adjacent=False).walk()
                if self.walk_cost(routed) < self.walk_cost(walk):
                    walk = routed
        check = simulate_walk(walk, view.free, view.chargers, view.covered, moves, start_moves)
        if check["violations"] or not check["complete"] or not check["adjacent"]:
            raise InfeasibleMapError(f"the field planner's walk failed its own check ({check}); please report it")
        return walk
