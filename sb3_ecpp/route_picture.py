"""
A planned route drawn on its field, in metres: what ``sb3-ecpp plan`` writes as ``route.png``.

The picture is in metres east and north of the field's south-west corner (for a field from geodata, on the field's
own outline, north up; for a map without geodata, along the grid). Obstacles are filled, the outside of the field is
left blank, each sortie (the stretch between two charges) has its own colour, chargers and recharge stops are
marked, and a scale bar (and, on geodata, a north arrow) says how large it is. Large fields get thinner lines and a
zoomed inset around the start, so the lanes stay readable at 100 000 cells.
"""

from __future__ import annotations

import math
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from sb3_ecpp.envs.grid import GridMap

#: Above this many waypoints the picture adds a zoomed inset: the whole route alone is a smear of lanes.
INSET_FROM = 20_000
#: How an obstacle (or a hole in the field) is drawn.
OBSTACLE_STYLE = dict(closed=True, facecolor="#9a9a9a", edgecolor="#555555", linewidth=0.6, zorder=1)


def _nice_length(span: float) -> float:
    """A round length (1, 2 or 5 times a power of ten) of about a fifth of ``span`` metres."""
    target = max(span / 5.0, 1e-9)
    power = 10.0 ** math.floor(math.log10(target))
    return next(step * power for step in (5, 2, 1) if step * power <= target)


def _polygons(geometry: Any) -> List[Any]:
    """The polygons of a shapely geometry (a polygon, a multipolygon, a collection)."""
    if geometry is None or geometry.is_empty:
        return []
    if geometry.geom_type == "Polygon":
        return [geometry]
    return [part for g in getattr(geometry, "geoms", []) for part in _polygons(g)]


