"""Real farm fields of 0.2 to 10 ha: every planner that runs, as `sb3-ecpp plan` runs it, in metres and minutes.

Fields (`benchmarks/fields/*.geojson`, lon/lat near Wageningen, written by `--make-fields` from fixed seeds): the
package's 0.2 ha example field, an L-shaped 1 ha field, a 3 ha and a 10 ha field, each with trees (and on the larger
ones a pond) as obstacles, the base at a corner and chargers on the edge. Every (field, planner) pair is one
`sb3-ecpp plan FIELD --planner P --battery 500 --cell-size 1` in a process of its own, on one core, stopped after
`--time-limit` seconds; its row says the path in metres, path / the lower bound, turns per 100 m, recharges, the
mission time at 1 m/s, the planning time, the process's peak memory, or why it did not finish. Rows are appended to
`results/real_fields_runs.csv` as they finish; a run started again skips the pairs already there
(`--again` runs them anew; the table shows each pair's latest run that finished, else its latest run).

Usage: python benchmarks/real_fields.py [--planners field greedy learned boustrophedon tour] [--time-limit 300]
       python benchmarks/real_fields.py --make-fields   # write the field files again (same seeds, same files)
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Dict, List

import numpy as np

from _common import RESULTS, write_results

FIELDS = Path(__file__).resolve().parent / "fields"
RUNS_FILE = RESULTS / "real_fields_runs.csv"
PLANNERS = ("field", "greedy", "learned", "boustrophedon", "tour")
COLUMNS = ["field", "ha", "cells", "planner", "status", "coverage_pct", "violations", "path_m", "path_vs_bound",
           "turns_per_100m", "recharges", "mission_min", "plan_s", "peak_rss_mb", "bound_m"]
#: The runs file's columns: the table's, and when and at which commit each row was run.
RUN_COLUMNS = COLUMNS + ["commit", "run_at"]
BATTERY_M = 500.0
#: Where the fields lie (a point south of Wageningen, NL) and the UTM zone their metres are in.
ORIGIN_LONLAT = (5.66, 51.95)
UTM = "EPSG:32631"


# ---------------------------------------------------------------- the fields
def field_geojson(name: str, outline: List[tuple], seed: int, n_trees: int, pond: bool, chargers: List[tuple],
                  east: float) -> Dict:
    """A field file: ``outline`` and ``chargers`` in metres east/north of a corner ``east`` metres east of
    :data:`ORIGIN_LONLAT`, trees at seeded places inside, an optional pond; the base at the first charger."""
    from pyproj import Transformer
    from shapely.geometry import Point, Polygon

    to_utm = Transformer.from_crs("EPSG:4326", UTM, always_xy=True)
    to_lonlat = Transformer.from_crs(UTM, "EPSG:4326", always_xy=True)
    x0, y0 = to_utm.transform(*ORIGIN_LONLAT)
    x0 += east

    def lonlat(points):
        return [list(to_lonlat.transform(x0 + x, y0 + y)) for x, y in points]

    boundary = Polygon(outline)
    rng = np.random.default_rng(seed)
    obstacles = []
    inner = boundary.buffer(-8.0)
    while len(obstacles) < n_trees:  # trees: discs of 2-4 m, away from the edge and from each other
        x = rng.uniform(*inner.bounds[0::2])
        y = rng.uniform(*inner.bounds[1::2])
        tree = Point(x, y).buffer(rng.uniform(2.0, 4.0), quad_segs=4)
        if inner.contains(tree) and all(tree.distance(o) > 6.0 for o in obstacles):
            obstacles.append(tree)
    if pond:
        cx, cy = boundary.centroid.x, boundary.centroid.y
        obstacles.append(Point(cx, cy).buffer(14.0, quad_segs=8).intersection(inner))
    features = [{"type": "Feature", "properties": {"role": "boundary", "name": name},
                 "geometry": {"type": "Polygon", "coordinates": [lonlat(list(boundary.exterior.coords))]}}]
    for k, obstacle in enumerate(obstacles):
        features.append({"type": "Feature", "properties": {"role": "obstacle", "name": f"obstacle {k}"},
                         "geometry": {"type": "Polygon", "coordinates": [lonlat(list(obstacle.exterior.coords))]}})
    for k, (x, y) in enumerate(chargers):
        features.append({"type": "Feature", "properties": {"role": "base" if k == 0 else "charger"},
                         "geometry": {"type": "Point", "coordinates": lonlat([(x, y)])[0]}})
    return {"type": "FeatureCollection", "name": name, "features": features}


def make_fields() -> None:
    """Write the 1, 3 and 10 ha fields (the 0.2 ha one is the package's example field)."""
    FIELDS.mkdir(exist_ok=True)
    specs = {
        "l_1ha": dict(outline=[(0, 0), (130, 0), (130, 50), (60, 50), (60, 110), (0, 110)], seed=1, n_trees=4,
                      pond=False, chargers=[(1, 1), (129, 49), (1, 109)], east=0.0),
        "rect_3ha": dict(outline=[(0, 0), (210, 0), (205, 150), (0, 145)], seed=3, n_trees=8, pond=True,
                         chargers=[(1, 1), (208, 1), (204, 148), (1, 144)], east=400.0),
        "rect_10ha": dict(outline=[(0, 0), (370, 0), (365, 280), (5, 275)], seed=10, n_trees=16, pond=True,
                          chargers=[(1, 1), (185, 1), (368, 1), (363, 278), (185, 276), (6, 274)], east=900.0),
    }
    for name, spec in specs.items():
        path = FIELDS / f"{name}.geojson"
        path.write_text(json.dumps(field_geojson(name, **spec), indent=1) + "\n")
        print(f"wrote {path}")


def field_files() -> Dict[str, Path]:
    from sb3_ecpp.fields import example_field_path

    return {"example_0.2ha": example_field_path(), **{p.stem: p for p in sorted(FIELDS.glob("*.geojson"))}}


# ---------------------------------------------------------------- one run
CHILD = """
import resource, sys
from sb3_ecpp.cli import main
try:
    main(sys.argv[2:])
finally:
    with open(sys.argv[1], "w") as f:
        f.write(str(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss))
"""


def run_plan(path: Path, planner: str, time_limit: float) -> Dict:
    """One `sb3-ecpp plan` in its own process on one core; its summary, peak memory, or why it stopped."""
    with tempfile.TemporaryDirectory() as scratch:
        rss_file, out = Path(scratch) / "rss", Path(scratch) / "out"
        command = [sys.executable, "-c", CHILD, str(rss_file), "plan", str(path), "--planner", planner,
                   "--battery", str(BATTERY_M), "--cell-size", "1", "--out", str(out)]
        env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=time_limit, env=env)
        except subprocess.TimeoutExpired:
            return dict(status=f"did not finish in {time_limit:g} s")
        rss = float(rss_file.read_text()) / 1024 if rss_file.exists() else float("nan")
        summary = out / "summary.txt"
        if not summary.exists():
            lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
            reason = (lines[-1] if lines else f"exit {done.returncode}").replace("sb3-ecpp: error: ", "")
            return dict(status=reason.split(": plan")[0][:200], peak_rss_mb=f"{rss:.0f}")
        text = summary.read_text()
    length = re.search(r"length\s+([\d.]+) m \((\d+) moves, (\d+) turns\)", text)
    coverage = re.search(r"coverage\s+([\d.]+) %", text)
    metres, turns = float(length.group(1)), int(length.group(3))
    return dict(status="ok", coverage_pct=coverage.group(1),
                violations=re.search(r"violations\s+(\d+)", text).group(1),
                path_m=f"{metres:.0f}", turns_per_100m=f"{100 * turns / max(metres, 1):.1f}",
                recharges=re.search(r"recharges\s+(\d+)", text).group(1),
                mission_min=re.search(r"mission time\s+([\d.]+) min", text).group(1),
                plan_s=re.search(r"planning time\s+([\d.]+) s", text).group(1), peak_rss_mb=f"{rss:.0f}")


