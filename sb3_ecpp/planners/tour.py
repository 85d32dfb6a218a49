"""
Near-optimal energy-safe covering walks, and the planner that follows them.

The safety rule of the env (``e >= eta * D(p) + e_min`` after every step, refill on chargers) is the same as
"every stretch of moves between two charger visits has at most ``L = floor((E_max - e_min) / eta)`` moves, and
the walk ends on a charger": with ``k`` moves since the last charge, ``k + D(p)`` never decreases along a walk
(``D`` changes by at most one per move), and it equals ``k`` on the charger that ends the stretch. So a plan is:

1. **The covering walk**: the shortest walk from the robot through every uncovered cell to a charger, with the
   battery ignored, as a shortest Hamiltonian path over the cells' path distances, solved by LKH
   (Helsgaun's Lin-Kernighan heuristic, through ``elkai``). Where the battery is very tight a walk made
   for no battery cuts badly, so the order in which the greedy planner first visits the cells is cut too,
   and the shorter kept: the tour is never longer than greedy's walk.
2. **Safe sorties**: a dynamic program over that visit order, with the moves since the last charge as its
   state, inserts charger detours (one charger, or a chain of chargers one battery apart) between consecutive
   cells where the battery needs them, at the least added length.
3. **Routed sorties** (``setting="quality"``, or ``routing_time`` in the fast setting): from a mission's start, the
   sorties as a multi-depot vehicle-routing problem (chargers as depots, each route at most ``L``), solved by
   PyVRP (:mod:`sb3_ecpp.planners.sortie_routing`), chained into one covering order and cut again; kept where
   shorter. Where the battery binds hard, sorties are petals from the chargers, and a walk made for no battery
   cuts into far more moves than they need.
4. **Polishing** (``setting="quality"``): restarts of LKH on relabelled cells, each cut into sorties, keeping
   the shortest, within what ``time_limit`` leaves.

Every walk is re-simulated under the env's rules (:func:`simulate_walk`) before it is used.
:func:`lower_bound` is what can be proved about any covering walk: ``cells - 1`` and a chessboard-parity bound.
"""

from __future__ import annotations

import importlib.util
import os
import time
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from sb3_ecpp.envs.grid import MOVES, Cell, GridMap, bfs_distances, descend
from sb3_ecpp.extras import require
from sb3_ecpp.planners.base import View, WalkPlanner
from sb3_ecpp.planners.walks import InfeasibleMapError, check_coverable, moves_per_charge, simulate_walk
from sb3_ecpp.planners.sorties import INF as _INF
from sb3_ecpp.planners.sorties import OrderCosts, Split, charger_chain, charger_hops, split_order

#: The two time budgets of :class:`TourPlanner`: the covering walk cut into sorties, or that polished.
SETTINGS = ("fast", "quality")


def all_pairs_distances(free: np.ndarray, sources: Sequence[Cell]) -> np.ndarray:
    """
    Path distances from each source to every cell, by breadth-first search on all sources at once.

    :return: int array (len(sources), n_rows, n_cols), -1 where a cell cannot be reached
    """
    n = len(sources)
    dist = np.full((n, *free.shape), -1, dtype=np.int32)
    frontier = np.zeros((n, *free.shape), dtype=bool)
    rows, cols = np.array([s[0] for s in sources]), np.array([s[1] for s in sources])
    frontier[np.arange(n), rows, cols] = True
    seen = frontier.copy()
    d = 0
    while frontier.any():
        dist[frontier] = d
        grown = np.zeros_like(frontier)
        grown[:, 1:, :] |= frontier[:, :-1, :]
        grown[:, :-1, :] |= frontier[:, 1:, :]
        grown[:, :, 1:] |= frontier[:, :, :-1]
        grown[:, :, :-1] |= frontier[:, :, 1:]
        frontier = grown & free[None] & ~seen
        seen |= frontier
        d += 1
    return dist


