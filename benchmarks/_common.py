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


def entropy_ratio_benchmark(description: str, run: Callable[[float, int], float], name: str, title: str,
                            score_column: str, notes: str, scale: float = 1.0) -> None:
    """
    The command line of a target-entropy sweep (``--ratios``, ``--seeds``): ``run(ratio, seed)`` for each pair on
    one torch thread, one row per ratio (``score_column``: mean ± std of the scores times ``scale``; the seeds'
    scores; how many reach 90; seconds per run), written to ``results/<name>.{md,csv}``.
    """
    import argparse
    import time

    import numpy as np
    import torch

    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ratios", type=float, nargs="+", default=[0.5, 0.1, 0.02])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for ratio in args.ratios:
        begin = time.perf_counter()
        scores = np.array([run(ratio, seed) for seed in args.seeds]) * scale
        rows.append({"target_entropy_ratio": ratio, "seeds": len(scores),
                     score_column: f"{scores.mean():.1f} ± {scores.std():.1f}",
                     "per_seed": " / ".join(f"{s:.1f}" for s in scores), "reaches_90": int((scores >= 90).sum()),
                     "seconds_per_run": f"{(time.perf_counter() - begin) / len(scores):.0f}"})
        print(rows[-1], flush=True)
    write_results(name, title, rows, ["target_entropy_ratio", "seeds", score_column, "per_seed", "reaches_90",
                                      "seconds_per_run"], notes)
