"""Fields from GeoJSON: rasterising, georeferenced routes out and back, and a clear error for each bad field."""

import csv
import json
import math

import numpy as np
import pytest
from pyproj import Transformer
from shapely.geometry import Point, Polygon, shape

from sb3_ecpp.cli import main
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.fields import FieldError, example_field_path, field_from_geojson, read_field
from sb3_ecpp.planners import GreedyPlanner
from sb3_ecpp.routes import plan_route, write_route_geojson, write_waypoints

UTM = "EPSG:32631"  # UTM zone 31N, where the test field lies (5.7 E, 52 N)
E0, N0 = 684_000.0, 5_762_000.0
TO_LONLAT = Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)


def feature(role, geometry, name=None):
    properties = {"role": role, **({"name": name} if name else {})}
    return {"type": "Feature", "properties": properties, "geometry": geometry}


def polygon(*rings):
    return {"type": "Polygon", "coordinates": [[list(p) for p in ring + ring[:1]] for ring in rings]}


def point(x, y):
    return {"type": "Point", "coordinates": [x, y]}


def square(x0, y0, x1, y1):
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]


def field_geojson(lonlat: bool, **changes):
    """A 30 x 20 m field in UTM metres (or lon/lat): a hole, a pond, a base and two chargers."""
    shift = lambda pts: [(E0 + x, N0 + y) for x, y in pts]  # noqa: E731
    geometries = dict(
        boundary=polygon(shift(square(0, 0, 30, 20)), shift(square(24, 14, 28, 18))[::-1]),
        pond=polygon(shift(square(8, 6, 14, 11))),
        base=point(E0 + 1.5, N0 + 1.5), east=point(E0 + 28.5, N0 + 1.5), north=point(E0 + 10.5, N0 + 18.5),
    )
    geometries.update(changes)
    if lonlat:
        for key, geometry in geometries.items():
            geometries[key] = json.loads(json.dumps(geometry))
            if geometry["type"] == "Point":
                geometries[key]["coordinates"] = list(TO_LONLAT.transform(*geometry["coordinates"]))
            else:
                geometries[key]["coordinates"] = [[list(TO_LONLAT.transform(*p)) for p in ring]
                                                  for ring in geometry["coordinates"]]
    data = {"type": "FeatureCollection", "features": [
        feature("boundary", geometries["boundary"], "field"), feature("obstacle", geometries["pond"], "pond"),
        feature("base", geometries["base"], "base"), feature("charger", geometries["east"], "east charger"),
        feature("charger", geometries["north"], "north charger")]}
    if not lonlat:
        data["crs"] = {"type": "name", "properties": {"name": UTM}}
    return data


def test_a_projected_field_rasterises_to_free_cells_inside_the_boundary_and_outside_the_obstacles():
    field = field_from_geojson(field_geojson(lonlat=False), cell_size=1.0)
    grid = field.grid_map
    assert grid.shape == (20, 30) and field.georeference.crs == UTM
    # 600 cells less the hole (4 x 4) and the pond (6 x 5)
    assert grid.n_free == 600 - 16 - 30
    assert grid.base == (18, 1) and sorted(grid.charger_cells) == [(1, 10), (18, 1), (18, 28)]
    x, y = field.georeference.cell_centres(*np.nonzero(grid.free))
    inside = [field.boundary.contains(Point(a, b)) and not field.obstacles.contains(Point(a, b)) for a, b in zip(x, y)]
    assert all(inside)
    # at 2 m cells the grid halves and the georeference scales with it
    coarse = field_from_geojson(field_geojson(lonlat=False), cell_size=2.0)
    assert coarse.grid_map.shape == (10, 15)


def test_a_lonlat_field_is_projected_to_its_utm_zone_and_gives_the_same_grid():
    projected = field_from_geojson(field_geojson(lonlat=False))
    geographic = field_from_geojson(field_geojson(lonlat=True))
    assert geographic.georeference.crs == UTM  # the UTM zone found from the field's centre
    assert geographic.grid_map.shape == projected.grid_map.shape
    # the same field to within the projection's round trip (a cell may differ on the exact edges)
    assert (geographic.grid_map.free != projected.grid_map.free).sum() <= 2
    assert geographic.grid_map.base == projected.grid_map.base


