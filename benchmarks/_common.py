"""Shared helpers of the benchmark scripts: where results go and how they say how they were made."""

from __future__ import annotations

import csv
import datetime
import os
import platform
import sys
from pathlib import Path
from typing import Dict, List, Sequence

RESULTS = Path(__file__).resolve().parent / "results"

#: The multi-trip routing walks of the issue "Sorties as vehicle routes" on the ten 30x30 fields of `beat_greedy.py`
#: (`generate_map(30, n_chargers=3, seed=20000 + i)` at `binding_battery`; PyVRP, 90 s per field; re-simulated
#: there by two simulators, 0 violations): the reference those fields' tables read paths against.
ROUTING_WALKS = [881, 951, 947, 1013, 941, 969, 968, 994, 912, 1015]


def binding_battery(grid_map) -> float:
    """E_max at which the battery binds hard on ``grid_map``: twice the largest way home, the reserve of 10, and 8."""
    return float(2 * grid_map.return_distance.max() + 10 + 8)


def require_box2d(parser, flag: str) -> None:
    """Stop ``parser`` with the install command where ``flag`` asks for LunarLander and Box2D is missing (a fresh
    venv from the README has none)."""
    import importlib.util

    if importlib.util.find_spec("Box2D") is None:
        parser.error(f'{flag} needs Box2D: pip install "gymnasium[box2d]" (or leave it out)')


def machine() -> str:
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, torch {torch.__version__}"


def provenance() -> str:
    command = "python " + " ".join([os.path.relpath(sys.argv[0])] + sys.argv[1:])
    today = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    return f"Command: `{command}`  \nMachine: {machine()}  \nDate: {today}"


def read_rows(path: Path) -> List[Dict[str, str]]:
    """The rows of a benchmark's runs CSV (none while it does not exist)."""
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def widen_header(path: Path, fields: Sequence[str]) -> None:
    """Rewrite (atomically) a runs CSV whose header is not ``fields`` -- one written before a column was added --
    with that header: the new columns empty in the old rows, columns no longer in ``fields`` dropped."""
    import io

    from sb3_ecpp.files import atomic_write_text

    if not path.exists():
        return
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames == list(fields):
            return
        rows = [{k: row.get(k) or "" for k in fields} for row in reader]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(fields))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, text.getvalue())


def append_row(path: Path, row: Dict, fields: Sequence[str]) -> None:
    """Append ``row`` (its ``fields``) to a benchmark's runs CSV as a run ends, writing the header first if new (and
    :func:`widen_header` first if the file's header is an older one)."""
    widen_header(path, fields)
    new = not path.exists()
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fields))
        if new:
            writer.writeheader()
        writer.writerow({k: row[k] for k in fields})


def legend_below(figure, handles: Sequence, labels: Sequence[str], columns: int, fontsize: float = 7) -> None:
    """One legend for the whole ``figure`` below its panels: the figure grows by the legend's rows, and the panels
    are laid out above it (``tight_layout``), so no panel's curves are hidden under a legend."""
    rows = -(-len(labels) // columns)
    extra = rows * fontsize / 72 * 1.7 + 0.25  # inches: the rows of text with their spacing, and a margin
    height = figure.get_figheight() + extra
    figure.set_figheight(height)
    figure.legend(handles, labels, loc="lower center", ncol=columns, fontsize=fontsize, frameon=False)
    figure.tight_layout(rect=(0, extra / height, 1, 1))


def write_results(name: str, title: str, rows: List[Dict], columns: Sequence[str], notes: str = "") -> Path:
    """Write ``results/<name>.csv`` and ``results/<name>.md`` (a table plus provenance and notes)."""
    from sb3_ecpp.comparison import write_table

    return write_table(RESULTS, name, title, provenance(), rows, columns, notes)


def fmt(values, digits: int = 1) -> str:
    """``mean ± std`` of ``values`` with ``digits`` decimals."""
    from sb3_ecpp.evaluation import summarize

    stat = summarize(values)
    return f"{stat.mean:.{digits}f} ± {stat.std:.{digits}f}"


def parse_ratio(spec: str):
    """A ``target_entropy_ratio`` on a command line: a number, or ``lin_START_END_FRACTION`` for SB3's
    ``LinearSchedule(START, END, FRACTION)`` (:func:`sb3_ecpp.recipe.target_entropy_ratio_setting`).
    Raises ``argparse.ArgumentTypeError`` naming the value otherwise."""
    import argparse

    from sb3_ecpp.recipe import target_entropy_ratio_setting

    try:
        return target_entropy_ratio_setting(spec)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{spec!r} is neither a number nor lin_START_END_FRACTION") from None
