"""Seeded generation of random, always-valid fields with the paper's four charger layouts."""

from __future__ import annotations

from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np

from sb3_ecpp.envs.grid import MAX_SIZE, UNREACHABLE, Cell, GridMap, bfs_distances

#: The charger layouts of the paper's Table 5.
LAYOUTS = ("strategic", "random", "path_constrained", "sparse")

_MIN_SIZE = 5


def _place_obstacles(size: int, density: float, rng: np.random.Generator, keep_border_free: bool) -> np.ndarray:
    """Drop small rectangular blocks (1x1 up to 3x3) until the density is reached."""
    obstacles = np.zeros((size, size), dtype=bool)
    target = int(round(density * size * size))
    lo, hi = (1, size - 1) if keep_border_free else (0, size)
    attempts = 0
    while obstacles.sum() < target and attempts < 50 * size * size:
        attempts += 1
        height, width = rng.integers(1, 4, size=2)
        row = int(rng.integers(lo, max(lo + 1, hi - height + 1)))
        col = int(rng.integers(lo, max(lo + 1, hi - width + 1)))
        block = obstacles[row : min(row + height, hi), col : min(col + width, hi)]
        room = target - int(obstacles.sum())
        if block.size - int(block.sum()) > room:
            # Fill only part of the block so the density is not overshot.
            flat = block.ravel()
            free_idx = np.flatnonzero(~flat)[:room]
            flat[free_idx] = True
            block[...] = flat.reshape(block.shape)
        else:
            block[...] = True
    return obstacles


def _keep_largest_component(obstacles: np.ndarray) -> np.ndarray:
    """Turn every free region not connected to the largest one into obstacles (fields are connected)."""
    free = ~obstacles
    labels = np.full(obstacles.shape, -1)
    best_label, best_size = -1, 0
    for label, start in enumerate(map(tuple, np.argwhere(free))):
        if labels[start] != -1:
            continue
        dist = bfs_distances(free & (labels == -1), [start])
        component = dist != UNREACHABLE
        labels[component] = label
        if component.sum() > best_size:
            best_label, best_size = label, int(component.sum())
    return obstacles | (labels != best_label)


def _farthest_point_chargers(free: np.ndarray, first: Cell, n: int, candidates: np.ndarray) -> List[Cell]:
    """Greedy k-center: each next charger goes to the candidate farthest from the chargers so far."""
    chosen = [first]
    while len(chosen) < n:
        dist = bfs_distances(free, chosen)
        dist = np.where(candidates, dist, UNREACHABLE)
        if dist.max() <= 0:
            break
        chosen.append(tuple(map(int, np.unravel_index(int(dist.argmax()), dist.shape))))  # type: ignore[arg-type]
    return chosen




def _range(name: str, value: Any, kind: type) -> Tuple[Any, Any]:
    """``(low, high)`` of a number or a two-number range, each finite and of ``kind``, or a ValueError naming it."""
    items = list(value) if np.ndim(value) == 1 else [value, value]
    if len(items) != 2:
        raise ValueError(f"{name} must be a number or a (low, high) range, got {value!r}")
    out = []
    for item in items:
        ok = isinstance(item, (int, float, np.integer, np.floating)) and not isinstance(item, bool)
        if not ok or not np.isfinite(item) or (kind is int and float(item) != int(item)):
            raise ValueError(f"{name} must be {'integers' if kind is int else 'finite numbers'}, got {value!r}")
        out.append(kind(item))
    return out[0], out[1]


def generate_map(
    size: int = 15,
    obstacle_density: Union[float, Sequence[float]] = (0.10, 0.20),
    n_chargers: Union[int, Sequence[int]] = (4, 6),
    layout: str = "strategic",
    seed: Optional[Union[int, np.random.Generator]] = None,
) -> GridMap:
    """
    Generate a random connected field; the same seed always gives the same map.

    Obstacles are dropped as small rectangular blocks (machinery, buildings, ponds); free pockets cut
    off from the rest become obstacles, so every free cell is reachable from the base. Charger layouts
    (the paper's Table 5):

    - ``"strategic"``: greedy k-center placement that minimises the worst return distance;
    - ``"random"``: chargers on uniformly random free cells;
    - ``"path_constrained"``: chargers only on the field road (the border, kept free of obstacles),
      spread out along it;
    - ``"sparse"``: strategic placement with two thirds fewer chargers (at least one).

    :param size: Side of the square grid (at least 5).
    :param obstacle_density: Fraction of obstacle cells, or a ``(low, high)`` range to draw it from.
    :param n_chargers: Number of chargers including the base, or a ``(low, high)`` inclusive range.
    :param layout: One of :data:`LAYOUTS`.
    :param seed: Seed or ``numpy.random.Generator``.
    :return: A valid :class:`GridMap`.
    """
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)):
        raise ValueError(f"size must be an integer, got {size!r}")
    if not _MIN_SIZE <= size <= MAX_SIZE:
        raise ValueError(f"size must be at least {_MIN_SIZE} and at most {MAX_SIZE}, got {size}")
    if layout not in LAYOUTS:
        raise ValueError(f"unknown charger layout {layout!r}; choose one of {', '.join(LAYOUTS)}")
    if isinstance(seed, np.random.Generator):
        rng = seed
    else:
        try:
            rng = np.random.default_rng(seed)
        except (TypeError, ValueError) as error:
            raise ValueError(f"seed must be None, a non-negative integer or a numpy Generator, got {seed!r} "
                             f"({error})") from None
    low, high = _range("obstacle_density", obstacle_density, float)
    if not 0.0 <= low <= high < 0.6:
        raise ValueError(f"obstacle_density must lie in [0, 0.6) (a range low <= high), got {obstacle_density!r}")
    density = float(rng.uniform(low, high)) if np.ndim(obstacle_density) == 1 else low  # a range is drawn from
    low_n, high_n = _range("n_chargers", n_chargers, int)
    if not 1 <= low_n <= high_n <= size * size:
        raise ValueError(f"n_chargers must be at least 1 and at most the {size * size} cells (a range low <= high), "
                         f"got {n_chargers!r}")
    count = int(rng.integers(low_n, high_n + 1)) if np.ndim(n_chargers) == 1 else low_n
    if count < 1:
        raise ValueError(f"n_chargers must be at least 1, got {count}")
    if layout == "sparse":
        count = max(1, int(round(count / 3)))

    on_road = layout == "path_constrained"
    obstacles = _keep_largest_component(_place_obstacles(size, density, rng, keep_border_free=on_road))
    free = ~obstacles
    border = np.zeros_like(free)
    border[[0, -1], :] = True
    border[:, [0, -1]] = True
    candidates = free & border if on_road else free
    candidate_cells = np.argwhere(candidates)
    count = min(count, len(candidate_cells))

    first = tuple(map(int, candidate_cells[rng.integers(len(candidate_cells))]))
    if layout == "random":
        picks = rng.choice(len(candidate_cells), size=count, replace=False)
        cells = [tuple(map(int, candidate_cells[i])) for i in picks]
    else:
        cells = _farthest_point_chargers(free, first, count, candidates)  # type: ignore[arg-type]
    chargers = np.zeros_like(free)
    for cell in cells:
        chargers[cell] = True
    return GridMap(obstacles=obstacles, chargers=chargers, base=cells[0], name=f"generated-{layout}-{size}")