@pytest.mark.parametrize("lonlat", [False, True])
def test_a_planned_route_round_trips_through_geojson_and_csv(tmp_path, lonlat):
    field = field_from_geojson(field_geojson(lonlat=lonlat), cell_size=1.0)
    env = EnergyCoverageEnv(map=field.grid_map, max_energy=60.0)
    route = plan_route(GreedyPlanner(env), env)
    assert route.info["success"] and route.info["recharges"] >= 1
    write_route_geojson(route, tmp_path / "route.geojson", field.georeference, lonlat=True)
    write_route_geojson(route, tmp_path / "route_local.geojson", field.georeference, lonlat=False)
    write_waypoints(route, tmp_path / "waypoints.csv", georeference=field.georeference)

    to_local = Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    boundary, obstacles = field.boundary, field.obstacles
    chargers = [Point(*field.georeference.cell_centres(*cell)) for cell in field.grid_map.charger_cells]
    for name, convert in (("route.geojson", lambda x, y: to_local.transform(x, y)),
                          ("route_local.geojson", lambda x, y: (x, y))):
        data = json.loads((tmp_path / name).read_text())
        lines = [f for f in data["features"] if f["geometry"]["type"] == "LineString"]
        stops = [f for f in data["features"] if f["geometry"]["type"] == "Point"]
        stops_on_the_way = route.events.count("recharge")  # the last charge, at the end, is the "end" stop
        assert stops_on_the_way in (route.info["recharges"], route.info["recharges"] - 1)
        assert len(lines) == stops_on_the_way + 1
        walk = []
        for line in lines:
            coords = [convert(*c) for c in line["geometry"]["coordinates"]]
            walk += coords if not walk else coords[1:]  # a sortie starts where the last one stopped
        assert len(walk) == len(route.cells)
        for x, y in walk:  # inside the field, outside every obstacle
            assert boundary.contains(Point(x, y)) and not obstacles.contains(Point(x, y))
        steps = [math.dist(a, b) for a, b in zip(walk, walk[1:])]
        assert max(abs(s - 1.0) for s in steps) < 1e-3  # one cell (1 m) apart
        recharges = [convert(*s["geometry"]["coordinates"]) for s in stops if s["properties"]["event"] == "recharge"]
        assert len(recharges) == stops_on_the_way
        for x, y in recharges:  # the recharge stops are the chargers
            assert min(Point(x, y).distance(c) for c in chargers) < 1e-3
        assert data.get("crs", {}).get("properties", {}).get("name") == (None if name == "route.geojson" else UTM)

    rows = list(csv.DictReader(open(tmp_path / "waypoints.csv")))
    assert len(rows) == len(route.cells) and rows[0]["event"] == "start" and rows[-1]["event"] == "end"
    for row in rows:
        x, y = to_local.transform(float(row["lon"]), float(row["lat"]))
        assert math.dist((x, y), (float(row["x_m"]), float(row["y_m"]))) < 1e-2
    assert {row["event"] for row in rows} == {"start", "move", "recharge", "end"}
    arrival = [float(row["energy"]) for row in rows if row["event"] == "recharge"]
    assert all(10.0 <= energy < 60.0 for energy in arrival)  # arrives with the reserve kept, then charges
    # the recharged column counts every recharge, the final arrival's too: as many as the summary's
    assert sum(int(row["recharged"]) for row in rows) == route.info["recharges"]
    assert rows[0]["heading_deg"] == ""
    for before, row in zip(rows, rows[1:]):  # each heading points from the previous waypoint to this one
        heading = math.radians(float(row["heading_deg"]))
        dx, dy = float(row["x_m"]) - float(before["x_m"]), float(row["y_m"]) - float(before["y_m"])
        assert abs(dx - math.sin(heading)) < 1e-3 and abs(dy - math.cos(heading)) < 1e-3