@dataclass
class Problem:
    """A covering problem in node indices: node 0 is the robot, then the cells to cover, then the chargers."""

    cells: List[Cell]  # every node's cell
    n_targets: int  # nodes 1..n_targets are the cells to cover
    distance: np.ndarray  # (nodes, nodes) path distances
    charger_nodes: np.ndarray  # indices of the charger nodes (targets that are chargers included)
    home: np.ndarray  # (nodes,) distance to the nearest charger
    is_charger: np.ndarray  # (nodes,) bool
    hop: np.ndarray  # (chargers, chargers) shortest chain of charger-to-charger legs of at most L moves
    moves: int  # L
    start_moves: int  # moves since the last charge at the start (L minus what the battery has left)
    fields: np.ndarray  # (nodes, n_rows, n_cols) path distance of every cell from each node
    node_of: Dict[Cell, int]  # the node of each cell that is one


class FieldTooLargeError(ValueError):
    """The tour planner would need more memory than the machine has free (the message says which planner scales)."""


def available_memory() -> Optional[int]:
    """Bytes of memory free for a new allocation (Linux's MemAvailable; None where it cannot be read)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def problem_memory(n_nodes: int, grid_cells: int) -> int:
    """Bytes the tour planner's all-pairs path distances take: each node's distance field over the grid while the
    searches grow (int32 plus three bool planes and their temporaries), the node-to-node matrix (int64), and that
    matrix again as the Python lists LKH (elkai) reads (about 40 bytes an entry)."""
    return n_nodes * grid_cells * 10 + n_nodes * n_nodes * (8 + 40)


def check_memory(n_nodes: int, shape: Tuple[int, int], available: Optional[int] = None) -> None:
    """
    Refuse a field whose distances would not fit in the memory that is free (half of it, leaving room for the
    rest of the process), before any is asked for.

    :raises FieldTooLargeError: naming the cells, the memory needed and free, and the planners that scale
    """
    available = available_memory() if available is None else available
    needed = problem_memory(n_nodes, shape[0] * shape[1])
    if available is not None and needed > available / 2:
        raise FieldTooLargeError(
            f"the tour planner would need about {needed / 2**30:.1f} GiB for {n_nodes - 1} cells to cover on a "
            f"{shape[0]} x {shape[1]} grid (all-pairs path distances), and {available / 2**30:.1f} GiB are free: "
            f"plan this field with the greedy or the learned planner (--planner greedy / learned), which scale, or "
            f"with larger cells (--cell-size)")


def build_problem(free: np.ndarray, chargers: np.ndarray, start: Cell, covered: np.ndarray, moves: int,
                  start_moves: int) -> Problem:
    """The nodes, distances and charger chains of covering every uncovered free cell from ``start``.

    :raises FieldTooLargeError: when the distances would not fit in the memory that is free"""
    targets = [tuple(int(v) for v in c) for c in np.argwhere(free & ~covered) if tuple(c) != tuple(start)]
    extra = [tuple(int(v) for v in c) for c in np.argwhere(chargers & free) if tuple(c) not in set(targets)]
    cells: List[Cell] = [tuple(start)] + targets + [c for c in extra if c != tuple(start)]  # type: ignore[list-item]
    check_memory(len(cells), free.shape)
    fields = all_pairs_distances(free, cells)
    rows, cols = np.array([c[0] for c in cells]), np.array([c[1] for c in cells])
    distance = fields[:, rows, cols].astype(np.int64)
    is_charger = chargers[rows, cols]
    charger_nodes = np.flatnonzero(is_charger)
    home = distance[:, charger_nodes].min(axis=1) if len(charger_nodes) else np.full(len(cells), _INF)
    hop = charger_hops(distance[np.ix_(charger_nodes, charger_nodes)], moves)
    return Problem(cells, len(targets), distance, charger_nodes, home, is_charger, hop, moves, start_moves, fields,
                   {cell: i for i, cell in enumerate(cells)})


def out_of_reach(problem: Problem) -> List[Cell]:
    """Cells to cover that no sortie can visit and leave (``2 * D(c) > L``), or that no charger reaches."""
    nodes = np.arange(1, problem.n_targets + 1)
    bad = nodes[(problem.home[nodes] < 0) | (2 * problem.home[nodes] > problem.moves)]
    return [problem.cells[i] for i in bad]


# ---------------------------------------------------------------------- 1. the covering walk
def _lkh_tour(elkai, matrix: np.ndarray, runs: int, seconds: Optional[float]) -> List[int]:
    """
    LKH's closed tour (0-based, without the return) over the symmetric integer ``matrix``, through elkai.

    With ``seconds``, LKH's own ``TIME_LIMIT`` bounds each run: elkai's public ``solve_tsp`` sets only ``RUNS``, so
    the parameters and the problem, written as it writes them, go to the solver entry point it wraps.
    """
    if seconds is None:
        return elkai.DistanceMatrix(matrix.tolist()).solve_tsp(runs=runs)[:-1]
    from elkai import _elkai

    params = f"RUNS = {runs}\nTIME_LIMIT = {max(seconds, 0.01):.3f}\nPROBLEM_FILE = :stdin:\n"
    problem = (f"TYPE : TSP\nDIMENSION : {len(matrix)}\nEDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : FULL_MATRIX\n"
               "EDGE_WEIGHT_SECTION\n" + "\n".join(" ".join(map(str, row)) for row in matrix.tolist()) + "\n")
    return [int(i) - 1 for i in _elkai.solve_problem(params, problem)]


def covering_order(problem: Problem, runs: int = 1, relabel: Optional[np.random.Generator] = None,
                   seconds: Optional[float] = None) -> List[int]:
    """
    A shortest Hamiltonian path over the targets from the robot, ending where the way to a charger is short.

    LKH solves a closed tour; a dummy node tied to the robot at cost 0 and to every other node at cost
    ``W + D(node)`` (``W`` larger than any walk) makes the cheapest tour the path from the robot through every
    target plus the way home from its last one. ``relabel`` shuffles the node order LKH sees, for restarts;
    ``seconds`` bounds LKH's search (None: LKH's default trials, which grow with the cells).
    """
    elkai = require("elkai", "tour", "the tour planner (its LKH solver)")  # only here: the package imports without it

    nodes = np.arange(problem.n_targets + 1)
    if problem.n_targets == 0:
        return [0]
    if problem.n_targets == 1:
        return [0, 1]
    perm = nodes.copy() if relabel is None else np.concatenate([[0], relabel.permutation(nodes[1:])])
    sub = problem.distance[np.ix_(perm, perm)]
    big = int(sub.max() + problem.home[perm].max() + 1) * (len(perm) + 1)
    n = len(perm)
    matrix = np.zeros((n + 1, n + 1), dtype=np.int64)
    matrix[:n, :n] = sub
    matrix[n, :n] = matrix[:n, n] = big + problem.home[perm]
    matrix[n, 0] = matrix[0, n] = 0
    tour = _lkh_tour(elkai, matrix, runs, seconds)
    cut = tour.index(n)
    path = tour[cut + 1 :] + tour[:cut]
    if path[0] != 0:
        path = path[::-1]
    return [int(perm[i]) for i in path]


def greedy_order(problem: Problem, free: np.ndarray, chargers: np.ndarray, covered: np.ndarray) -> List[int]:
    """
    The order in which :class:`~sb3_ecpp.planners.greedy.GreedyPlanner` first visits the targets, from a replay
    of it in moves (a battery of ``L`` moves, no reserve: the same safety rule). Its split is never longer than
    greedy's own walk, so the tour planner starts no worse than greedy.
    """
    from sb3_ecpp.planners.greedy import GreedyPlanner  # greedy builds on the same base; imported where used

    L = problem.moves
    planner = GreedyPlanner(max_energy=float(L), energy_per_move=1.0, min_energy=0.0, observation_mode="energy")
    planes = np.zeros((5, *free.shape), dtype=np.float32)
    planes[0], planes[1], planes[3] = ~free, chargers, covered
    here = problem.cells[0]
    energy = L if chargers[here] else L - problem.start_moves
    planes[3][here] = 1.0
    order, seen = [0], {0}
    for step in range(20 * free.size):
        if len(seen) == problem.n_targets + 1:
            break
        planes[2].fill(0.0)
        planes[2][here] = 1.0
        planes[4].fill(energy / L)
        dr, dc = MOVES[int(planner.predict(planes, episode_start=np.array([step == 0]))[0])]
        nxt = (here[0] + dr, here[1] + dc)
        if not (0 <= nxt[0] < free.shape[0] and 0 <= nxt[1] < free.shape[1] and free[nxt]):
            break  # greedy never bumps; stop rather than loop
        here, energy = nxt, (L if chargers[nxt] else energy - 1)
        planes[3][here] = 1.0
        node = problem.node_of.get(here)
        if node is not None and node <= problem.n_targets and node not in seen:
            seen.add(node)
            order.append(node)
    return order


# ---------------------------------------------------------------------- 2. safe sorties
def split_into_sorties(problem: Problem, order: Sequence[int]) -> Optional[Split]:
    """
    The shortest safe walk that visits ``order`` (node indices) in turn (:func:`~sb3_ecpp.planners.sorties.
    split_order`); its detours name charger indices into ``problem.charger_nodes``. None if no safe walk
    follows this order.
    """
    order = np.asarray(order)
    costs = OrderCosts(problem.distance[order[:-1], order[1:]], problem.distance[np.ix_(order, problem.charger_nodes)],
                       problem.is_charger[order], problem.hop, problem.moves, problem.start_moves)
    return split_order(costs)


def expand_walk(problem: Problem, free: np.ndarray, order: Sequence[int], split: Split) -> List[Cell]:
    """The cells of the walk, start included: shortest paths between the order's cells and its chargers."""
    walk: List[Cell] = [problem.cells[order[0]]]
    legs = problem.distance[np.ix_(problem.charger_nodes, problem.charger_nodes)]
    for (a, b), detour in zip(zip(order[:-1], order[1:]), split.detours):
        chain = [] if detour is None else charger_chain(legs, problem.moves, *detour)
        for node in [int(problem.charger_nodes[c]) for c in chain] + [b]:
            walk += descend(free, problem.fields[node], walk[-1])
    chargers = [problem.cells[c] for c in problem.charger_nodes]
    walk += descend(free, bfs_distances(free, chargers), walk[-1])
    return walk


