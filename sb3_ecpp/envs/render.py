"""Pictures of the field: frames for ``render()`` (numpy only) and episode paths as PNG (matplotlib)."""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from sb3_ecpp.envs.grid import Cell, GridMap

COLORS = {
    "free": (245, 245, 240),
    "covered": (190, 225, 170),
    "obstacle": (40, 40, 40),
    "charger": (40, 170, 70),
    "base": (10, 100, 40),
    "robot": (220, 40, 40),
    "grid": (200, 200, 200),
    "energy": (230, 170, 30),
}


def _cell_colors(grid_map: GridMap, covered: np.ndarray) -> np.ndarray:
    image = np.empty(grid_map.shape + (3,), dtype=np.uint8)
    image[...] = COLORS["free"]
    image[covered] = COLORS["covered"]
    image[grid_map.obstacles] = COLORS["obstacle"]
    image[grid_map.chargers] = COLORS["charger"]
    image[grid_map.base] = COLORS["base"]
    return image


def render_rgb(
    grid_map: GridMap, covered: np.ndarray, position: Cell, energy_fraction: float, cell_pixels: int = 16
) -> np.ndarray:
    """
    Draw the field as an RGB frame: cells, the robot as a red square, an energy bar underneath.

    :return: ``uint8`` array of shape (rows * cell_pixels + bar, cols * cell_pixels, 3).
    """
    cells = _cell_colors(grid_map, covered)
    frame = np.repeat(np.repeat(cells, cell_pixels, axis=0), cell_pixels, axis=1)
    frame[::cell_pixels, :] = COLORS["grid"]
    frame[:, ::cell_pixels] = COLORS["grid"]
    r, c = position
    inset = max(1, cell_pixels // 4)
    frame[r * cell_pixels + inset : (r + 1) * cell_pixels - inset, c * cell_pixels + inset : (c + 1) * cell_pixels - inset] = COLORS["robot"]
    bar = np.full((cell_pixels // 2, frame.shape[1], 3), 255, dtype=np.uint8)
    bar[:, : int(round(np.clip(energy_fraction, 0.0, 1.0) * frame.shape[1]))] = COLORS["energy"]
    return np.concatenate([frame, bar], axis=0)


def render_ansi(grid_map: GridMap, covered: np.ndarray, position: Cell, energy: float, max_energy: float) -> str:
    """Text picture: ``R`` robot, ``#`` obstacle, ``B``/``C`` chargers, ``*`` covered, ``.`` uncovered."""
    chars = np.where(covered, "*", ".")
    chars[grid_map.obstacles] = "#"
    chars[grid_map.chargers] = "C"
    chars[grid_map.base] = "B"
    chars[position] = "R"
    lines = ["".join(row) for row in chars]
    lines.append(f"energy {energy:g}/{max_energy:g}  covered {int(covered.sum())}/{grid_map.n_free}")
    return "\n".join(lines) + "\n"


def show_frame(frame: np.ndarray, figure: Any, pause: float) -> Any:
    """Show a frame in a matplotlib window (the ``human`` render mode), reusing ``figure``."""
    import matplotlib.pyplot as plt

    if figure is None:
        figure = plt.figure("EnergyCoverageEnv")
        figure.add_subplot(1, 1, 1).axis("off")
    axes = figure.axes[0]
    if axes.images:
        axes.images[0].set_data(frame)
    else:
        axes.imshow(frame)
    plt.pause(pause)
    return figure


def draw_episode(
    axes: Any,
    grid_map: GridMap,
    path: Sequence[Cell] = (),
    covered: Optional[np.ndarray] = None,
    recharge_points: Sequence[Cell] = (),
    title: Optional[str] = None,
) -> Any:
    """
    Draw a map and the path an episode took on matplotlib ``axes`` (the paper's Figure 2 style).

    Obstacles are black, chargers green (the base dark green), covered cells light green; the path is
    a line coloured from start (blue) to end (red), recharges are marked with yellow stars.
    """
    if covered is None:
        covered = np.zeros(grid_map.shape, dtype=bool)
        for cell in path:
            covered[cell] = True
    axes.imshow(_cell_colors(grid_map, covered), interpolation="nearest")
    n_rows, n_cols = grid_map.shape
    axes.set_xticks(np.arange(-0.5, n_cols, 1), minor=True)
    axes.set_yticks(np.arange(-0.5, n_rows, 1), minor=True)
    axes.grid(which="minor", color=np.array(COLORS["grid"]) / 255, linewidth=0.5)
    axes.tick_params(which="both", length=0, labelsize=6)
    if len(path) > 1:
        rows, cols = np.array(path, dtype=float).T
        steps = np.linspace(0.0, 1.0, len(path) - 1)
        from matplotlib.collections import LineCollection

        segments = np.stack([np.c_[cols[:-1], rows[:-1]], np.c_[cols[1:], rows[1:]]], axis=1)
        line = LineCollection(segments, cmap="coolwarm", linewidths=1.5)
        line.set_array(steps)
        axes.add_collection(line)
    if path:
        axes.plot(path[0][1], path[0][0], "o", color="navy", markersize=6, label="start")
        axes.plot(path[-1][1], path[-1][0], "s", color="darkred", markersize=6, label="end")
    if recharge_points:
        rows, cols = np.array(recharge_points).T
        axes.plot(cols, rows, "*", color="gold", markeredgecolor="black", markersize=10, label="recharge")
    if title:
        axes.set_title(title, fontsize=9)
    return axes


def plot_episode(
    grid_map: GridMap,
    path: Sequence[Cell] = (),
    filename: Optional[str] = None,
    covered: Optional[np.ndarray] = None,
    recharge_points: Sequence[Cell] = (),
    title: Optional[str] = None,
) -> Any:
    """Draw a map with an episode's path into a new figure, saved to ``filename`` (PNG) if given."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(5, 5))
    draw_episode(axes, grid_map, path, covered, recharge_points, title)
    figure.tight_layout()
    if filename is not None:
        figure.savefig(filename, dpi=120)
        plt.close(figure)
    return figure


def plot_maps(grid_maps: Sequence[GridMap], filename: str, titles: Optional[Sequence[str]] = None) -> None:
    """Draw several maps side by side into one PNG."""
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(grid_maps), figsize=(4 * len(grid_maps), 4.2))
    axes = np.atleast_1d(axes)
    for i, (ax, grid_map) in enumerate(zip(axes, grid_maps)):
        draw_episode(ax, grid_map, title=titles[i] if titles else grid_map.name)
    figure.tight_layout()
    figure.savefig(filename, dpi=120)
    plt.close(figure)