def field_facts(path: Path) -> Dict:
    """Hectares, free cells and the lower bound of the path in metres (1 m cells, the benchmark's battery)."""
    from sb3_ecpp.fields import read_field
    from sb3_ecpp.planners import lower_bound
    from sb3_ecpp.planners.walks import moves_per_charge
    from sb3_ecpp.units import battery_from

    field = read_field(path, cell_size=1.0)
    max_energy, min_energy = battery_from(1.0, battery_m=BATTERY_M).env_energy(1.0)
    bound = lower_bound(field.grid_map, moves_per_charge(max_energy, 1.0, min_energy))
    return dict(ha=f"{field.boundary.area / 1e4:.2f}", cells=field.grid_map.n_free, bound_m=bound)


# ---------------------------------------------------------------- the tables
def commit() -> str:
    """The repository's commit the runs are made at (``-`` outside a git checkout)."""
    done = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).resolve().parent,
                          capture_output=True, text=True)
    return done.stdout.strip() or "-"


def read_runs() -> List[Dict]:
    if not RUNS_FILE.exists():
        return []
    with open(RUNS_FILE) as f:
        return list(csv.DictReader(f))


def plot(rows: List[Dict], filename: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fields = list(dict.fromkeys(r["field"] for r in rows))
    planners = list(dict.fromkeys(r["planner"] for r in rows))
    figure, axes = plt.subplots(1, 3, figsize=(16, 4.6))
    width = 0.8 / max(len(planners), 1)
    for k, planner in enumerate(planners):
        for ax, key, label in zip(axes, ("path_vs_bound", "turns_per_100m", "plan_s"),
                                  ("path / lower bound", "turns per 100 m", "planning time (s)")):
            values = []
            for name in fields:
                row = next((r for r in rows if r["field"] == name and r["planner"] == planner), None)
                values.append(float(row[key]) if row and row["status"] == "ok" and row[key] else math.nan)
            ax.bar(np.arange(len(fields)) + k * width, values, width, label=planner)
            ax.set_ylabel(label)
            ax.set_xticks(np.arange(len(fields)) + width * (len(planners) - 1) / 2, fields, fontsize=8)
    axes[2].set_yscale("log")
    axes[0].legend(fontsize=8)
    figure.suptitle(f"Real fields at 1 m cells, battery {BATTERY_M:g} m (missing bar: the planner did not finish)")
    figure.tight_layout()
    figure.savefig(filename, dpi=100)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=PLANNERS,
                        help="the planners to run (default all: %(choices)s)")
    parser.add_argument("--fields", nargs="+", default=None, help="field names (default: all)")
    parser.add_argument("--time-limit", type=float, default=300.0, help="seconds per run (default 300)")
    parser.add_argument("--make-fields", action="store_true", help="write benchmarks/fields/*.geojson and stop")
    parser.add_argument("--report", action="store_true", help="only write the table from the runs so far")
    parser.add_argument("--note", default="", help="a line added to the table's notes (e.g. what else ran)")
    parser.add_argument("--again", action="store_true",
                        help="run the pairs asked for even where a run is on record (the table shows each pair's "
                             "latest finished run, else its latest; the runs file keeps them all)")
    args = parser.parse_args()
    if args.make_fields:
        make_fields()
        return
    files = field_files()
    unknown = sorted(set(args.fields or []) - set(files))
    if unknown:
        parser.error(f"--fields {' '.join(unknown)}: not among {', '.join(files)}")
    if not args.report:
        done = set() if args.again else {(r["field"], r["planner"]) for r in read_runs()}
        for name, path in files.items():
            if args.fields and name not in args.fields:
                continue
            facts = field_facts(path)
            for planner in args.planners:
                if (name, planner) in done:
                    continue
                print(f"{name} ({facts['ha']} ha, {facts['cells']} cells): {planner} ...", flush=True)
                row = dict(field=name, planner=planner, **facts, **run_plan(path, planner, args.time_limit),
                           commit=commit(), run_at=datetime.datetime.now().strftime("%Y-%m-%d %H:%M"))
                if row["status"] == "ok":
                    row["path_vs_bound"] = f"{float(row['path_m']) / facts['bound_m']:.3f}"
                print("  ", {k: row.get(k, "") for k in RUN_COLUMNS}, flush=True)
                new = not RUNS_FILE.exists()
                with open(RUNS_FILE, "a", newline="") as f:
                    writer = csv.DictWriter(f, fieldnames=RUN_COLUMNS)
                    if new:
                        writer.writeheader()
                    writer.writerow({k: row.get(k, "") for k in RUN_COLUMNS})
    # each pair's latest run that finished (a later one stopped by a shorter limit does not hide it), else its latest
    runs = read_runs()
    latest = {(r["field"], r["planner"]): r for r in runs}
    latest.update({(r["field"], r["planner"]): r for r in runs if r["status"] == "ok"})
    rows = list(latest.values())
    if not rows:
        raise SystemExit("no runs yet")
    rows.sort(key=lambda r: (float(r["ha"]), PLANNERS.index(r["planner"])))
    notes = f"""
One `sb3-ecpp plan FIELD --planner P --battery {BATTERY_M:g} --cell-size 1` per row, in a process of its own with one
thread, stopped at the time limit (`status` says so, or gives the last line of the error). `path_vs_bound`: the path
against `sb3_ecpp.planners.lower_bound` of the field at that battery (`bound_m`, the same 1 m moves);
`turns_per_100m`: 90-degree heading changes per 100 m of path; `mission_min`: driving at 1 m/s and charging;
`plan_s`: the mission as `plan` runs it (`summary.txt`'s planning time: the planner's decisions and the env's
steps, not the process's start); `peak_rss_mb`: the whole process's peak memory
(Python, numpy, and torch where the planner loads it). Fields: `benchmarks/fields/` (and the package's example
field). Per-run rows, each with the commit and time it was run at: `real_fields_runs.csv`. Picture:
`real_fields.png`.
""" + (f"\n{args.note}\n" if args.note else "")
    write_results("real_fields", "Real farm fields of 0.2 to 10 ha, every planner", rows, COLUMNS, notes)
    plot(rows, RESULTS / "real_fields.png")
    print(f"Written: {RESULTS / 'real_fields.md'}, real_fields.csv, real_fields.png")


if __name__ == "__main__":
    main()