# ---------------------------------------------------------------------- lower bounds
def lower_bound(grid_map: GridMap, moves: Optional[int] = None) -> int:
    """
    A length no safe covering walk from the base can beat: the best of

    - ``cells - 1``: each move covers at most one new cell;
    - chessboard parity: moves alternate the colour of the cell, so a walk of ``T`` moves from a cell of colour
      ``A`` stands on ``A`` ``floor(T / 2) + 1`` times and on the other colour ``ceil(T / 2)`` times; both must
      hold every cell of that colour, and the walk ends on a charger, so on a charger's colour.
    - dead ends: a pendant path of ``m`` cells (a dead-end cell and the chain of two-neighbour cells leading to
      it) that holds neither the base nor the walk's last cell is left through the way in, ``m`` moves onto
      covered cells; the walk can end in at most one of them, on a charger there.
    - with ``moves`` (``L``, :func:`moves_per_charge`), the battery: see :func:`sortie_bound`.

    :param grid_map: the field
    :param moves: the most moves between two charger visits (None: the battery is ignored)
    :raises InfeasibleMapError: with ``moves``, on a field no safe walk covers (:func:`check_coverable`)
    """
    bound = max(_parity_bound(grid_map), _dead_end_bound(grid_map))
    if moves is None:
        return bound
    check_coverable(grid_map, moves)
    return max(bound, sortie_bound(grid_map, moves))