def test_the_grid_can_turn_along_the_field():
    turned = [(E0 + 25 * math.cos(math.radians(30)) * t - 10 * math.sin(math.radians(30)) * s,
               N0 + 25 * math.sin(math.radians(30)) * t + 10 * math.cos(math.radians(30)) * s)
              for t, s in ((0, 0), (1, 0), (1, 1), (0, 1))]
    inner = lambda t, s: point(E0 + 25 * math.cos(math.radians(30)) * t - 10 * math.sin(math.radians(30)) * s,  # noqa: E731
                               N0 + 25 * math.sin(math.radians(30)) * t + 10 * math.cos(math.radians(30)) * s)
    data = {"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": UTM}},
            "features": [feature("boundary", polygon(turned)), feature("base", inner(0.05, 0.15))]}
    along = field_from_geojson(data, angle="auto")
    assert along.georeference.angle == pytest.approx(30.0)
    assert along.grid_map.shape == (10, 25) and along.grid_map.n_free == 250  # the rectangle exactly
    level = field_from_geojson(data, angle=0.0)
    assert level.grid_map.n_free < level.grid_map.shape[0] * level.grid_map.shape[1]


def bad(**changes):
    return field_geojson(lonlat=False, **changes)


def with_features(*extra, drop=()):
    data = bad()
    data["features"] = [f for f in data["features"] if f["properties"]["role"] not in drop] + list(extra)
    return data


BAD_FIELDS = {
    "self-intersecting boundary": (bad(boundary=polygon([(E0, N0), (E0 + 30, N0 + 20), (E0 + 30, N0), (E0, N0 + 20)])),
                                   r"feature 0 \('field'\).*invalid Polygon: Self-intersection"),
    "charger outside": (bad(east=point(E0 + 40, N0 + 1)), r"'east charger'.*outside the field boundary"),
    "charger in an obstacle": (bad(north=point(E0 + 10, N0 + 8)), r"'north charger'.*inside feature 1 \('pond'\)"),
    "charger in the hole": (bad(north=point(E0 + 26, N0 + 16)), r"'north charger'.*outside the field boundary"),
    "no base": (with_features(drop=("base",)), r"no base"),
    "two bases": (with_features(feature("base", point(E0 + 20, N0 + 2), "second")), r"2 bases.*'base'.*'second'"),
    "two chargers in one cell": (with_features(feature("charger", point(E0 + 28.6, N0 + 1.6), "twin")),
                                 r"'twin'.*same cell \(18, 28\) as .*'east charger'"),
    "unknown role": (with_features(feature("tree", point(E0 + 5, N0 + 5), "oak")), r"'oak'.*'role' must be one of"),
    "a point obstacle": (with_features({"type": "Feature", "properties": {"role": "obstacle", "name": "pole"},
                                        "geometry": point(E0 + 5, N0 + 5)}), r"'pole'.*must be a Polygon"),
    "cut-off cells": (with_features(feature("obstacle", polygon(square(E0 + 16, N0 - 1, E0 + 17, N0 + 21)), "hedge")),
                      r"free cells .* cannot be reached from the base.*--drop-unreachable"),
}


@pytest.mark.parametrize("case", list(BAD_FIELDS))
def test_a_bad_field_gets_an_error_naming_the_feature(case):
    data, message = BAD_FIELDS[case]
    with pytest.raises(FieldError, match=message):
        field_from_geojson(data)


def test_a_field_too_large_for_the_cell_size_unknown_crs_and_non_metric_crs_are_refused():
    with pytest.raises(FieldError, match=r"30 x 20 m: at cell_size 0.05 m that is 400 x 600 cells.*at least 0.07"):
        field_from_geojson(bad(), cell_size=0.05)
    data = bad()
    data["crs"]["properties"]["name"] = "EPSG:999999"
    with pytest.raises(FieldError, match=r"unknown CRS 'EPSG:999999'"):
        field_from_geojson(data)
    with pytest.raises(FieldError, match=r"US survey foot.*not metres"):
        field_from_geojson(bad(), crs="EPSG:2263")  # New York State Plane, in feet
    with pytest.raises(FieldError, match=r"not longitude/latitude"):
        field_from_geojson({**bad(), "crs": None})  # UTM metres read as lon/lat
    with pytest.raises(FieldError, match="cell_size must be a positive number"):
        field_from_geojson(bad(), cell_size=0)


