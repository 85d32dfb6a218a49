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
from numba import njit

from sb3_ecpp.envs.grid import Cell, bfs_distances, descend
from sb3_ecpp.planners.grid_paths import grid_neighbours
from sb3_ecpp.planners.walks import InfeasibleMapError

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

    Only the front of the states is kept (a state is dropped when one with fewer moves used is shorter): a
    straight leg shifts every state alike, so the front stays a short list sorted by ``k`` with costs falling
    as ``k`` rises, and the best state a charger detour can start from is the last one whose ``k`` fits its
    first hop. Ties go as in a full table over ``k``: a detour starts from the most moves used among the
    shortest, the walk ends in the fewest. The program runs compiled (numba): it is the inner loop of every
    planner that re-cuts walks.
    """
    n_chargers = costs.to_charger.shape[1]
    if not n_chargers:
        return None
    length, detour_first, detour_last = _split_order(
        np.ascontiguousarray(costs.leg, dtype=np.int64), np.ascontiguousarray(costs.to_charger, dtype=np.int64),
        np.ascontiguousarray(costs.is_charger, dtype=np.bool_), np.ascontiguousarray(costs.hop, dtype=np.int64),
        int(costs.moves), int(costs.start_moves))
    if length < 0:
        return None
    detours: List[Optional[Tuple[int, int]]] = [
        None if first < 0 else (int(first), int(last)) for first, last in zip(detour_first.tolist(), detour_last.tolist())]
    return Split(int(length), detours)


@njit(cache=True)
def _split_order(legs, to_charger, is_charger, hop, L, start_moves):  # pragma: no cover - compiled
    """split_order's program on arrays: (length, first charger, last charger of each leg's chain, -1: none);
    length -1 when no safe walk follows the order."""
    n, m = to_charger.shape
    n_legs = legs.shape[0]
    detour_first = np.full(n_legs, -1, dtype=np.int64)
    detour_last = np.full(n_legs, -1, dtype=np.int64)
    home = np.empty(n, dtype=np.int64)
    for i in range(n):
        home[i] = to_charger[i].min()
    k0 = 0 if is_charger[0] else start_moves
    if k0 + home[0] > L:
        return -1, detour_first, detour_last
    # the nodes of the detours taken: (leg, chain code, node before), -1 ending a chain of nodes
    node_leg = np.empty(n_legs * m + 1, dtype=np.int64)
    node_code = np.empty(n_legs * m + 1, dtype=np.int64)
    node_prev = np.empty(n_legs * m + 1, dtype=np.int64)
    n_nodes = 0
    # the front: k rising, cost falling; capacity: every k in 0..L once, plus the arrivals
    size = L + 2 + m
    ks = np.empty(size, dtype=np.int64)
    values = np.empty(size, dtype=np.int64)
    nodes = np.empty(size, dtype=np.int64)
    new_k = np.empty(size, dtype=np.int64)
    new_v = np.empty(size, dtype=np.int64)
    new_node = np.empty(size, dtype=np.int64)
    reach_value = np.empty(m, dtype=np.int64)
    reach_index = np.empty(m, dtype=np.int64)
    ks[0], values[0], nodes[0] = k0, 0, -1
    n_front = 1
    for i in range(n_legs):
        d = legs[i]
        limit = L - home[i + 1]
        # through chargers: the best state whose k lets it reach c1 (the last k <= L - first[c1])
        for c1 in range(m):
            j = np.searchsorted(ks[:n_front], L - to_charger[i, c1], side="right") - 1
            if j >= 0:
                reach_value[c1], reach_index[c1] = values[j] + to_charger[i, c1], j
            else:
                reach_value[c1], reach_index[c1] = INF, -1
        n_new = 0
        for k in range(n_front):  # straight: every state moves d on
            if ks[k] + d <= limit:
                new_k[n_new], new_v[n_new], new_node[n_new] = ks[k] + d, values[k] + d, nodes[k]
                n_new += 1
        for c2 in range(m):
            if to_charger[i + 1, c2] > limit:
                continue
            total, c1_best = INF * 4, -1
            for c1 in range(m):  # the least total, the lowest c1 on ties (as min over (total, c1))
                value = reach_value[c1] + hop[c1, c2]
                if value < total:
                    total, c1_best = value, c1
            if total < INF:
                node_leg[n_nodes], node_code[n_nodes] = i, c1_best * m + c2
                node_prev[n_nodes] = nodes[reach_index[c1_best]]
                new_k[n_new], new_v[n_new], new_node[n_new] = to_charger[i + 1, c2], total + to_charger[i + 1, c2], n_nodes
                n_nodes += 1
                n_new += 1
        # stable insertion sort by (k, cost): the straight states before the arrivals on ties
        for a in range(1, n_new):
            key_k, key_v, key_node = new_k[a], new_v[a], new_node[a]
            b = a - 1
            while b >= 0 and (new_k[b] > key_k or (new_k[b] == key_k and new_v[b] > key_v)):
                new_k[b + 1], new_v[b + 1], new_node[b + 1] = new_k[b], new_v[b], new_node[b]
                b -= 1
            new_k[b + 1], new_v[b + 1], new_node[b + 1] = key_k, key_v, key_node
        if is_charger[i + 1] and n_new:  # arriving on a charger refills: the cheapest state, at k = 0
            best = 0
            for a in range(1, n_new):
                if new_v[a] < new_v[best]:
                    best = a
            new_k[0], new_v[0], new_node[0] = 0, new_v[best], new_node[best]
            n_new = 1
        n_front = 0
        for a in range(n_new):  # the front: no state is longer than one with fewer moves used
            if n_front == 0 or (new_v[a] <= values[n_front - 1] and new_k[a] != ks[n_front - 1]):
                ks[n_front], values[n_front], nodes[n_front] = new_k[a], new_v[a], new_node[a]
                n_front += 1
        if n_front == 0:
            return -1, detour_first, detour_last
    best = 0
    while values[best] != values[n_front - 1]:  # the shortest, with the fewest moves used
        best += 1
    node = nodes[best]
    while node >= 0:
        detour_first[node_leg[node]] = node_code[node] // m
        detour_last[node_leg[node]] = node_code[node] % m
        node = node_prev[node]
    return values[best] + home[n - 1], detour_first, detour_last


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
                 start_moves: int = 0, charger_fields: Optional[np.ndarray] = None,
                 battery_free: bool = False) -> List[Cell]:
    """
    The shortest safe walk that covers the cells in the order ``walk`` first covers them, with its charger
    detours where they cost least (never longer than the safe walk given: the program can take the same legs).

    :param walk: cells from the robot's position on, one move apart, covering every free cell
    :param free: bool grid of free cells
    :param chargers: bool grid of chargers
    :param covered: bool grid of the cells covered before the walk
    :param moves: ``L``, the most moves between two charger visits
    :param start_moves: moves used since the last charge at the start
    :param charger_fields: :func:`charger_fields_of` the field, when the caller re-cuts several walks on it
    :param battery_free: the walk given ignores the battery (a covering walk to cut into sorties, not a safe walk
        to shorten): the program's walk is taken even where it is longer
    :return: the new walk (start included), or ``walk`` itself when nothing shorter follows the same order
    :raises InfeasibleMapError: with ``battery_free``, when no safe walk covers the cells in that order
    """
    return Recut(walk, free, chargers, covered, moves, start_moves, charger_fields, battery_free).walk()


class Recut:
    """
    :func:`shorten_walk` in two steps: the constructor runs the sortie program (``length``: the new walk's
    moves), :meth:`walk` lays out the cells. A search that re-cuts many walks lays out only the one it keeps.
    The parameters are :func:`shorten_walk`'s; with ``adjacent=False``, ``walk`` is the cells to cover in order, not
    necessarily one move apart, and the ways between them are the program's to find (use it with ``battery_free``).
    """

    def __init__(self, walk: Sequence[Cell], free: np.ndarray, chargers: np.ndarray, covered: np.ndarray,
                 moves: int, start_moves: int = 0, charger_fields: Optional[np.ndarray] = None,
                 battery_free: bool = False, adjacent: bool = True) -> None:
        self.free, self.moves = free, moves
        charger_cells = [tuple(int(v) for v in c) for c in np.argwhere(chargers & free)]
        self.fields = charger_fields_of(free, chargers) if charger_fields is None else charger_fields
        self.given = [tuple(c) for c in walk]
        indices = first_visits(self.given, covered)
        self.order = [self.given[i] for i in indices]
        rows, cols = np.array([c[0] for c in self.order]), np.array([c[1] for c in self.order])
        if adjacent:  # the walk's own way between two first visits bounds the leg: search no further
            stretch = np.diff(indices)
        else:
            stretch = np.full(len(indices) - 1, free.size, dtype=np.int64)
        self.leg = _leg_lengths(np.ascontiguousarray(free, dtype=np.bool_).ravel(), free.shape[1],
                                rows * free.shape[1] + cols, stretch.astype(np.int64))
        self.charger_distance = self.fields[:, [c[0] for c in charger_cells],
                                            [c[1] for c in charger_cells]].astype(np.int64)
        costs = OrderCosts(self.leg, self.fields[:, rows, cols].T.astype(np.int64), chargers[rows, cols],
                           charger_hops(self.charger_distance, moves), moves, start_moves)
        split = split_order(costs)
        if battery_free:
            if split is None:
                raise InfeasibleMapError(f"no safe walk covers the cells in this order with {moves} moves per charge")
            self.split: Optional[Split] = split
        else:
            self.split = None if split is None or split.length >= len(self.given) - 1 else split
        #: moves of the walk :meth:`walk` returns
        self.length = len(self.given) - 1 if self.split is None else self.split.length

    def walk(self) -> List[Cell]:
        """The re-cut walk (start included), or the walk given when nothing shorter follows its order."""
        if self.split is None:
            return self.given
        free, fields, order = self.free, self.fields, self.order
        out: List[Cell] = [order[0]]
        for i, ((a, b), detour) in enumerate(zip(zip(order[:-1], order[1:]), self.split.detours)):
            if detour is not None:
                for c in charger_chain(self.charger_distance, self.moves, *detour):
                    out += descend(free, fields[c], out[-1])
                out += _reversed_descent(free, fields[detour[1]], b)
            elif abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1:
                out.append(b)
            else:
                out += descend(free, bfs_distances(free, [b], max_distance=int(self.leg[i])), out[-1])
        out += descend(free, fields.min(axis=0), out[-1])
        return out


def charger_fields_of(free: np.ndarray, chargers: np.ndarray) -> np.ndarray:
    """(m, rows, cols): the path distance of every cell from each charger, chargers in row-major order."""
    return np.stack([bfs_distances(free, [tuple(int(v) for v in c)]) for c in np.argwhere(chargers & free)])


@njit(cache=True)
def _leg_lengths(free, n_cols, order, stretch):  # pragma: no cover - compiled
    """Path distance between consecutive cells of ``order`` (flat), each found within its ``stretch`` moves."""
    n_cells = free.shape[0]
    n_rows = n_cells // n_cols
    legs = np.empty(order.shape[0] - 1, dtype=np.int64)
    stamp = np.zeros(n_cells, dtype=np.int64)
    dist = np.zeros(n_cells, dtype=np.int64)
    queue = np.empty(n_cells, dtype=np.int64)
    for i in range(order.shape[0] - 1):
        a, b = order[i], order[i + 1]
        if abs(a // n_cols - b // n_cols) + abs(a % n_cols - b % n_cols) == 1:
            legs[i] = 1
            continue
        legs[i] = -1
        stamp[b], dist[b], queue[0] = i + 1, 0, b
        head, tail = 0, 1
        while head < tail and legs[i] < 0:
            cell = queue[head]
            head += 1
            if dist[cell] >= stretch[i]:
                break
            for nxt in grid_neighbours(cell, n_rows, n_cols):
                if nxt >= 0 and free[nxt] and stamp[nxt] != i + 1:
                    stamp[nxt], dist[nxt] = i + 1, dist[cell] + 1
                    if nxt == a:
                        legs[i] = dist[nxt]
                        break
                    queue[tail] = nxt
                    tail += 1
    return legs


def _reversed_descent(free: np.ndarray, field: np.ndarray, goal: Cell) -> List[Cell]:
    """The cells after the field's source up to ``goal``: a shortest path from the source, read backwards."""
    down = descend(free, field, goal)  # goal's successors down to the source
    return (list(reversed(down[:-1])) + [goal]) if down else []