def sortie_bound(grid_map: GridMap, moves: int) -> int:
    """
    The battery's bound. Take the far cells ``R_t`` (``D(c) >= t``, ``D`` the path distance to the nearest
    charger). A stretch between two charger visits that reaches ``R_t`` needs at least ``t - 1`` moves onto
    nearer cells before it and ``t`` after it, so it lands on at most ``L - 2t + 1`` far cells: at least
    ``s = ceil(|R_t| / (L - 2t + 1))`` stretches reach ``R_t``, each with ``2t - 1`` moves onto nearer cells.
    A walk therefore has at least ``|R_t|`` moves onto far cells and ``max(s * (2t - 1), |near cells| - 1)``
    onto the others; the bound is the best ``t``.
    """
    free = grid_map.free
    distance = grid_map.return_distance[free]
    n_cells = int(free.sum())
    best = n_cells - 1
    for t in range(1, int(distance.max()) + 1):
        far = int((distance >= t).sum())
        room = moves - 2 * t + 1
        if room < 1:
            break  # a far cell out of the battery's reach: no safe walk at all (the tour planner says so)
        stretches = -(-far // room)
        best = max(best, far + max(stretches * (2 * t - 1), n_cells - far - 1))
    return best


def _dead_end_bound(grid_map: GridMap) -> int:
    free = grid_map.free
    n_rows, n_cols = free.shape
    degree = np.zeros(free.shape, dtype=int)
    degree[1:, :] += free[:-1, :]
    degree[:-1, :] += free[1:, :]
    degree[:, 1:] += free[:, :-1]
    degree[:, :-1] += free[:, 1:]
    degree[~free] = 0
    total, best_end = 0, 0
    for tip in map(tuple, np.argwhere(free & (degree == 1))):
        chain, here, before = [tip], tip, None
        while True:
            step = [(here[0] + dr, here[1] + dc) for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1))]
            nxt = [c for c in step if 0 <= c[0] < n_rows and 0 <= c[1] < n_cols and free[c] and c != before]
            if len(nxt) != 1 or degree[nxt[0]] != 2:
                break
            before, here = here, nxt[0]
            chain.append(here)
        if grid_map.base in chain or len(chain) * 2 > free.sum():
            continue
        total += len(chain)
        if any(grid_map.chargers[c] for c in chain):
            best_end = max(best_end, len(chain))
    return int(free.sum()) - 1 + total - best_end


