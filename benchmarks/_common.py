"""Shared helpers of the benchmark scripts: where results go and how they say how they were made."""

from __future__ import annotations

import datetime
import os
import platform
import sys
from pathlib import Path
from typing import Callable, Dict, List, Sequence

RESULTS = Path(__file__).resolve().parent / "results"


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
    ``LinearSchedule(START, END, FRACTION)`` (from START at the first step to END once FRACTION of the steps are done).
    Raises ``argparse.ArgumentTypeError`` naming the value otherwise."""
    import argparse

    from stable_baselines3.common.utils import LinearSchedule

    try:
        if spec.startswith("lin_"):
            start, end, fraction = (float(v) for v in spec[4:].split("_"))
            return LinearSchedule(start, end, fraction)
        return float(spec)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{spec!r} is neither a number nor lin_START_END_FRACTION") from None


def _ratio_order(spec: str):
    """Sort key of a ratio's row: numbers from the largest down, then schedules by name."""
    is_schedule = spec.startswith("lin_")
    return is_schedule, 0.0 if is_schedule else -float(spec), spec


def entropy_ratio_benchmark(description: str, run: Callable[[object, int], Sequence[float]], name: str, title: str,
                            score_column: str, notes: str, scale: float = 1.0,
                            extra_columns: Sequence[str] = ()) -> None:
    """
    The command line of a target-entropy sweep (``--ratios``, ``--seeds``): ``run(ratio, seed)`` for each pair on
    one torch thread, one row per ratio (``score_column``: mean ± std of the scores times ``scale``; the seeds'
    scores; how many reach 90; seconds per run; the day it ran; then mean ± std of each of ``extra_columns``, the
    further scores ``run`` returns after the first), written to ``results/<name>.{md,csv}``. Rows of
    ratios already in ``results/<name>.csv`` and not run again are kept (the table's command line is the latest
    one's), so a sweep can grow one ratio at a time.
    """
    import argparse
    import csv
    import time

    import numpy as np
    import torch

    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ratios", type=str, nargs="+", default=["0.5", "0.1", "0.02"],
                        help="target_entropy_ratio values, one row each: a number, or lin_0.5_0.1_1.0 for a linear "
                             "schedule from 0.5 to 0.1 over all steps")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--summary-only", action="store_true", help="write the table from the rows so far, run nothing")
    args = parser.parse_args()
    if args.summary_only:
        args.ratios = []
    for spec in args.ratios:
        try:
            parse_ratio(spec)
        except argparse.ArgumentTypeError as error:
            parser.error(f"--ratios: {error}")
    torch.set_num_threads(1)
    columns = ["target_entropy_ratio", "seeds", score_column, "per_seed", "reaches_90", *extra_columns,
               "seconds_per_run", "date"]
    previous = RESULTS / f"{name}.csv"
    rows = []
    if previous.exists():
        with open(previous, newline="") as f:
            rows = [r for r in csv.DictReader(f) if r["target_entropy_ratio"] not in args.ratios]
    for spec in args.ratios:
        begin = time.perf_counter()
        results = np.array([run(parse_ratio(spec), seed) for seed in args.seeds]).reshape(len(args.seeds), -1) * scale
        scores = results[:, 0]
        rows.append({**{column: f"{results[:, 1 + i].mean():.1f} ± {results[:, 1 + i].std():.1f}"
                        for i, column in enumerate(extra_columns)}, "target_entropy_ratio": spec, "seeds": len(scores),
                     score_column: f"{scores.mean():.1f} ± {scores.std():.1f}",
                     "per_seed": " / ".join(f"{s:.1f}" for s in scores), "reaches_90": int((scores >= 90).sum()),
                     "seconds_per_run": f"{(time.perf_counter() - begin) / len(scores):.0f}",
                     "date": datetime.date.today().isoformat()})
        print(rows[-1], flush=True)
    rows.sort(key=lambda row: _ratio_order(str(row["target_entropy_ratio"])))
    write_results(name, title, rows, columns, notes)
