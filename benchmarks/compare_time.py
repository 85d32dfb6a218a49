"""How long the main job takes: `sb3-ecpp compare` with its defaults, alone and beside one busy process.

Each run is the command a new user types (`sb3-ecpp compare --out DIR`, plus `--threads N`), timed from outside:
wall time, the CPU time it used, and the DiscreteSAC row it produced (the table must not depend on the threads).
"Busy" runs start one process that spins on a core for the whole run, as another job on the machine would.

Usage: python compare_time.py [--threads 1 2] [--conditions alone busy]
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import write_results

SPIN = "while True: pass"


def run_compare(threads: int, busy: bool, folder: Path) -> dict:
    spinner = subprocess.Popen([sys.executable, "-c", SPIN]) if busy else None
    try:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        begin = time.perf_counter()
        out = folder / f"compare_t{threads}_{'busy' if busy else 'alone'}"
        done = subprocess.run(["sb3-ecpp", "compare", "--out", str(out), "--threads", str(threads)],
                              capture_output=True, text=True)
        wall = time.perf_counter() - begin
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()
    if done.returncode != 0:
        raise RuntimeError(f"sb3-ecpp compare failed: {done.stderr[-2000:]}")
    rows = {r["method"]: r for r in csv.DictReader(open(out / "comparison.csv"))}
    sac = rows["discrete_sac"]
    title = (out / "comparison.md").read_text().splitlines()[0]
    train_s = title.split(", ")[-1].split(" s)")[0] if " s)" in title else ""
    return dict(threads=threads, condition="beside one busy process" if busy else "alone",
                wall_s=f"{wall:.0f}", wall_min=f"{wall / 60:.2f}",
                cpu_s=f"{(after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime):.0f}",
                train_s=train_s, sac_coverage_pct=f"{float(sac['coverage_pct_mean']):.2f}",
                sac_path=f"{float(sac['path_length_mean']):.1f}", greedy_path=rows["greedy"]["path_length_mean"],
                tour_path=rows["tour"]["path_length_mean"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="torch thread counts to time (default 1 2)")
    parser.add_argument("--conditions", nargs="+", choices=["alone", "busy"], default=["alone", "busy"],
                        help="time with the machine otherwise idle, or with a busy process on the other core (default both)")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for condition in args.conditions:
            for threads in args.threads:
                row = run_compare(threads, condition == "busy", Path(folder))
                print(row, flush=True)
                rows.append(row)
    columns = ["threads", "condition", "wall_s", "wall_min", "cpu_s", "train_s", "sac_coverage_pct", "sac_path",
               "greedy_path", "tour_path"]
    write_results("compare_time", "`sb3-ecpp compare` with its defaults: time alone and beside a busy process", rows,
                  columns, notes=f"""
One run per row of `sb3-ecpp compare --out DIR --threads N` (map1, E_max 100, {os.cpu_count()} cores): `wall_s` from
start to the written table, `cpu_s` the CPU time the command used (user + system), `train_s` DiscreteSAC's training
time from the table's title. "beside one busy process": another process spins on one core for the whole run.
`sac_path`, `greedy_path`, `tour_path`: mean path lengths in the table, the same whatever the thread count.
""")


if __name__ == "__main__":
    main()
