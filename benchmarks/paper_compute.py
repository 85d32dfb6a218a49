"""Table 4 on this machine: training time, peak memory and inference time of the runs paper_comparison.py made.

Reads ``results/paper_comparison_runs.csv`` (run ``paper_comparison.py`` first). Training time is the wall time of one
run (two runs shared the two cores, one torch thread each); peak memory is the run's process peak RSS; inference is
the median ``predict()`` latency and the time of a whole evaluation episode's decisions. The paper's Table 4 (GPUs)
stands beside.

Usage: python benchmarks/paper_compute.py
"""

from __future__ import annotations

import csv
from collections import defaultdict

import numpy as np

from _common import RESULTS, machine, write_results
from sb3_ecpp.paper import TABLE4


def main() -> None:
    import argparse

    argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    source = RESULTS / "paper_comparison_runs.csv"
    if not source.exists():
        raise SystemExit(f"{source} is missing: run python benchmarks/paper_comparison.py first")
    groups = defaultdict(list)
    with open(source) as f:
        for row in csv.DictReader(f):
            groups[(row["method"], row["E_max"], row["timesteps"])].append(row)
    rows = []
    for (method, max_energy, timesteps), runs in sorted(groups.items()):
        seconds = [float(r["train_seconds"]) for r in runs]
        memory = [float(r["peak_memory_mb"]) for r in runs]
        predict = [float(r["predict_ms"]) for r in runs]
        path = [float(r["path_length"]) for r in runs]
        rows.append({"hardware": f"this CPU ({method}, E_max {max_energy})", "runs": len(runs),
                     "timesteps": timesteps, "training_h": f"{np.mean(seconds) / 3600:.3f}",
                     "training_min": f"{np.mean(seconds) / 60:.1f} ± {np.std(seconds) / 60:.1f}",
                     "memory_gb": f"{np.max(memory) / 1024:.2f}",
                     "predict_ms": f"{np.median(predict):.2f}",
                     "inference_s_per_episode": f"{np.median(predict) * np.mean(path) / 1000:.2f}"})
    for hardware, (hours, memory, inference) in TABLE4.items():
        rows.append({"hardware": f"paper: {hardware}", "training_h": f"{hours}", "memory_gb": f"{memory}",
                     "inference_s_per_episode": f"{inference} (paper's 'inference time')"})
    columns = ["hardware", "runs", "timesteps", "training_h", "training_min", "memory_gb", "predict_ms",
               "inference_s_per_episode"]
    notes = f"""
This machine: {machine()}, no GPU. `memory_gb` is the largest peak RSS of the runs (the whole Python process:
interpreter, torch, replay buffer, envs). `inference_s_per_episode` = median predict latency x mean evaluation path
length (decisions only, no env time). The paper does not say what its inference time of 120-280 s measures.
"""
    path = write_results("paper_compute", "Compute cost (Table 4) on a 2-core CPU", rows, columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
