"""
Fields from geodata: a GeoJSON field boundary, obstacles and chargers rasterised into a georeferenced grid.

A field file is a GeoJSON ``FeatureCollection`` whose features say what they are in the property ``"role"``:

- ``"boundary"``: the field (Polygon or MultiPolygon, holes allowed; several are joined);
- ``"obstacle"``: trees, buildings, ponds (Polygon or MultiPolygon);
- ``"charger"``: a charging station (Point);
- ``"base"``: the charger the robot starts from (Point, exactly one).

An optional ``"name"`` property names a feature in error messages. Coordinates are WGS84 longitude/latitude
(RFC 7946), unless the file carries the older ``"crs"`` member or ``crs=`` names a projected CRS in metres.
Geographic fields are projected to their UTM zone, so cells are square in metres.

**Which cells are free**: the grid is laid over the field's bounding box, its columns along ``angle`` (degrees
counter-clockwise from east; ``"auto"`` takes the long side of the field's minimum rotated rectangle, so the rows
run along the field). A cell is free when its centre lies inside the boundary and outside every obstacle; a
charger is on the cell that contains its point, and that cell must be free.

Everything here is geometry (shapely) and projections (pyproj); the grid is the package's ordinary
:class:`~sb3_ecpp.envs.GridMap`, so every env, planner and model runs on a field unchanged.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from sb3_ecpp.envs.generate import MAX_SIZE
from sb3_ecpp.envs.grid import UNREACHABLE, GridMap, MapError, bfs_distances
from sb3_ecpp.extras import require

ROLES = ("boundary", "obstacle", "charger", "base")

#: Where the example field lives (a 2 ha field with a pond, a tree row and a barn, three chargers).
EXAMPLE_FIELD = "example_field.geojson"


class FieldError(MapError):
    """A field file cannot be turned into a grid (the message names the feature, the cell or the argument)."""


@dataclass(frozen=True)
class Georeference:
    """
    Where the grid lies on the earth: cell ``(row, col)`` has its centre at
    ``origin + (col + 0.5) * cell_size * u + (row + 0.5) * cell_size * v`` in ``crs``, with ``u`` the columns'
    direction (``angle`` degrees counter-clockwise from east) and ``v`` the rows' (``u`` turned 90 degrees
    clockwise: south when ``angle`` is 0).

    :param crs: the metric CRS of the grid (``"EPSG:32631"``, ...)
    :param origin: ``(x, y)`` of the outer corner of cell ``(0, 0)`` in ``crs``
    :param cell_size: the side of a cell in metres
    :param angle: the columns' direction in degrees counter-clockwise from east
    """

    crs: str
    origin: Tuple[float, float]
    cell_size: float
    angle: float = 0.0

    def cell_centres(self, rows: Any, cols: Any) -> Tuple[np.ndarray, np.ndarray]:
        """``x, y`` in :attr:`crs` of the centres of cells ``(rows, cols)`` (arrays or numbers)."""
        a = math.radians(self.angle)
        along = (np.asarray(cols, dtype=float) + 0.5) * self.cell_size
        across = (np.asarray(rows, dtype=float) + 0.5) * self.cell_size
        x = self.origin[0] + along * math.cos(a) + across * math.sin(a)
        y = self.origin[1] + along * math.sin(a) - across * math.cos(a)
        return x, y

    def to_lonlat(self, x: Any, y: Any) -> Tuple[np.ndarray, np.ndarray]:
        """WGS84 longitude and latitude of points ``x, y`` in :attr:`crs`."""
        from pyproj import Transformer

        transformer = Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)
        lon, lat = transformer.transform(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.asarray(lon), np.asarray(lat)


@dataclass(frozen=True, eq=False)
class Field:
    """
    A field read from geodata: the grid the planners run on, where it lies, and the geometry it came from.

    :param grid_map: the rasterised field
    :param georeference: where each cell lies
    :param boundary: the field (shapely geometry in the georeference's CRS)
    :param obstacles: the obstacles (one shapely geometry in that CRS, possibly empty)
    :param source_crs: the CRS the file's coordinates were in
    """

    grid_map: GridMap
    georeference: Georeference
    boundary: Any
    obstacles: Any
    source_crs: str

    @property
    def name(self) -> str:
        return self.grid_map.name


def _feature_label(index: int, feature: Dict[str, Any]) -> str:
    properties = feature.get("properties") or {}
    name = properties.get("name")
    role = properties.get("role")
    return f"feature {index}" + (f" ({name!r})" if name else "") + (f", role {role!r}" if role else "")


def _read_crs(data: Dict[str, Any], crs: Optional[str], where: str):
    """The CRS of the file's coordinates: ``crs`` if given, else the file's ``"crs"`` member, else WGS84."""
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    name = crs
    if name is None and isinstance(data.get("crs"), dict):
        name = (data["crs"].get("properties") or {}).get("name")
    if name is None:
        return CRS.from_user_input("OGC:CRS84")  # RFC 7946: longitude, latitude
    try:
        source = CRS.from_user_input(name)
    except CRSError:
        raise FieldError(f"unknown CRS {name!r}{where}: give an EPSG code such as 'EPSG:32631' or 'EPSG:4326'") from None
    if not (source.is_geographic or source.is_projected):
        raise FieldError(f"CRS {name!r}{where} is neither geographic (lon/lat) nor projected")
    if source.is_projected:
        units = {axis.unit_name for axis in source.axis_info}
        if not units <= {"metre", "meter"}:
            raise FieldError(f"CRS {name!r}{where} is in {', '.join(sorted(units))}, not metres: "
                             "reproject the field to a metric CRS")
    return source


def _local_crs(source, lon: float, lat: float):
    """A metric CRS for the field: the source itself when projected, else the UTM zone of ``lon, lat``."""
    from pyproj import CRS
    from pyproj.aoi import AreaOfInterest
    from pyproj.database import query_utm_crs_info

    if source.is_projected:
        return source
    zones = query_utm_crs_info(datum_name="WGS 84", area_of_interest=AreaOfInterest(lon, lat, lon, lat))
    if not zones:
        raise FieldError(f"the field (centre {lon:.4f}, {lat:.4f}) lies outside the UTM zones (80 S to 84 N): give "
                         "its coordinates in a projected CRS (e.g. polar stereographic, EPSG:3413 or EPSG:3031) "
                         "with the file's 'crs' member or crs=...")
    return CRS.from_epsg(zones[0].code)


def _geometry(feature: Dict[str, Any], label: str, kinds: Sequence[str]):
    from shapely.geometry import shape
    from shapely.validation import explain_validity

    geometry = feature.get("geometry")
    if not isinstance(geometry, dict) or geometry.get("type") not in kinds:
        got = geometry.get("type") if isinstance(geometry, dict) else type(geometry).__name__
        raise FieldError(f"{label}: the geometry must be a {' or '.join(kinds)}, got {got}")
    try:
        shp = shape(geometry)
    except Exception as error:  # shapely raises several kinds on malformed coordinates
        raise FieldError(f"{label}: malformed {geometry['type']} coordinates ({error})") from None
    if shp.is_empty:
        raise FieldError(f"{label}: the {geometry['type']} is empty")
    if not shp.is_valid:
        raise FieldError(f"{label}: invalid {geometry['type']}: {explain_validity(shp)}")
    return shp


def field_from_geojson(data: Dict[str, Any], cell_size: float = 1.0, angle: Union[float, str] = 0.0,
                       crs: Optional[str] = None, drop_unreachable: bool = False, name: str = "") -> Field:
    """
    Rasterise a GeoJSON ``FeatureCollection`` (see the module docstring) into a georeferenced grid.

    :param data: the parsed GeoJSON
    :param cell_size: the side of a cell in metres
    :param angle: the grid's column direction in degrees counter-clockwise from east, or ``"auto"`` (along the
        field's long side)
    :param crs: the CRS of the coordinates when the file does not say (default: WGS84 lon/lat)
    :param drop_unreachable: free cells cut off from the base become obstacles, and chargers among them are left
        out (default: an error naming them)
    :param name: the field's name (error messages, the grid's name)
    :raises FieldError: naming the feature, cell or argument at fault
    """
    for module in ("shapely", "pyproj"):
        require(module, "fields", "reading a GeoJSON field")
    import shapely
    from shapely import affinity, contains_xy
    from shapely.geometry import Point
    from shapely.ops import unary_union
    from pyproj import Transformer

    where = f" in {name}" if name else ""
    if isinstance(cell_size, bool) or not isinstance(cell_size, (int, float)) or not (
            math.isfinite(cell_size) and cell_size > 0):
        raise FieldError(f"cell_size must be a positive number of metres, got {cell_size!r}")
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise FieldError(f"a field must be a GeoJSON FeatureCollection{where}, got "
                         f"{data.get('type') if isinstance(data, dict) else type(data).__name__}")
    features = data.get("features")
    if not isinstance(features, list) or not features:
        raise FieldError(f"the FeatureCollection{where} has no features")
    source = _read_crs(data, crs, where)

    by_role: Dict[str, List[Tuple[str, Any]]] = {role: [] for role in ROLES}
    for index, feature in enumerate(features):
        label = _feature_label(index, feature if isinstance(feature, dict) else {}) + where
        if not isinstance(feature, dict) or feature.get("type") != "Feature":
            raise FieldError(f"{label} is not a GeoJSON Feature")
        role = (feature.get("properties") or {}).get("role")
        if role not in ROLES:
            raise FieldError(f"{label}: property 'role' must be one of {', '.join(ROLES)}, got {role!r}")
        kinds = ("Polygon", "MultiPolygon") if role in ("boundary", "obstacle") else ("Point",)
        by_role[role].append((label, _geometry(feature, label, kinds)))
    if not by_role["boundary"]:
        raise FieldError(f"the field{where} has no feature with role 'boundary'")
    if not by_role["base"]:
        raise FieldError(f"the field{where} has no base: give one Point feature the role 'base'")
    if len(by_role["base"]) > 1:
        raise FieldError(f"the field{where} has {len(by_role['base'])} bases "
                         f"({'; '.join(label for label, _ in by_role['base'])}); exactly one is allowed")

    if source.is_geographic:
        for role, items in by_role.items():
            for label, shp in items:
                x0, y0, x1, y1 = shp.bounds
                if not (-180 <= x0 <= x1 <= 180 and -90 <= y0 <= y1 <= 90):
                    raise FieldError(f"{label}: coordinates {shp.bounds} are not longitude/latitude; name the "
                                     "field's projected CRS (the file's 'crs' member or crs=...)")
    outline = unary_union([shp for _, shp in by_role["boundary"]])
    x0, y0, x1, y1 = outline.bounds
    if source.is_projected and max(x1 - x0, y1 - y0) < 1.0 and -180 <= x0 <= x1 <= 180 and -90 <= y0 <= y1 <= 90:
        raise FieldError(f"the boundary{where} spans {max(x1 - x0, y1 - y0):.2g} units of the projected CRS "
                         f"{source.name!r} and its coordinates look like longitude/latitude: leave out the 'crs' "
                         "member (and crs=...) for WGS84 lon/lat")
    centre = outline.centroid
    local = _local_crs(source, centre.x, centre.y)
    try:
        transformer = Transformer.from_crs(source, local, always_xy=True)
    except Exception as error:  # noqa: BLE001 - pyproj's ProjError and CRSError
        raise FieldError(f"the field's CRS {source.name!r}{where} cannot be projected to metres "
                         f"({str(error).splitlines()[0][:120]}): give an Earth CRS such as EPSG:4326") from None
    project = lambda xy: np.column_stack(transformer.transform(xy[:, 0], xy[:, 1]))  # noqa: E731
    to_local = {role: [(label, shapely.transform(shp, project)) for label, shp in items]
                for role, items in by_role.items()}
    boundary = unary_union([shp for _, shp in to_local["boundary"]])
    obstacles = unary_union([shp for _, shp in to_local["obstacle"]]) if to_local["obstacle"] else Point().buffer(0)

    if angle == "auto":
        rectangle = boundary.minimum_rotated_rectangle
        corners = np.asarray(rectangle.exterior.coords)[:3]
        edges = np.diff(corners, axis=0)
        longest = edges[int(np.argmax(np.hypot(edges[:, 0], edges[:, 1])))]
        angle = math.degrees(math.atan2(longest[1], longest[0]))
        angle = (angle + 90.0) % 180.0 - 90.0  # the same direction, in [-90, 90)
    if isinstance(angle, bool) or not isinstance(angle, (int, float)) or not math.isfinite(angle):
        raise FieldError(f"angle must be a number of degrees or 'auto', got {angle!r}")
    angle = float(angle)

    # The grid's own frame: the field turned by -angle about (0, 0), so the columns run along x.
    turned = affinity.rotate(boundary, -angle, origin=(0, 0))
    min_x, min_y, max_x, max_y = turned.bounds
    # a field a whole number of cells wide stays so after a projection's round trip (a millimetre at 1 m cells)
    n_cols = max(1, math.ceil((max_x - min_x) / cell_size - 1e-3))
    n_rows = max(1, math.ceil((max_y - min_y) / cell_size - 1e-3))
    if max(n_rows, n_cols) > MAX_SIZE:
        smallest = max(max_x - min_x, max_y - min_y) / MAX_SIZE
        raise FieldError(f"the field{where} is {max_x - min_x:.0f} x {max_y - min_y:.0f} m: at cell_size "
                         f"{cell_size:g} m that is {n_rows} x {n_cols} cells, above the limit of {MAX_SIZE} a side; "
                         f"use a cell size of at least {smallest:.2f} m")
    a = math.radians(angle)
    origin = (min_x * math.cos(a) - max_y * math.sin(a), min_x * math.sin(a) + max_y * math.cos(a))
    georeference = Georeference(local.to_string(), origin, float(cell_size), angle)
    rows, cols = np.mgrid[0:n_rows, 0:n_cols]
    x, y = georeference.cell_centres(rows, cols)
    free = contains_xy(boundary, x, y) & ~contains_xy(obstacles, x, y)
    if not free.any():
        raise FieldError(f"no cell centre of the field{where} lies inside the boundary and outside the obstacles "
                         f"at cell_size {cell_size:g} m: use a smaller cell")

    def cell_of(point, label: str) -> Tuple[int, int]:
        if not boundary.covers(point):
            raise FieldError(f"{label} at {point.x:.2f}, {point.y:.2f} ({local.to_string()}) lies outside the field "
                             "boundary")
        for obstacle_label, obstacle in to_local["obstacle"]:
            if obstacle.covers(point):
                raise FieldError(f"{label} lies inside {obstacle_label}")
        gx, gy = affinity.rotate(point, -angle, origin=(0, 0)).coords[0]
        row = min(n_rows - 1, max(0, int((max_y - gy) // cell_size)))
        col = min(n_cols - 1, max(0, int((gx - min_x) // cell_size)))
        if not free[row, col]:
            raise FieldError(f"{label}: its cell ({row}, {col}) is not free at cell_size {cell_size:g} m (the cell's "
                             "centre falls outside the field or inside an obstacle); move it inward or use a "
                             "smaller cell")
        return row, col

    chargers = np.zeros((n_rows, n_cols), dtype=bool)
    base_label, base_point = to_local["base"][0]
    base = cell_of(base_point, base_label)
    placed = {base: base_label}
    chargers[base] = True
    for label, point in to_local["charger"]:
        cell = cell_of(point, label)
        if cell in placed:
            raise FieldError(f"{label} falls in the same cell {cell} as {placed[cell]}")
        placed[cell] = label
        chargers[cell] = True

    unreachable = free & (bfs_distances(free, [base]) == UNREACHABLE)
    if unreachable.any():
        if not drop_unreachable:
            cells = [tuple(map(int, rc)) for rc in np.argwhere(unreachable)]
            cx, cy = georeference.cell_centres(*cells[0])
            raise FieldError(f"{len(cells)} free cells of the field{where} cannot be reached from the base at "
                             f"cell_size {cell_size:g} m, e.g. cell {cells[0]} at {float(cx):.1f}, {float(cy):.1f} "
                             f"({local.to_string()}): obstacles or the boundary cut them off; use a smaller cell "
                             "or drop_unreachable=True (--drop-unreachable) to leave them out")
        free = free & ~unreachable
        chargers = chargers & free  # a charger the robot cannot reach is no use to it
    grid_map = GridMap(obstacles=~free, chargers=chargers, base=base, name=name)
    return Field(grid_map, georeference, boundary, obstacles, source.to_string())


def read_field(path: Union[str, os.PathLike], cell_size: float = 1.0, angle: Union[float, str] = 0.0,
               crs: Optional[str] = None, drop_unreachable: bool = False) -> Field:
    """Read a GeoJSON field file (see :func:`field_from_geojson`); the field is named after the file."""
    path = Path(path)
    if not path.is_file():
        raise FieldError(f"field file not found: {path}")
    try:
        data = json.loads(path.read_text(encoding="utf-8-sig"))
    except UnicodeDecodeError as error:
        raise FieldError(f"field file {path} is not UTF-8 text (byte {error.start}: {error.reason})") from None
    except json.JSONDecodeError as error:
        raise FieldError(f"field file {path} is not JSON: {error.msg} at line {error.lineno}, column "
                         f"{error.colno}") from None
    except RecursionError:
        raise FieldError(f"field file {path} nests its JSON too deeply to be GeoJSON") from None
    return field_from_geojson(data, cell_size, angle, crs, drop_unreachable, name=path.stem)


def example_field_path() -> Path:
    """The example field shipped with the package (a GeoJSON file in WGS84)."""
    from importlib import resources

    return Path(str(resources.files("sb3_ecpp.envs").joinpath("data", EXAMPLE_FIELD)))
