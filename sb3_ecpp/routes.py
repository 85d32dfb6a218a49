"""
Routes: one planned mission as waypoints a robot can follow, with the energy and the events along it.

:func:`plan_route` runs a planner or model for one mission and records it; :func:`write_waypoints` writes it as
CSV and :func:`write_route_geojson` as GeoJSON (a LineString per sortie, a Point per recharge stop), in metres
of the field's CRS and in longitude/latitude when the field came from geodata (:mod:`sb3_ecpp.fields`).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
from tqdm import tqdm

from sb3_ecpp.envs.grid import Cell
from sb3_ecpp.evaluation import predict_action, takes_action_masks

#: What happens at a waypoint: the start on the base, a move, a recharge on a charger, the end of the mission.
EVENTS = ("start", "move", "recharge", "end")


@dataclass
class Route:
    """
    The cells of one mission in order (start included), the energy on arrival at each (before any recharge: a
    ``"recharge"`` waypoint leaves with a full battery), and its events.
    """

    cells: List[Cell]
    energies: List[float]
    events: List[str]
    info: Dict[str, Any]  # the env's final info: coverage, success, recharges, mission time, ...
    planning_seconds: float
    grid_shape: Tuple[int, int] = field(default=(0, 0))
    #: whether the robot recharged on arriving at each waypoint (the last one too, whose event is ``"end"``)
    recharged: List[bool] = field(default_factory=list)

    @property
    def moves(self) -> int:
        return len(self.cells) - 1

    def sorties(self) -> List[List[int]]:
        """Waypoint indices of each stretch between charges: from the start or a recharge to the next one."""
        stops = [0] + [i for i, event in enumerate(self.events) if event == "recharge" and i > 0]
        if stops[-1] != len(self.cells) - 1:
            stops.append(len(self.cells) - 1)
        return [list(range(a, b + 1)) for a, b in zip(stops, stops[1:])]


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
    energies, events, recharged_at = [float(world.energy)], ["start"], [False]
    takes_masks = takes_action_masks(planner)
    begin = time.perf_counter()
    start = True
    with tqdm(total=world.max_steps, desc="planning", unit="step", disable=not progress_bar) as bar:
        while True:
            action = predict_action(planner, obs, world, start, takes_masks=takes_masks)
            start = False
            recharges, energy_before = info.get("recharges", 0), float(world.energy)
            obs, _, terminated, truncated, info = env.step(action)
            bar.update(1)
            if world.position != cells[-1]:
                recharged = info["recharges"] > recharges
                cells.append(world.position)
                energies.append(energy_before - world.energy_per_move if recharged else float(world.energy))
                events.append("recharge" if recharged else "move")
                recharged_at.append(recharged)
            if terminated or truncated:
                break
    events[-1] = "end" if info["success"] else events[-1]
    return Route(cells, energies, events, dict(info), time.perf_counter() - begin, world.grid_map.shape,
                 recharged_at)


def _coordinates(route: Route, georeference: Any, cell_size: float) -> Tuple[np.ndarray, np.ndarray]:
    """``x, y`` in metres of each waypoint: the field's CRS, or east/north of the grid's south-west corner."""
    rows = np.array([r for r, _ in route.cells])
    cols = np.array([c for _, c in route.cells])
    if georeference is not None:
        return georeference.cell_centres(rows, cols)
    return (cols + 0.5) * cell_size, (route.grid_shape[0] - rows - 0.5) * cell_size


def write_waypoints(route: Route, filename: Union[str, os.PathLike], cell_size: float = 1.0,
                    georeference: Optional[Any] = None) -> None:
    """
    ``step, row, col, x_m, y_m, [lon, lat,] heading_deg, energy, event, recharged`` per waypoint, at cell centres:
    ``heading_deg`` is the direction of the move that arrived there (0 north, 90 east, in the metric CRS; empty at
    the start), ``recharged`` 1 where the robot recharged on arrival (so the column sums to the summary's
    recharges, the last arrival included).

    :param georeference: where the field lies (:class:`sb3_ecpp.fields.Georeference`): ``x_m, y_m`` are then in its
        metric CRS and ``lon, lat`` are added; without it ``x`` runs east along the columns and ``y`` north from the
        grid's south-west corner, with cells ``cell_size`` metres wide
    """
    x, y = _coordinates(route, georeference, cell_size)
    lonlat = georeference.to_lonlat(x, y) if georeference is not None else None
    with open(filename, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["step", "row", "col", "x_m", "y_m"] + (["lon", "lat"] if lonlat else [])
                        + ["heading_deg", "energy", "event", "recharged"])
        recharged = route.recharged or [event == "recharge" for event in route.events]
        for step, ((row, col), energy, event) in enumerate(zip(route.cells, route.energies, route.events)):
            where = [f"{x[step]:.3f}", f"{y[step]:.3f}"]
            if lonlat:
                where += [f"{lonlat[0][step]:.8f}", f"{lonlat[1][step]:.8f}"]
            heading = "" if step == 0 else f"{math.degrees(math.atan2(x[step] - x[step - 1], y[step] - y[step - 1])) % 360:.1f}"
            writer.writerow([step, row, col] + where + [heading, f"{energy:g}", event, int(recharged[step])])


def route_geojson(route: Route, georeference: Any, lonlat: bool = True) -> Dict[str, Any]:
    """
    The route as a GeoJSON ``FeatureCollection``: a LineString per sortie (properties: ``sortie``, ``first_step``,
    ``last_step``, ``moves``, ``energy_at_end``), a Point per recharge stop and for the start and end (``step``,
    ``energy`` on arrival, ``event``).

    :param georeference: where the field lies (:class:`sb3_ecpp.fields.Georeference`)
    :param lonlat: WGS84 longitude/latitude (RFC 7946); False: metres in the field's CRS, named in a ``"crs"`` member
    """
    x, y = _coordinates(route, georeference, georeference.cell_size)
    if lonlat:
        x, y = georeference.to_lonlat(x, y)
    digits = 8 if lonlat else 3
    point = lambda i: [round(float(x[i]), digits), round(float(y[i]), digits)]  # noqa: E731
    features: List[Dict[str, Any]] = []
    for number, sortie in enumerate(route.sorties()):
        features.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": [point(i) for i in sortie]},
                         "properties": {"kind": "sortie", "sortie": number, "first_step": sortie[0],
                                        "last_step": sortie[-1], "moves": len(sortie) - 1,
                                        "energy_at_end": route.energies[sortie[-1]]}})
    for i, event in enumerate(route.events):
        if event in ("start", "recharge", "end"):
            features.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": point(i)},
                             "properties": {"kind": "stop", "step": i, "energy": route.energies[i], "event": event}})
    collection: Dict[str, Any] = {"type": "FeatureCollection", "features": features}
    if not lonlat:
        collection["crs"] = {"type": "name", "properties": {"name": georeference.crs}}
    return collection


def write_route_geojson(route: Route, filename: Union[str, os.PathLike], georeference: Any,
                        lonlat: bool = True) -> None:
    """Write :func:`route_geojson` to ``filename``."""
    with open(filename, "w") as f:
        json.dump(route_geojson(route, georeference, lonlat), f)
        f.write("\n")
