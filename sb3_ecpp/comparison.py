"""
Compare methods with one evaluation: DiscreteSAC trained on a map beside every planner (:func:`compare_methods`,
what ``sb3-ecpp compare`` runs), tables (Markdown, CSV) and pictures (paths side by side, what differs).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

from sb3_ecpp.envs.render import draw_episode
from sb3_ecpp.evaluation import EvaluationResult, RecordedEpisode, evaluate, record_episode
from sb3_ecpp.files import atomic_write, atomic_write_text
from sb3_ecpp.paper import paper_cell

#: The planners every comparison runs beside the learned policy, in table order.
COMPARED_PLANNERS = ("rrt", "aco", "pso", "greedy", "boustrophedon", "tour", "tour_quality")
#: The same without the tour planner: the heuristics the paper's tables compare (and greedy, boustrophedon).
HEURISTIC_PLANNERS = tuple(name for name in COMPARED_PLANNERS if not name.startswith("tour"))

#: Where :func:`compare_methods` keeps each method's evaluation as it finishes (``<name>.json``).
METHODS_FOLDER = "methods"


def _train_or_resume(env_kwargs: Dict[str, Any], timesteps: int, run: Path, training_kwargs: Dict[str, Any],
                     log: Callable[[str], None], trusted: bool = True):
    """DiscreteSAC for the comparison: the finished run in ``run`` if there is one, resumed if interrupted."""
    from sb3_ecpp.files import latest_checkpoint_set
    from sb3_ecpp.training import CHECKPOINTS, TrainedPolicy, bare_run, resume_training, train_model

    config_file = run / "config.yaml"
    status = (yaml.safe_load(config_file.read_text()) or {}).get("status") if config_file.exists() else None
    if status == "complete":
        log(f"DiscreteSAC: the finished run in {run} is used")
        return TrainedPolicy.load(run, device=training_kwargs.get("device", "auto"), trusted=trusted)
    if status in ("running", "interrupted") and latest_checkpoint_set(run / CHECKPOINTS) is not None:
        log(f"DiscreteSAC: resuming the run in {run} from its latest checkpoint")
        model, config = resume_training(run, device=training_kwargs.get("device", "auto"),
                                        progress_bar=training_kwargs.get("progress_bar", False),
                                        tensorboard_log=training_kwargs.get("tensorboard_log"), trusted=trusted)
    else:
        config, options = bare_run("discrete_sac", env_kwargs, timesteps, training_kwargs)
        model, config = train_model(config, run, **options)
    return TrainedPolicy(model, config)


def compare_methods(
    env_kwargs: Dict[str, Any],
    out: Path,
    timesteps: int,
    training_kwargs: Optional[Dict[str, Any]] = None,
    planners: Sequence[str] = COMPARED_PLANNERS,
    episodes: int = 20,
    sac_episodes: int = 5,
    seed: int = 0,
    map_label: str = "",
    provenance: str = "",
    progress_bar: bool = False,
    log: Callable[[str], None] = print,
    trusted: bool = True,
) -> Tuple[List[Dict[str, Any]], Dict[str, RecordedEpisode]]:
    """
    Train DiscreteSAC on ``env_kwargs`` and evaluate it beside every planner with the same :func:`evaluate`.

    Nothing is lost: the training run lives in ``out/discrete_sac`` (checkpoints as in
    :func:`~sb3_ecpp.training.train_model`) and each method's evaluation goes to ``out/methods/<name>.json`` as it
    finishes. Called again on the same ``out`` it picks up there: a finished training run is loaded, an
    interrupted one resumed, and methods already evaluated are read back, not run again.

    :param env_kwargs: the env (:class:`~sb3_ecpp.envs.EnergyCoverageEnv` keyword arguments)
    :param out: the output folder: ``comparison.md``, ``comparison.csv``, ``comparison.png`` at the end
    :param timesteps: DiscreteSAC's training steps
    :param training_kwargs: the run's :class:`~sb3_ecpp.recipe.TrainConfig` fields (seed, demonstrations, view,
        ...; the others are those of ``TrainConfig.bare("discrete_sac")``) and the options of
        :func:`~sb3_ecpp.training.train_model` (:data:`~sb3_ecpp.training.RUN_OPTIONS`)
    :param planners: the planners compared (names of :data:`~sb3_ecpp.planners.PLANNERS`)
    :param episodes: evaluation episodes per planner
    :param sac_episodes: evaluation episodes of DiscreteSAC
    :param seed: the evaluation seed (episode ``k`` of each method sees the same field and start)
    :param map_label: the map's name in the tables and the paper's column
    :param provenance: the lines saying how the table was made
    :param progress_bar: bars over the training and the evaluations
    :param log: where progress lines go
    :param trusted: False: load a training run found in ``out`` (SB3 zips, a replay buffer: pickles) only if this
        user's sb3-ecpp wrote it (:mod:`sb3_ecpp.trust`)
    :return: the table rows and one recorded episode per method
    """
    from sb3_ecpp.envs import EnergyCoverageEnv
    from sb3_ecpp.planners import PLANNERS, lower_bound
    from sb3_ecpp.planners.walks import moves_per_charge
    from sb3_ecpp.recipe import make_env_factory

    out = Path(out)
    saved = out / METHODS_FOLDER
    saved.mkdir(parents=True, exist_ok=True)
    world = EnergyCoverageEnv(**env_kwargs)  # a bad map or argument fails here, before any training
    unknown = [name for name in planners if name not in PLANNERS]
    if unknown:
        raise ValueError(f"unknown planners {unknown}; known: {', '.join(PLANNERS)}")
    trained = _train_or_resume(env_kwargs, timesteps, out / "discrete_sac", dict(training_kwargs or {}), log, trusted)
    # each method built only when it runs, with the env it reads and whether it acts greedily
    methods: Dict[str, Tuple[Callable[[], Any], Any, int, bool]] = {
        "discrete_sac": (lambda: trained.model, trained.env_factory(env_kwargs), sac_episodes, trained.deterministic)}
    for name in planners:
        methods[name] = (lambda name=name: PLANNERS[name](EnergyCoverageEnv(**env_kwargs), seed=seed),
                         make_env_factory(env_kwargs), episodes, True)
    results: Dict[str, EvaluationResult] = {}
    recorded: Dict[str, RecordedEpisode] = {}
    for name, (build, factory, n_episodes, deterministic) in methods.items():
        path = saved / f"{name}.json"
        if path.exists():
            try:
                data = json.loads(path.read_text())
                if data.get("episodes_asked") == n_episodes and data.get("seed") == seed:
                    results[name] = EvaluationResult.from_dict(data["result"])
                    recorded[name] = RecordedEpisode.from_dict(data["recorded"])
                    log(f"{name}: evaluated already ({path})")
                    continue
            except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError) as error:
                log(f"{name}: {path} is damaged ({type(error).__name__}: {str(error).splitlines()[0][:80]}); "
                    f"evaluating it again")
        method = build()
        log(f"Evaluating {name} on {n_episodes} episodes ...")
        results[name] = evaluate(method, factory, n_episodes=n_episodes, seed=seed, progress_bar=progress_bar,
                                 deterministic=deterministic)
        if hasattr(method, "reset"):
            method.reset()
        recorded[name] = record_episode(method, factory, seed=seed, deterministic=deterministic)
        atomic_write_text(path, json.dumps({"episodes_asked": n_episodes, "seed": seed,
                                            "result": results[name].to_dict(), "recorded": recorded[name].to_dict()}))
    moves = moves_per_charge(world.max_energy, world.energy_per_move, world.min_energy)
    rows = comparison_rows(results, map_label, None if world.random_map else lower_bound(world.grid_map, moves))
    config = trained.config
    demos = config.get("demonstrations") or {}
    demo_text = (f", starting from {demos['episodes']} greedy-planner episode{'s' if demos['episodes'] > 1 else ''}"
                 if demos else "")
    title = (f"DiscreteSAC ({config.get('timesteps', timesteps)} steps{demo_text}, "
             f"{config.get('train_seconds', 0):.0f} s) and planners on {map_label}")
    write_comparison(rows, out, title, provenance)
    plot_comparison(recorded, rows, out / "comparison.png")
    return rows, recorded

TABLE_METRICS = ("coverage_pct", "violations", "stranded", "success", "path_length", "path_ratio", "recharges",
                 "turns", "turns_per_100_moves", "energy_efficiency_pct", "mission_time", "return")


def comparison_rows(results: Dict[str, EvaluationResult], map_name: str,
                    bound: Optional[int] = None) -> List[Dict[str, Any]]:
    """
    One row per method: ``mean ± std`` of each metric, its mean and 95 % half-width, and the paper's cell.

    :param bound: a lower bound on the path (:func:`sb3_ecpp.planners.lower_bound`); adds ``gap_to_bound_pct``,
        how much longer than that bound the mean path is
    """
    rows = []
    for method, result in results.items():
        row: Dict[str, Any] = {"method": method, "episodes": len(result.episodes)}
        for metric in TABLE_METRICS:
            stat = result.summary[metric]
            row[metric] = f"{stat.mean:.2f} ± {stat.std:.2f}"
            row[f"{metric}_mean"] = stat.mean
            row[f"{metric}_ci95"] = stat.ci95
        row["lower_bound"] = bound if bound is not None else ""
        row["gap_to_bound_pct"] = f"{100 * (row['path_length_mean'] / bound - 1):.1f}" if bound else ""
        row["seconds_per_episode"] = f"{result.wall_time_s / max(len(result.episodes), 1):.2f}"
        row["paper_coverage_violations"] = paper_cell(map_name, method)
        rows.append(row)
    return rows


def write_table(folder: Path, name: str, title: str, provenance: str, rows: List[Dict[str, Any]],
                columns: Sequence[str], notes: str = "", csv_columns: Optional[Sequence[str]] = None) -> Path:
    """
    ``folder/name.csv`` (``csv_columns``, default ``columns``) and ``folder/name.md``: the title, how the table was
    made, the table of ``columns`` and the notes. The one writer of every results table of the package and its
    benchmarks.

    :return: the Markdown file
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    def write_csv(path: Path) -> None:
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(csv_columns or columns))
            writer.writeheader()
            for row in rows:
                writer.writerow({c: row.get(c, "") for c in (csv_columns or columns)})

    atomic_write(folder / f"{name}.csv", write_csv)
    lines = [f"# {title}", "", provenance, "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(str(row.get(c, "")) for c in columns) + " |" for row in rows]
    if notes:
        lines += ["", notes.strip()]
    return atomic_write_text(folder / f"{name}.md", "\n".join(lines) + "\n")


def write_comparison(rows: List[Dict[str, Any]], out: Path, title: str, provenance: str) -> None:
    """``comparison.csv`` (every column) and ``comparison.md`` (the readable ones)."""
    shown = ["method", "episodes", "coverage_pct", "violations", "stranded", "success", "path_length",
             "gap_to_bound_pct", "recharges", "turns", "energy_efficiency_pct", "seconds_per_episode",
             "paper_coverage_violations"]
    bound = rows[0]["lower_bound"]
    notes = ("Values are mean ± std over the episodes; `comparison.csv` adds 95 % confidence half-widths. "
             f"`gap_to_bound_pct`: how much longer the mean path is than the proven lower bound ({bound} moves; "
             "`sb3_ecpp.planners.lower_bound`). `tour` and `tour_quality` are the tour planner's fast and quality "
             "settings. `paper_coverage_violations` is the paper's Table 3 (coverage % / violations, 20 runs).")
    write_table(out, "comparison", title, provenance, rows, shown, notes, csv_columns=list(rows[0]))


def plot_comparison(paths: Dict[str, RecordedEpisode], rows: List[Dict[str, Any]], filename: Path) -> None:
    """
    Paths side by side (one episode per method) above what differs between methods: the path against the lower
    bound (coverage and violations written on the bars), the recharges, and the mission time.
    """
    import matplotlib.pyplot as plt

    n = len(paths)
    figure = plt.figure(figsize=(max(3.0 * n, 12), 7.5))
    grid = figure.add_gridspec(2, 3 * n, height_ratios=[3, 2])
    for i, (method, episode) in enumerate(paths.items()):
        axes = figure.add_subplot(grid[0, 3 * i : 3 * i + 3])
        info = episode.info
        draw_episode(axes, episode.grid_map, episode.trajectory, episode.covered, episode.recharge_points,
                     title=f"{method}\n{100 * info['coverage']:.0f}% cov, {info['path_length']} moves")
        axes.set_xticks([])
        axes.set_yticks([])
    names = [r["method"] for r in rows]
    x = np.arange(len(names))
    bound = rows[0]["lower_bound"] or None
    path = [r["path_length_mean"] / bound if bound else r["path_length_mean"] for r in rows]
    panels = [
        ("path / lower bound" if bound else "path length (moves)", path, "tab:blue"),
        ("recharges", [r["recharges_mean"] for r in rows], "tab:green"),
        ("mission time (steps + charging)", [r["mission_time_mean"] for r in rows], "tab:purple"),
    ]
    third = max(n, 1)
    for k, (label, values, colour) in enumerate(panels):
        axes = figure.add_subplot(grid[1, k * third : (k + 1) * third])
        axes.bar(x, values, 0.6, color=colour)
        axes.set_xticks(x, names, rotation=45, ha="right")
        axes.set_title(label)
        if k == 0:
            low = min(values)
            axes.set_ylim(0.95 * low if bound else 0, 1.05 * max(values))
            for xi, value, row in zip(x, values, rows):
                text = f"{row['coverage_pct_mean']:.0f}%"
                if row["violations_mean"] > 0:
                    text += f"\n{row['violations_mean']:.0f} viol."
                axes.text(xi, value, text, ha="center", va="bottom", fontsize=7,
                          color="tab:red" if row["violations_mean"] > 0 or row["coverage_pct_mean"] < 100 else "black")
    figure.tight_layout()
    figure.savefig(filename, dpi=110)
    plt.close(figure)
