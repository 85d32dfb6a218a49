"""
Safe sorties: the shortest energy-safe walk that visits given cells in a given order.

The env's safety rule is the same as "every stretch of moves between two charger visits has at most ``L``
moves, and the walk ends on a charger" (see :mod:`sb3_ecpp.planners.tour`). Given a visit order, a dynamic
program over the moves used since the last charge decides, between each two consecutive cells, whether to go
straight or through chargers (one charger, or a chain of chargers one battery apart), at the least added length.

:func:`split_order` is the program on plain arrays (what it needs to know about the order); :func:`shorten_walk`
applies it to any walk on a grid, which is how a walk that takes its charger detours where its battery forces
it (greedy's, the learned planner's) gets them where they cost least. It needs path distances from the chargers
and between consecutive cells only, so it runs on fields far too large for all-pairs distances.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from sb3_ecpp.envs.grid import Cell, bfs_distances, descend

INF = np.iinfo(np.int64).max // 4


@dataclass
class OrderCosts:
    """What the dynamic program needs to know about a visit order of ``n`` cells and ``m`` chargers."""

    leg: np.ndarray  # (n - 1,) path distance from each cell of the order to the next
    to_charger: np.ndarray  # (n, m) path distance from each cell of the order to each charger
    is_charger: np.ndarray  # (n,) whether the cell is a charger
    hop: np.ndarray  # (m, m) shortest chain from charger to charger over legs of at most L moves (INF: none)
    moves: int  # L
    start_moves: int  # moves used since the last charge at the first cell

    @property
    def home(self) -> np.ndarray:
        """(n,) distance of each cell to the nearest charger."""
        return self.to_charger.min(axis=1) if self.to_charger.shape[1] else np.full(len(self.is_charger), INF)


@dataclass
class Split:
    """The sorties of one visit order: its length and, for each leg, the charger chain inserted (or none)."""

    length: int
    detours: List[Optional[Tuple[int, int]]]  # per leg i -> i+1: (first, last) charger index of the chain


def charger_hops(charger_distance: np.ndarray, moves: int) -> np.ndarray:
    """:attr:`OrderCosts.hop` from the chargers' path distances: Floyd-Warshall over legs one battery long."""
    hop = np.where(charger_distance <= moves, charger_distance, INF).astype(np.int64)
    for k in range(len(hop)):
        hop = np.minimum(hop, hop[:, k : k + 1] + hop[k : k + 1, :])
    return hop


