"""The field as plain data: a validated grid of free cells, obstacles and chargers.

Nothing here knows about Gymnasium; the environment is a thin layer on top.
Coordinates are ``(row, col)`` everywhere.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Iterable, List, Optional, Sequence, Tuple

import numpy as np

Cell = Tuple[int, int]

#: Row and column offsets of the four actions: 0 Up, 1 Down, 2 Left, 3 Right.
MOVES: Tuple[Cell, ...] = ((-1, 0), (1, 0), (0, -1), (0, 1))

#: Distance value of a cell from which no charger can be reached (obstacles).
UNREACHABLE = -1

#: The largest side of a grid the package makes or reads (generated maps, map texts, rasterised fields): planning
#: time and memory grow fast with the cells (the generator's time about 8x per doubling of the side), so larger
#: grids are refused with this number rather than left to hang.
MAX_SIZE = 400


class MapError(ValueError):
    """A map is malformed or cannot be used (the message names the problem and the cells)."""


def _format_cells(cells: Sequence[Cell], limit: int = 10) -> str:
    shown = ", ".join(f"({r}, {c})" for r, c in cells[:limit])
    if len(cells) > limit:
        shown += f", ... ({len(cells)} cells in all)"
    return shown


def bfs_distances(free: np.ndarray, sources: Iterable[Cell], max_distance: Optional[int] = None) -> np.ndarray:
    """
    Shortest 4-connected path length over free cells from the nearest source.

    :param free: Boolean array, True where the robot may stand.
    :param sources: Cells the distance is measured to (e.g. chargers).
    :param max_distance: stop there: cells farther away stay ``UNREACHABLE`` (default: no limit).
    :return: Integer array of the same shape, ``UNREACHABLE`` (-1) where no source can be reached.
    """
    n_rows, n_cols = free.shape
    flat_free = free.ravel().tolist()
    dist = [UNREACHABLE] * (n_rows * n_cols)
    queue: deque = deque()
    for r, c in sources:
        idx = r * n_cols + c
        if flat_free[idx] and dist[idx] == UNREACHABLE:
            dist[idx] = 0
            queue.append(idx)
    limit = n_rows * n_cols if max_distance is None else max_distance
    while queue:
        idx = queue.popleft()
        d = dist[idx] + 1
        if d > limit:
            break
        r, c = divmod(idx, n_cols)
        if r > 0 and flat_free[idx - n_cols] and dist[idx - n_cols] == UNREACHABLE:
            dist[idx - n_cols] = d
            queue.append(idx - n_cols)
        if r < n_rows - 1 and flat_free[idx + n_cols] and dist[idx + n_cols] == UNREACHABLE:
            dist[idx + n_cols] = d
            queue.append(idx + n_cols)
        if c > 0 and flat_free[idx - 1] and dist[idx - 1] == UNREACHABLE:
            dist[idx - 1] = d
            queue.append(idx - 1)
        if c < n_cols - 1 and flat_free[idx + 1] and dist[idx + 1] == UNREACHABLE:
            dist[idx + 1] = d
            queue.append(idx + 1)
    return np.asarray(dist, dtype=np.int64).reshape(n_rows, n_cols)


def nearest_by_path(free: np.ndarray, start: Cell, is_target: Callable[[int, int], bool],
                    may_lead: Optional[Callable[[int, int], bool]] = None) -> Optional[Tuple[Cell, int]]:
    """
    The closest cell by path from ``start`` for which ``is_target(flat_index, distance)`` holds, and its distance.

    Breadth-first, one distance layer at a time, stopping at the first layer holding a target: among that layer's
    targets the first in row-major order (what ``argmin`` over a full :func:`bfs_distances` gives), at a cost that
    grows with the distance found rather than with the field. None when no reachable cell is a target.

    :param may_lead: ``may_lead(flat_index, distance)`` False prunes the search there; it must hold on every cell
        of some shortest path to each target (e.g. a bound that never decreases along shortest paths)
    """
    n_rows, n_cols = free.shape
    flat_free = free.ravel().tolist()
    origin = start[0] * n_cols + start[1]
    seen = {origin}
    layer, d = [origin], 0
    while layer:
        found = [idx for idx in layer if is_target(idx, d)]
        if found:
            return divmod(min(found), n_cols), d  # type: ignore[return-value]
        d += 1
        nxt = []
        for idx in layer:
            if may_lead is not None and not may_lead(idx, d - 1):
                continue
            r, c = divmod(idx, n_cols)
            for other, ok in ((idx - n_cols, r > 0), (idx + n_cols, r < n_rows - 1), (idx - 1, c > 0),
                              (idx + 1, c < n_cols - 1)):
                if ok and flat_free[other] and other not in seen:
                    seen.add(other)
                    nxt.append(other)
        layer = nxt
    return None


def descend(free: np.ndarray, distance: np.ndarray, start: Cell) -> List[Cell]:
    """
    Walk down a distance field (from :func:`bfs_distances`) to one of its sources.

    :return: The cells after ``start`` up to and including the source reached, taking the first move in
        ``MOVES`` order at each step (empty if ``start`` is a source or cannot reach one).
    """
    n_rows, n_cols = free.shape
    path: List[Cell] = []
    cell = start
    if distance[cell] <= 0:
        return path
    while distance[cell] > 0:
        for dr, dc in MOVES:
            r, c = cell[0] + dr, cell[1] + dc
            if 0 <= r < n_rows and 0 <= c < n_cols and free[r, c] and distance[r, c] == distance[cell] - 1:
                cell = (r, c)
                break
        path.append(cell)
    return path


@dataclass(frozen=True, eq=False)
class GridMap:
    """
    A field: obstacles, charging stations and the base charger where the robot starts.

    The map validates itself on construction and raises :class:`MapError` when it cannot
    be used: no charger, a base that is not a charger, chargers on obstacles, or free cells
    that cannot be reached from the base.

    :param obstacles: Boolean array of shape (n_rows, n_cols), True for obstacle cells.
    :param chargers: Boolean array of the same shape, True for charging stations (base included).
    :param base: ``(row, col)`` of the base charger.
    :param name: Optional human-readable name.
    """

    obstacles: np.ndarray
    chargers: np.ndarray
    base: Cell
    name: str = ""
    return_distance: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        obstacles = np.array(self.obstacles, dtype=bool)
        chargers = np.array(self.chargers, dtype=bool)
        if obstacles.ndim != 2:
            raise MapError(f"obstacles must be a 2-D array, got shape {obstacles.shape}")
        if chargers.shape != obstacles.shape:
            raise MapError(f"chargers shape {chargers.shape} differs from obstacles shape {obstacles.shape}")
        n_rows, n_cols = obstacles.shape
        if n_rows * n_cols < 2:
            raise MapError(f"a map needs at least 2 cells, got {n_rows}x{n_cols}")
        base = (int(self.base[0]), int(self.base[1]))
        if not (0 <= base[0] < n_rows and 0 <= base[1] < n_cols):
            raise MapError(f"base {base} lies outside the {n_rows}x{n_cols} grid")
        if not chargers.any():
            raise MapError("the map has no charging station")
        on_obstacle = [tuple(map(int, rc)) for rc in np.argwhere(chargers & obstacles)]
        if on_obstacle:
            raise MapError(f"charging stations on obstacle cells: {_format_cells(on_obstacle)}")
        if not chargers[base]:
            raise MapError(f"the base {base} is not a charging station")
        free = ~obstacles
        from_base = bfs_distances(free, [base])
        unreachable = [tuple(map(int, rc)) for rc in np.argwhere(free & (from_base == UNREACHABLE))]
        if unreachable:
            raise MapError(f"free cells unreachable from the base {base}: {_format_cells(unreachable)}")
        obstacles.setflags(write=False)
        chargers.setflags(write=False)
        object.__setattr__(self, "obstacles", obstacles)
        object.__setattr__(self, "chargers", chargers)
        object.__setattr__(self, "base", base)
        distance = bfs_distances(free, self.charger_cells)
        distance.setflags(write=False)
        object.__setattr__(self, "return_distance", distance)

    @property
    def shape(self) -> Tuple[int, int]:
        return self.obstacles.shape  # type: ignore[return-value]

    @property
    def size(self) -> int:
        """Side length of a square map (the number of rows otherwise)."""
        return self.obstacles.shape[0]

    @property
    def free(self) -> np.ndarray:
        return ~self.obstacles

    @property
    def charger_cells(self) -> List[Cell]:
        return [tuple(map(int, rc)) for rc in np.argwhere(self.chargers)]  # type: ignore[misc]

    @property
    def n_free(self) -> int:
        """Number of free cells; all are reachable from the base on a valid map."""
        return int(self.free.sum())

    @property
    def obstacle_density(self) -> float:
        return float(self.obstacles.mean())

    def is_free(self, cell: Cell) -> bool:
        r, c = cell
        n_rows, n_cols = self.shape
        return 0 <= r < n_rows and 0 <= c < n_cols and not self.obstacles[r, c]

    def energy_infeasible_cells(self, max_energy: float, energy_per_move: float, min_energy: float) -> List[Cell]:
        """
        Free cells that cannot be visited safely with a full battery.

        Leaving the nearest charger with ``max_energy`` and walking ``D`` steps leaves
        ``max_energy - energy_per_move * D``, which must still cover the way back plus the reserve:
        a cell is feasible iff ``2 * energy_per_move * D + min_energy <= max_energy``.
        """
        need = 2 * energy_per_move * self.return_distance + min_energy
        return [tuple(map(int, rc)) for rc in np.argwhere(self.free & (need > max_energy + 1e-9))]  # type: ignore[misc]

    def shortest_path(self, start: Cell, goals: Optional[Iterable[Cell]] = None) -> List[Cell]:
        """
        Shortest 4-connected path over free cells from ``start`` to the nearest goal.

        :param start: Start cell.
        :param goals: Goal cells (default: the chargers).
        :return: The cells after ``start`` up to and including the goal (empty if start is a goal
            or no goal is reachable).
        """
        dist = self.return_distance if goals is None else bfs_distances(self.free, goals)
        return descend(self.free, dist, start)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridMap):
            return NotImplemented
        return (
            self.base == other.base
            and np.array_equal(self.obstacles, other.obstacles)
            and np.array_equal(self.chargers, other.chargers)
        )

    def __hash__(self) -> int:
        return hash((self.base, self.obstacles.tobytes(), self.chargers.tobytes()))

    def __repr__(self) -> str:
        n_rows, n_cols = self.shape
        label = f"{self.name!r}, " if self.name else ""
        return (
            f"GridMap({label}{n_rows}x{n_cols}, {int(self.obstacles.sum())} obstacles, "
            f"{int(self.chargers.sum())} chargers, base={self.base})"
        )