class _Frame:
    """Where cells and geometry go on the picture: metres from the south-west corner of the field."""

    def __init__(self, grid_map: GridMap, cell_size: float, field: Any = None):
        self.grid_map, self.cell_size, self.field = grid_map, float(cell_size), field
        if field is not None:
            x0, y0, x1, y1 = field.boundary.bounds
        else:
            rows, cols = grid_map.shape
            x0, y0, x1, y1 = 0.0, 0.0, cols * self.cell_size, rows * self.cell_size
        self.origin = (x0, y0)
        self.extent = (x1 - x0, y1 - y0)

    def cells(self, rows: np.ndarray, cols: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Picture coordinates of the centres of cells ``(rows, cols)``."""
        if self.field is not None:
            x, y = self.field.georeference.cell_centres(rows, cols)
            return np.asarray(x) - self.origin[0], np.asarray(y) - self.origin[1]
        n_rows = self.grid_map.shape[0]
        return (np.asarray(cols) + 0.5) * self.cell_size, (n_rows - np.asarray(rows) - 0.5) * self.cell_size

    def polygon(self, polygon: Any) -> List[np.ndarray]:
        """Picture coordinates of a polygon's rings (exterior first)."""
        rings = [polygon.exterior, *polygon.interiors]
        return [np.asarray(ring.coords) - np.asarray(self.origin) for ring in rings]


def _draw_ground(axes: Any, frame: _Frame) -> None:
    """The field's outline and its obstacles (geodata), or the grid's obstacle cells."""
    from matplotlib.patches import Polygon as Patch

    if frame.field is not None:
        for polygon in _polygons(frame.field.boundary):
            exterior, *holes = frame.polygon(polygon)
            axes.add_patch(Patch(exterior, closed=True, facecolor="#f4f1e6", edgecolor="#5b4a2f", linewidth=1.2,
                                 zorder=0))
            for hole in holes:  # an obstacle cut out of the field itself
                axes.add_patch(Patch(hole, **OBSTACLE_STYLE))
        for polygon in _polygons(frame.field.obstacles):
            exterior, *_ = frame.polygon(polygon)
            axes.add_patch(Patch(exterior, **OBSTACLE_STYLE))
        return
    rows, cols = frame.grid_map.shape
    blocked = np.where(frame.grid_map.free, np.nan, 1.0)
    axes.imshow(blocked, cmap="Greys", vmin=0.0, vmax=1.6, interpolation="nearest", zorder=0,
                extent=(0.0, cols * frame.cell_size, 0.0, rows * frame.cell_size))


def _draw_route(axes: Any, frame: _Frame, route: Any, x: np.ndarray, y: np.ndarray, linewidth: float) -> None:
    """Each sortie in its colour, the chargers, the recharge stops and the start (the waypoints at ``x, y``)."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    colours = plt.get_cmap("tab10")
    for k, indices in enumerate(route.sorties()):
        points = np.column_stack([x[indices], y[indices]])
        segments = np.stack([points[:-1], points[1:]], axis=1)
        axes.add_collection(LineCollection(segments, colors=[colours(k % 10)], linewidths=linewidth, zorder=2,
                                           capstyle="round"))
    chargers = np.asarray(frame.grid_map.charger_cells)
    cx, cy = frame.cells(chargers[:, 0], chargers[:, 1])
    axes.scatter(cx, cy, marker="s", s=40, color="black", zorder=3, label="charger")
    stops = [i for i, recharged in enumerate(route.recharged) if recharged]
    if stops:
        axes.scatter(x[stops], y[stops], marker="o", s=70, facecolors="none", edgecolors="red", linewidths=1.5,
                     zorder=4, label=f"recharge stop ({len(stops)})")
    axes.scatter(x[:1], y[:1], marker="*", s=160, color="gold", edgecolors="black", zorder=5, label="start")


def _scale_bar(axes: Any, frame: _Frame, north: bool) -> None:
    """A scale bar at the lower left and, where the picture is in a CRS, a north arrow at the upper right."""
    width, height = frame.extent
    length = _nice_length(width)
    x0, y0 = 0.04 * width, -0.06 * height
    axes.plot([x0, x0 + length], [y0, y0], color="black", linewidth=3, solid_capstyle="butt", zorder=6)
    axes.text(x0 + length / 2, y0 - 0.015 * height, f"{length:g} m", ha="center", va="top", fontsize=9)
    if north:  # grid north of the field's metric CRS (within a few degrees of true north in UTM)
        axes.annotate("N", xy=(1.02 * width, 0.98 * height), xytext=(1.02 * width, 0.86 * height),
                      ha="center", va="center", fontsize=11, fontweight="bold",
                      arrowprops=dict(arrowstyle="-|>", color="black", linewidth=1.5), annotation_clip=False)


def plot_route(route: Any, grid_map: GridMap, filename: str, cell_size: float = 1.0, field: Any = None,
               title: Optional[str] = None, legend: Sequence[str] = ()) -> Any:
    """
    Draw ``route`` (:class:`~sb3_ecpp.routes.Route`) on its field and save it as a PNG.

    :param route: the planned mission
    :param grid_map: the field's grid (the chargers, and the obstacles of a map without geodata)
    :param filename: where the PNG goes
    :param cell_size: the side of a cell in metres
    :param field: the :class:`~sb3_ecpp.fields.Field` the grid came from (None: a map without geodata)
    :param title: the picture's title
    :param legend: lines added under the title (battery, length, ...)
    :return: the matplotlib figure (closed once saved)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frame = _Frame(grid_map, cell_size, field)
    width, height = frame.extent
    waypoints = len(route.cells)
    linewidth = float(np.clip(200.0 / math.sqrt(max(waypoints, 1)), 0.3, 1.5))
    aspect = height / max(width, 1e-9)
    figure, axes = plt.subplots(figsize=(10, float(np.clip(10 * aspect, 4, 14))))
    cells = np.asarray(route.cells)
    x, y = frame.cells(cells[:, 0], cells[:, 1])
    _draw_ground(axes, frame)
    _draw_route(axes, frame, route, x, y, linewidth)
    _scale_bar(axes, frame, north=field is not None)
    axes.set_xlim(-0.02 * width, 1.06 * width)
    axes.set_ylim(-0.12 * height, 1.02 * height)
    axes.set_aspect("equal")
    axes.set_xlabel("metres east of the field's south-west corner" if field is not None else "metres along the grid")
    axes.set_ylabel("metres north" if field is not None else "metres across the grid")
    # beside the field, above the inset: inside, it would hide the chargers in a corner
    axes.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, framealpha=0.9)
    if waypoints > INSET_FROM:  # the lanes of a large field: a window around the start, drawn thicker
        side = 0.15 * max(width, height)
        cx = float(np.clip(x[0], side / 2, width - side / 2))
        cy = float(np.clip(y[0], side / 2, height - side / 2))
        inset = axes.inset_axes((1.04, 0.0, 0.45, 0.45))  # beside the field, hiding none of it
        _draw_ground(inset, frame)
        _draw_route(inset, frame, route, x, y, 1.2)
        inset.set_xlim(cx - side / 2, cx + side / 2)
        inset.set_ylim(cy - side / 2, cy + side / 2)
        inset.set_aspect("equal")
        inset.set_xticks([])
        inset.set_yticks([])
        inset.set_title(f"around the start ({side:.0f} m)", fontsize=8)
        axes.indicate_inset_zoom(inset, edgecolor="black")
    if title or legend:
        axes.set_title("\n".join([t for t in (title, *legend) if t]), fontsize=10)
    figure.tight_layout()
    figure.savefig(filename, dpi=130, bbox_inches="tight")
    plt.close(figure)
    return figure