def _parity_bound(grid_map: GridMap) -> int:
    free = grid_map.free
    n_cells = int(free.sum())
    rows, cols = np.indices(free.shape)
    colour = (rows + cols) % 2
    base_colour = colour[grid_map.base]
    same = int((free & (colour == base_colour)).sum())
    other = n_cells - same
    bound = n_cells - 1
    for T in range(bound, 4 * n_cells + 2):
        ends_on = base_colour if T % 2 == 0 else 1 - base_colour
        if T // 2 + 1 >= same and (T + 1) // 2 >= other and (grid_map.chargers & (colour == ends_on)).any():
            return max(bound, T)
    return bound


# ---------------------------------------------------------------------- planning
@dataclass
class TourPlan:
    """A verified walk and how it was found."""

    walk: List[Cell]  # start included
    length: int
    covering_length: int  # the covering walk's length with the battery ignored (LKH's objective)
    restarts: int
    planning_time_s: float


#: What the quality setting keeps of its time limit for what follows the routing (chaining, cutting, laying out
#: and checking the walk).
_LAYOUT_SECONDS = 1.0
#: The share of the quality setting's time limit its first LKH search may take.
_LKH_SHARE = 0.25
#: Seconds of LKH search for the fast setting's covering walk (its preprocessing comes on top): LKH's default
#: trials grow with the cells, and past a few hundred cells they find a walk little shorter than its first.
_FAST_LKH_SECONDS = 0.3