def split_order(costs: OrderCosts) -> Optional[Split]:
    """
    The shortest safe walk through the order's cells in turn, ending on the nearest charger; None if no safe
    walk follows this order. The state is ``k``, the moves used since the last charge; arriving on a charger
    resets it, and a state is kept only while ``k + D(cell) <= L`` (the way home still fits).
    """
    L, home, hop = costs.moves, costs.home, costs.hop
    n_chargers = costs.to_charger.shape[1]
    ks = np.arange(L + 1)
    cost = np.full(L + 1, INF, dtype=np.int64)  # cost[k]: shortest walk so far that has used k moves of charge
    k0 = 0 if costs.is_charger[0] else costs.start_moves
    if k0 + home[0] > L:
        return None
    cost[k0] = 0
    steps: List[Tuple[np.ndarray, np.ndarray]] = []  # per leg: previous state, and chain (c1 * m + c2) or -1
    for i, d in enumerate(costs.leg.tolist()):
        new = np.full(L + 1, INF, dtype=np.int64)
        prev = np.full(L + 1, -1, dtype=np.int64)
        chain = np.full(L + 1, -1, dtype=np.int64)
        if d <= L:  # straight: k -> k + d
            src = ks[: L + 1 - d]
            new[src + d] = np.where(cost[src] < INF, cost[src] + d, INF)
            prev[src + d] = src
        if n_chargers:  # through chargers: a first charger c1 with k + d(a, c1) <= L, a chain to c2, then to b
            prefix = np.minimum.accumulate(cost)
            prefix_arg = np.maximum.accumulate(np.where(cost == prefix, ks, 0))
            to_first = costs.to_charger[i]
            budget = np.clip(L - to_first, 0, L)
            reach = np.where((to_first <= L) & (prefix[budget] < INF), prefix[budget] + to_first, INF)
            through = reach[:, None] + hop  # (c1, c2)
            c1_best = through.argmin(axis=0)
            at_c2 = through[c1_best, np.arange(n_chargers)]
            onward = costs.to_charger[i + 1]
            for c2 in np.flatnonzero((at_c2 < INF) & (onward <= L)):
                k_new, total = int(onward[c2]), int(at_c2[c2] + onward[c2])
                if total < new[k_new]:
                    new[k_new], prev[k_new] = total, prefix_arg[budget[c1_best[c2]]]
                    chain[k_new] = c1_best[c2] * n_chargers + c2
        if costs.is_charger[i + 1]:  # arriving on a charger refills: every state becomes k = 0
            j = int(new.argmin())
            value, before, through_chain = new[j], prev[j], chain[j]
            new, prev, chain = (np.full(L + 1, INF, dtype=np.int64), np.full(L + 1, -1, dtype=np.int64),
                                np.full(L + 1, -1, dtype=np.int64))
            new[0], prev[0], chain[0] = value, before, through_chain
        new[ks + home[i + 1] > L] = INF  # the way home must still fit
        steps.append((prev, chain))
        cost = new
    if cost.min() >= INF:
        return None
    k = int(cost.argmin())
    length = int(cost[k] + home[-1])
    detours: List[Optional[Tuple[int, int]]] = []
    for prev, chain in reversed(steps):
        code = int(chain[k])
        detours.append(None if code < 0 else (code // n_chargers, code % n_chargers))
        k = int(prev[k])
    detours.reverse()
    return Split(length, detours)


def charger_chain(charger_distance: np.ndarray, moves: int, first: int, last: int) -> List[int]:
    """The chargers (indices) from ``first`` to ``last`` over legs of at most ``moves``, fewest moves in all."""
    best = {first: 0}
    before: Dict[int, int] = {}
    todo = {first}
    while todo:  # Dijkstra on a handful of chargers
        u = min(todo, key=best.__getitem__)
        todo.discard(u)
        for v in range(len(charger_distance)):
            leg = int(charger_distance[u, v])
            if v != u and leg <= moves and best[u] + leg < best.get(v, INF):
                best[v], before[v] = best[u] + leg, u
                todo.add(v)
    chain = [last]
    while chain[-1] != first:
        chain.append(before[chain[-1]])
    return chain[::-1]


def first_visits(walk: Sequence[Cell], covered: np.ndarray) -> List[int]:
    """Indices into ``walk``: its start, then each cell not in ``covered`` where the walk first reaches it."""
    seen = covered.copy()
    seen[walk[0]] = True
    indices = [0]
    for i, cell in enumerate(walk):
        if not seen[cell]:
            seen[cell] = True
            indices.append(i)
    return indices


def shorten_walk(walk: Sequence[Cell], free: np.ndarray, chargers: np.ndarray, covered: np.ndarray, moves: int,
                 start_moves: int = 0) -> List[Cell]:
    """
    The shortest safe walk that covers the cells in the order ``walk`` first covers them, with its charger
    detours where they cost least (never longer than the safe walk given: the program can take the same legs).

    :param walk: cells from the robot's position on, one move apart, covering every free cell
    :param free: bool grid of free cells
    :param chargers: bool grid of chargers
    :param covered: bool grid of the cells covered before the walk
    :param moves: ``L``, the most moves between two charger visits
    :param start_moves: moves used since the last charge at the start
    :return: the new walk (start included), or ``walk`` itself when nothing shorter follows the same order
    """
    charger_cells = [tuple(int(v) for v in c) for c in np.argwhere(chargers & free)]
    fields = np.stack([bfs_distances(free, [c]) for c in charger_cells])  # (m, rows, cols)
    walk = [tuple(c) for c in walk]
    indices = first_visits(walk, covered)
    order = [walk[i] for i in indices]
    rows, cols = np.array([c[0] for c in order]), np.array([c[1] for c in order])
    stretch = np.diff(indices)  # the walk's own way between two first visits bounds the leg: search no further
    leg = np.empty(len(order) - 1, dtype=np.int64)
    for i, (a, b) in enumerate(zip(order[:-1], order[1:])):
        adjacent = abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1
        leg[i] = 1 if adjacent else bfs_distances(free, [b], max_distance=int(stretch[i]))[a]
    charger_distance = fields[:, [c[0] for c in charger_cells], [c[1] for c in charger_cells]].astype(np.int64)
    costs = OrderCosts(leg, fields[:, rows, cols].T.astype(np.int64), chargers[rows, cols],
                       charger_hops(charger_distance, moves), moves, start_moves)
    split = split_order(costs)
    if split is None or split.length >= len(walk) - 1:
        return walk
    out: List[Cell] = [order[0]]
    for i, ((a, b), detour) in enumerate(zip(zip(order[:-1], order[1:]), split.detours)):
        if detour is not None:
            for c in charger_chain(charger_distance, moves, *detour):
                out += descend(free, fields[c], out[-1])
            last = detour[1]
            out += _reversed_descent(free, fields[last], b)
        elif abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1:
            out.append(b)
        else:
            out += descend(free, bfs_distances(free, [b], max_distance=int(leg[i])), out[-1])
    out += descend(free, fields.min(axis=0), out[-1])
    return out


def _reversed_descent(free: np.ndarray, field: np.ndarray, goal: Cell) -> List[Cell]:
    """The cells after the field's source up to ``goal``: a shortest path from the source, read backwards."""
    down = descend(free, field, goal)  # goal's successors down to the source
    return (list(reversed(down[:-1])) + [goal]) if down else []