def test_cut_off_cells_can_be_left_out():
    data, _ = BAD_FIELDS["cut-off cells"]
    field = field_from_geojson(data, drop_unreachable=True)
    assert field.grid_map.free[:, 17:].sum() == 0  # everything east of the hedge is left out
    assert sorted(field.grid_map.charger_cells) == [(1, 10), (18, 1)]  # and the east charger with it


def test_field_files_are_read_with_clear_errors(tmp_path):
    path = tmp_path / "plot.geojson"
    path.write_text(json.dumps(bad()))
    assert read_field(path).name == "plot"
    path.write_text("{not json")
    with pytest.raises(FieldError, match=r"plot.geojson is not JSON"):
        read_field(path)
    with pytest.raises(FieldError, match="not found"):
        read_field(tmp_path / "missing.geojson")
    field = read_field(example_field_path(), angle="auto")
    assert field.grid_map.n_free > 1000 and len(field.grid_map.charger_cells) == 3
    assert shape(json.loads(example_field_path().read_text())["features"][0]["geometry"]).is_valid


def test_plan_with_no_field_plans_the_example_field(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", "--planner", "greedy", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "example_field.geojson" in printed and "coverage       100.0 %" in printed and "EPSG:32631" in printed
    for name in ("route.geojson", "route_local.geojson", "waypoints.csv", "route.png", "summary.txt"):
        assert (out / name).stat().st_size > 0


def test_plan_a_user_field_with_the_shipped_learned_planner(tmp_path, capsys):
    path = tmp_path / "my_field.geojson"
    path.write_text(json.dumps(field_geojson(lonlat=True)))
    out = tmp_path / "plan"
    assert main(["plan", str(path), "--planner", "learned", "--max-energy", "60", "--out", str(out)]) == 0
    assert "coverage       100.0 %" in capsys.readouterr().out
    lines = [f for f in json.loads((out / "route.geojson").read_text())["features"]
             if f["geometry"]["type"] == "LineString"]
    field = Polygon(field_geojson(lonlat=True)["features"][0]["geometry"]["coordinates"][0])
    assert lines and all(field.contains(Point(c)) for line in lines for c in line["geometry"]["coordinates"])
    with pytest.raises(SystemExit) as exit_info:
        main(["plan", str(path), "--cell-size", "0.01", "--out", str(tmp_path / "again")])
    assert exit_info.value.code == 2 and "above the limit of 400" in capsys.readouterr().err


def lonlat_square_field(lon, lat, side=0.0005, **extra):
    ring = square(lon, lat, lon + side, lat + side)
    return {"type": "FeatureCollection", **extra, "features": [
        feature("boundary", polygon(ring)), feature("base", point(lon + side / 4, lat + side / 4))]}


def test_fields_beyond_the_utm_zones_foreign_bodies_and_lonlat_under_a_metric_crs_are_named():
    with pytest.raises(FieldError, match=r"outside the UTM zones \(80 S to 84 N\)"):
        field_from_geojson(lonlat_square_field(5.0, 85.0))
    moon = {"type": "name", "properties": {"name": "+proj=longlat +a=1 +b=1"}}
    with pytest.raises(FieldError, match="cannot be projected to metres"):
        field_from_geojson(lonlat_square_field(5.0, 51.0, crs=moon))
    utm = {"type": "name", "properties": {"name": UTM}}
    with pytest.raises(FieldError, match="look like longitude/latitude: leave out the 'crs'"):
        field_from_geojson(lonlat_square_field(5.0, 51.0, crs=utm))


def test_a_field_file_nested_too_deeply_is_a_field_error(tmp_path):
    path = tmp_path / "deep.geojson"
    path.write_text('{"type": "FeatureCollection", "features": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(FieldError, match="nests its JSON too deeply"):
        read_field(path)