def plan_tour(free: np.ndarray, chargers: np.ndarray, start: Cell, covered: np.ndarray, moves: Optional[int],
              start_moves: int = 0, setting: str = "fast", time_limit: Optional[float] = None,
              seed: int = 0, routing_time: Optional[float] = None) -> TourPlan:
    """
    The shortest energy-safe covering walk this module can find from ``start``.

    :param free: bool grid of free cells
    :param chargers: bool grid of chargers
    :param start: the robot's cell
    :param covered: bool grid of the cells already covered
    :param moves: ``L``, the most moves between two charger visits (:func:`moves_per_charge`); None: no battery
    :param start_moves: moves already used since the last charge
    :param setting: ``"fast"`` (one covering walk, cut into sorties) or ``"quality"`` (its sorties routed and the
        walk polished until ``time_limit``)
    :param time_limit: seconds the quality setting may spend in all, routing included (default 30): its first LKH
        search gets at most a quarter of it, the routing what is left, and no restart of the polish begins that
        would likely end past it
    :param seed: seed of the restarts' relabelling (and of the routing search)
    :param routing_time: seconds for solving the sorties as a vehicle-routing problem
        (:mod:`sb3_ecpp.planners.sortie_routing`, PyVRP) when the robot starts on a charger with a full battery; its
        walk is kept where it is shorter (0: no routing). The search starts from Clarke and Wright's savings routes
        where they are much shorter than the covering walk's sorties, else from those (see
        :func:`~sb3_ecpp.planners.sortie_routing.solve_sorties`). It pays where the battery binds hard. None (the
        default): the quality setting routes with what its time limit leaves, the fast setting does not route
    :raises InfeasibleMapError: a cell out of the battery's reach
    """
    if setting not in SETTINGS:
        raise ValueError(f"setting must be one of {SETTINGS}, got {setting!r}")
    begin = time.perf_counter()
    deadline = begin + (30.0 if time_limit is None else float(time_limit)) if setting == "quality" else np.inf
    no_battery = moves is None
    if routing_time is None:  # PyVRP comes with LKH in the "tour" extra; without it the quality setting polishes
        routing_time = np.inf if setting == "quality" and importlib.util.find_spec("pyvrp") else 0.0
    problem = build_problem(free, chargers, start, covered, 10**9 if no_battery else moves, start_moves)
    far = out_of_reach(problem)
    if far:
        shown = ", ".join(str(c) for c in far[:10])
        raise InfeasibleMapError(
            f"{len(far)} cells cannot be covered safely with {moves} moves per charge: visiting one and getting back "
            f"to a charger takes more (e.g. {shown}); raise max_energy or add chargers"
        )
    lkh_began = time.perf_counter()
    # the covering order's search is bounded: on a few thousand cells LKH's default trials take minutes (and would
    # leave the quality setting's routing nothing)
    lkh_limit = _FAST_LKH_SECONDS if setting == "fast" else _LKH_SHARE * (deadline - lkh_began)
    order = covering_order(problem, seconds=lkh_limit)
    lkh_seconds = time.perf_counter() - lkh_began
    covering = int(problem.distance[order[:-1], order[1:]].sum() + problem.home[order[-1]])
    if no_battery:  # the walk so far never exceeds the covering walk: the DP needs no larger state
        problem.moves = covering
    split = split_into_sorties(problem, order)
    greedy = [] if no_battery else greedy_order(problem, free, chargers, covered)
    greedy_split = split_into_sorties(problem, greedy) if len(greedy) == problem.n_targets + 1 else None
    if greedy_split is not None and (split is None or greedy_split.length < split.length):
        order, split = greedy, greedy_split
    bound = 0
    if setting == "quality" or routing_time > 0:
        # from the mission's start a walk as long as the lower bound is optimal: nothing can shorten it
        at_start = bool(chargers[start]) and int(covered[free].sum()) <= int(covered[start])
        bound = lower_bound(GridMap(~free, chargers & free, start)) if at_start else 0
    if routing_time > 0 and not no_battery and (split is None or split.length > bound):
        from sb3_ecpp.planners.sortie_routing import chain_routes, solve_sorties

        seconds = min(routing_time, deadline - time.perf_counter() - _LAYOUT_SECONDS)
        routes = solve_sorties(problem, seconds, seed, start_from=order) if seconds > 0 else None
        if routes is not None:
            routed = chain_routes(problem, routes)
            routed_split = split_into_sorties(problem, routed)
            if routed_split is not None and (split is None or routed_split.length < split.length):
                order, split = routed, routed_split
    if split is None:
        raise InfeasibleMapError(f"no safe walk from {start} with {moves - start_moves} moves of charge left")
    restarts = 0
    if setting == "quality":
        order, split, restarts = polish(problem, order, split, deadline, np.random.default_rng(seed), bound,
                                        lkh_seconds)
    walk = expand_walk(problem, free, order, split)
    check = simulate_walk(walk, free, chargers, covered, problem.moves, start_moves)
    if not (check["violations"] == 0 and check["complete"] and check["ends_on_charger"] and check["adjacent"]):
        raise RuntimeError(f"the planned walk failed its own check {check}: a bug in sb3_ecpp.planners.tour")
    return TourPlan(walk, len(walk) - 1, covering, restarts, time.perf_counter() - begin)


