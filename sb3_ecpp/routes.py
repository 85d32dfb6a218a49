"""Routes: one planned mission as waypoints a robot can follow, with the energy and the events along it."""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Tuple

import numpy as np
from tqdm import tqdm

from sb3_ecpp.envs.grid import Cell
from sb3_ecpp.evaluation import takes_action_masks

#: What happens at a waypoint: the start on the base, a move, a recharge on a charger, the end of the mission.
EVENTS = ("start", "move", "recharge", "end")


@dataclass
class Route:
    """The cells of one mission in order (start included), the energy on arrival at each, and its events."""

    cells: List[Cell]
    energies: List[float]
    events: List[str]
    info: Dict[str, Any]  # the env's final info: coverage, success, recharges, mission time, ...
    planning_seconds: float
    grid_shape: Tuple[int, int] = field(default=(0, 0))

    @property
    def moves(self) -> int:
        return len(self.cells) - 1


def plan_route(planner: Any, env: Any, seed: int = 0, progress_bar: bool = False) -> Route:
    """
    Run one mission of ``planner`` (anything with SB3's ``predict``, bound to ``env``) on ``env`` and record it.

    :param planner: the planner or model
    :param env: an :class:`~sb3_ecpp.envs.EnergyCoverageEnv` (its observations are what ``planner`` reads)
    :param seed: the reset seed
    :param progress_bar: a bar over the env's step limit
    """
    world = env.unwrapped
    obs, info = env.reset(seed=seed)
    cells: List[Cell] = [world.position]
    energies, events = [float(world.energy)], ["start"]
    takes_masks = takes_action_masks(planner)
    begin = time.perf_counter()
    start = True
    with tqdm(total=world.max_steps, desc="planning", unit="step", disable=not progress_bar) as bar:
        while True:
            kwargs = {"action_masks": world.action_masks()} if takes_masks else {}
            action, _ = planner.predict(obs, episode_start=np.array([start]), deterministic=True, **kwargs)
            start = False
            recharges = info.get("recharges", 0)
            obs, _, terminated, truncated, info = env.step(int(np.asarray(action).reshape(-1)[0]))
            bar.update(1)
            if world.position != cells[-1]:
                cells.append(world.position)
                energies.append(float(world.energy))
                events.append("recharge" if info["recharges"] > recharges else "move")
            if terminated or truncated:
                break
    events[-1] = "end" if info["success"] else events[-1]
    return Route(cells, energies, events, dict(info), time.perf_counter() - begin, world.grid_map.shape)


def write_waypoints(route: Route, filename: Path, cell_size: float = 1.0) -> None:
    """
    ``step, row, col, x_m, y_m, energy, event`` per waypoint: ``x`` east along the columns and ``y`` north, from
    the south-west corner of the field, at the centres of cells ``cell_size`` metres wide.
    """
    n_rows = route.grid_shape[0]
    with open(filename, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["step", "row", "col", "x_m", "y_m", "energy", "event"])
        for step, ((row, col), energy, event) in enumerate(zip(route.cells, route.energies, route.events)):
            x, y = (col + 0.5) * cell_size, (n_rows - row - 0.5) * cell_size
            writer.writerow([step, row, col, f"{x:.3f}", f"{y:.3f}", f"{energy:g}", event])
