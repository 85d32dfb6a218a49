"""Compiled shortest paths on the grid, for the planners that search it many times per mission (numba)."""

from __future__ import annotations

from typing import List, Optional

import numpy as np
from numba import njit

from sb3_ecpp.envs.grid import Cell


@njit(cache=True)
def grid_neighbours(cell, n_rows, n_cols):  # pragma: no cover - compiled
    """The flat cells above, below, left and right of the flat ``cell`` of an ``n_rows`` x ``n_cols`` grid (the order
    of :data:`~sb3_ecpp.envs.grid.MOVES`), -1 for one off the grid."""
    r, c = cell // n_cols, cell % n_cols
    return (cell - n_cols if r > 0 else -1, cell + n_cols if r < n_rows - 1 else -1,
            cell - 1 if c > 0 else -1, cell + 1 if c < n_cols - 1 else -1)


@njit(cache=True)
def breadth_first(free, n_cols, source, limit, stop_at, dist, queue):  # pragma: no cover - compiled
    """
    Fill ``dist`` (-1 everywhere on entry; ``queue`` as long) with the path distances from the flat cell ``source``
    over the flat ``free`` grid, up to ``limit``, and stop once the flat cell ``stop_at`` has its distance (-1: go on
    to the limit). Cells left at -1 are farther, cut off, or beyond ``stop_at``'s distance.
    """
    n_rows = free.shape[0] // n_cols
    dist[source], queue[0] = 0, source
    head, tail = 0, 1
    while head < tail and (stop_at < 0 or dist[stop_at] < 0):
        cell = queue[head]
        head += 1
        if dist[cell] >= limit:
            break
        for nxt in grid_neighbours(cell, n_rows, n_cols):
            if nxt >= 0 and free[nxt] and dist[nxt] < 0:
                dist[nxt] = dist[cell] + 1
                queue[tail] = nxt
                tail += 1


@njit(cache=True)
def _path_between(free, n_cols, start, goal, limit):  # pragma: no cover - compiled
    """Flat cells after ``start`` up to ``goal``: a breadth-first search from ``goal`` that stops once it reaches
    ``start`` (or passes ``limit``), then the walk down its distances taking the first move in ``MOVES`` order."""
    n_cells = free.shape[0]
    n_rows = n_cells // n_cols
    if start == goal or not free[goal] or not free[start]:
        return np.empty(0, dtype=np.int64)
    dist = np.full(n_cells, -1, dtype=np.int64)
    breadth_first(free, n_cols, goal, limit, start, dist, np.empty(n_cells, dtype=np.int64))
    if dist[start] < 0:
        return np.empty(0, dtype=np.int64)
    path = np.empty(dist[start], dtype=np.int64)
    cell = start
    for i in range(path.shape[0]):
        for nxt in grid_neighbours(cell, n_rows, n_cols):
            if nxt >= 0 and free[nxt] and dist[nxt] == dist[cell] - 1:
                cell = nxt
                break
        path[i] = cell
    return path


def shortest_path(free: np.ndarray, start: Cell, goal: Cell, distance: Optional[int] = None) -> List[Cell]:
    """
    Cells after ``start`` up to ``goal`` on a shortest 4-connected path over free cells (empty if none): the path
    :func:`~sb3_ecpp.envs.grid.descend` takes down :func:`~sb3_ecpp.envs.grid.bfs_distances` from ``goal``, found by
    a search that stops where it reaches ``start``.

    :param distance: the path length when known: the search stops there
    """
    n_cols = free.shape[1]
    flat = _path_between(np.ascontiguousarray(free, dtype=np.bool_).ravel(), n_cols, start[0] * n_cols + start[1],
                         goal[0] * n_cols + goal[1], free.size if distance is None else int(distance))
    return [(int(c) // n_cols, int(c) % n_cols) for c in flat]