def polish(problem: Problem, order: List[int], split: Split, deadline: float, rng: np.random.Generator,
           bound: int = 0, restart_seconds: float = 0.0) -> Tuple[List[int], Split, int]:
    """
    Restarts of LKH on relabelled cells, keeping the order whose split is shortest, until ``deadline`` (no restart
    begins that would end past it, judged by the last one's time, at first by ``restart_seconds``) or until a walk
    as short as ``bound``. Grid graphs have many covering walks of the same length; the restarts find the ones
    whose turns pass the chargers when the battery needs them.
    """
    best_order, best = order, split
    restarts, last = 0, restart_seconds
    while time.perf_counter() + last < deadline and best.length > bound:
        began = time.perf_counter()
        candidate = covering_order(problem, relabel=rng)
        restarts += 1
        found = split_into_sorties(problem, candidate)
        if found is not None and found.length < best.length:
            best_order, best = candidate, found
        last = time.perf_counter() - began
    return best_order, best, restarts


class TourPlanner(WalkPlanner):
    """
    Plan the whole walk at the episode start, verify it by simulation, and follow it: the near-optimal
    reference every results table reads paths against (see the module docstring for the method).

    ``setting="fast"`` takes about a tenth of a second on a 15 x 15 field; ``setting="quality"`` routes its
    sorties and polishes until ``time_limit``. Plans are kept per start state, so a fixed map is planned once however many
    episodes are run. The walk never needs the retreat rule; should the robot ever stand off the walk (a
    collision, a state the plan did not start from), the planner plans again from there.

    :param env: the env the planner acts on (see :class:`~sb3_ecpp.planners.base.Planner`)
    :param setting: ``"fast"`` or ``"quality"``
    :param time_limit: seconds of polishing per plan in the quality setting (default 30)
    :param energy_aware: plan safe sorties (False: the covering walk with the battery ignored)
    :param seed: seed of the quality setting's restarts
    :param routing_time: seconds for routing the sorties with PyVRP at a mission's start (see :func:`plan_tour`;
        0: no routing; None, the default: the quality setting routes within its time limit, the fast one does not)
    :param kwargs: the energy parameters and ``observation_mode`` of :class:`~sb3_ecpp.planners.base.Planner`
    :raises InfeasibleMapError: from ``predict`` at an episode start, when a cell is out of the battery's reach
    """

    def __init__(self, env=None, setting: str = "fast", time_limit: Optional[float] = None,
                 energy_aware: bool = True, seed: Optional[int] = None, routing_time: Optional[float] = None,
                 **kwargs) -> None:
        if setting not in SETTINGS:
            raise ValueError(f"setting must be one of {SETTINGS}, got {setting!r}")
        if time_limit is not None and not time_limit > 0:
            raise ValueError(f"time_limit must be > 0 seconds, got {time_limit}")
        super().__init__(env, energy_aware=energy_aware, seed=seed, **kwargs)
        if routing_time is not None and not (np.isfinite(routing_time) and routing_time >= 0):
            raise ValueError(f"routing_time must be >= 0 seconds, got {routing_time}")
        self.setting = setting
        self.time_limit = time_limit
        self.routing_time = None if routing_time is None else float(routing_time)
        self.last_plan: Optional[TourPlan] = None
        self._plan_cache: Dict[bytes, TourPlan] = {}

    def __repr__(self) -> str:
        return (f"TourPlanner(setting={self.setting!r}, energy_aware={self.energy_aware}, "
                f"routing_time={self.routing_time})")

    def moves_per_charge(self) -> Optional[int]:
        """``L`` of the env the planner is bound to (None when the battery is ignored)."""
        if not self.energy_aware:
            return None
        return moves_per_charge(self.max_energy, self.energy_per_move, self.min_energy)

    def plan(self, view: View) -> TourPlan:
        """The verified walk from the state in ``view`` (cached per state)."""
        L = self.moves_per_charge()
        start_moves = 0 if L is None else self.moves_used(view, L)
        key = (np.packbits(view.free).tobytes() + np.packbits(view.chargers).tobytes()
               + np.packbits(view.covered).tobytes() + bytes(str((view.position, start_moves)), "ascii"))
        found = self._plan_cache.get(key)
        if found is None:
            seed = 0 if self.seed is None else self.seed
            found = plan_tour(view.free, view.chargers, view.position, view.covered, L, start_moves,
                              self.setting, self.time_limit, seed, self.routing_time)
            self._plan_cache[key] = found
        self.last_plan = found
        return found

    def plan_walk(self, view: View) -> List[Cell]:
        return self.plan(view).walk
