"""The paper's own system, trained for the paper's number of episodes on Maps 1-3: resumable across sessions.

Each run is `train_model(PRESETS["paper"], ...)`: the whole field in four planes, the conv + full attention + conv +
LSTM extractor, Table 1's settings, no masks (`--masks` for the same with action masks, `--energy` with the
robot's energy as a fifth plane, `--view egocentric` with the planes re-centred on the robot in a 9x9 window
(the package's recipe's view), `--extractor fast` for the pooled variant, `--dsac-variant` for one of
`discrete_sac_classic.py`'s critic targets and explorations, `--target-entropy-ratio` for another entropy target
than the preset's 0.5 (a number, or a schedule: `lin_0.5_0.1_0.5` anneals it to 0.1 over half of `--timesteps`),
each its own labelled run; a variant's layer-normed critics join the paper's network). A run stops after
`--episodes` training episodes (600) or `--timesteps` env steps (300 000), whichever comes first; a resumed run
obeys the bounds of the command that resumes it (`--timesteps 100000` ends it at 100 000 steps, a stated smaller
budget; a run complete at a smaller budget than the command's goes on from its latest checkpoint to the larger
one). Everything is on disk as it goes, under `runs/paper_system/<run>/`: checkpoints every `--eval-freq` steps
(the latest with its replay buffer, the best on 5 evaluation episodes) and `episodes.csv`, one row per training
episode. Stop it at any moment (Ctrl-C, SIGTERM,
`timeout`) and run the same command again: each run goes on from its latest checkpoint, finished runs are skipped.

`--report` writes `results/paper_system.{md,csv,png}` from what is on disk: per run the episodes and steps so far,
the failed training episodes (the paper's "violations": episodes that end stranded or with a violation), coverage
over the last 50 episodes and the training time, beside the paper's Table 3; the curves against episodes beside the
paper's reported convergence (400-600 episodes). The best checkpoint's 20-episode evaluation is added once a run is
complete, with the peak memory of the training process.

The table keeps the rows of runs that are no longer on disk (this machine keeps no run folder from one session to
the next), and `results/paper_system_episodes.csv` every training episode, so the curves are drawn from the
results alone.

Usage: python paper_system.py [--maps map1 map2 map3] [--train-freq 1] [--masks] [--extractor paper]
       python paper_system.py --maps map1 --extractor fast --train-freq 4 --dsac-variant centred_epsilon_greedy
       timeout 3h python paper_system.py --maps map1          # one session's share; run it again to go on
       python paper_system.py --report
"""

from __future__ import annotations

import argparse
import csv
import resource
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from _common import RESULTS, legend_below, write_results
from sb3_ecpp.callbacks import EpisodeLogCallback
from sb3_ecpp.checkpoints import checkpoint_state
from sb3_ecpp.paper import TABLE3
from sb3_ecpp.files import latest_checkpoint_set
from sb3_ecpp.recipe import PRESETS, TrainConfig
from sb3_ecpp.training import CHECKPOINTS, TrainingInterrupted, resume_training, train_model

RUNS = Path(__file__).resolve().parent / "runs" / "paper_system"
#: Per run: the best checkpoint's 20-episode evaluation and the peak memory.
EVALUATION = "evaluation.yaml"
#: Every training episode of every run, committed beside the table (the curves outlive the run folders).
EPISODES_FILE = "paper_system_episodes.csv"
EPISODE_COLUMNS = ["timestep", "episode", "return", "length", "coverage", "violations", "stranded", "success",
                   "collisions", "recharges", "path_length", "energy_used", "mission_time"]
#: Seed of the 20 evaluation episodes (the checkpoints' selection used seed + 10 000).
EVALUATION_SEED = 50_000


class StopAtBudget(BaseCallback):
    """Stop training once the episode log holds ``episodes`` rows or ``timesteps`` env steps are done (both counted
    across resumes, so a resumed run obeys the bounds of the command that resumes it)."""

    def __init__(self, log: EpisodeLogCallback, episodes: int, timesteps: int):
        super().__init__()
        self.log, self.limit, self.timesteps = log, episodes, timesteps

    def _on_step(self) -> bool:
        return self.log.episodes < self.limit and self.num_timesteps < self.timesteps


def learner_variants() -> Dict[str, Dict]:
    """``--dsac-variant``: the critic targets and explorations of ``discrete_sac_classic.py`` that leave the
    actor's network alone (a variant's critic options, such as layer norm, join the paper's network options)."""
    from discrete_sac_classic import variants_on_own_network

    return variants_on_own_network()


def run_name(map_name: str, args: argparse.Namespace) -> str:
    changes = (("_masks" if args.masks else "") + ("_energy" if args.energy else "")
               + ("_egocentric" if args.view == "egocentric" else ""))
    variant = f"_{args.dsac_variant}" if args.dsac_variant != "soft" else ""
    ratio = f"_ratio-{args.target_entropy_ratio}" if args.target_entropy_ratio else ""
    return f"{map_name}_{args.extractor}{changes}_tf{args.train_freq}_seed{args.seed}{variant}{ratio}"


def new_run_config(map_name: str, args: argparse.Namespace) -> TrainConfig:
    """The paper's preset with the command's changes, for a run from scratch: a variant's critic options join the
    paper's network options."""
    from discrete_sac_classic import options_and_critic_options

    variant, critic_options = options_and_critic_options(args.dsac_variant)
    if args.target_entropy_ratio:
        variant["target_entropy_ratio"] = args.target_entropy_ratio  # kept as written: config.yaml holds it
    config = PRESETS["paper"].replace(extractor=args.extractor, view=args.view, eval_freq=args.eval_freq,
                                      eval_episodes=5, observation_mode="energy" if args.energy else "paper",
                                      overrides=dict(variant, train_freq=args.train_freq, use_masking=args.masks),
                                      env={"map": map_name}, timesteps=args.timesteps, seed=args.seed)
    if critic_options:
        network = {**config.hyperparameters()["policy_kwargs"], **critic_options}
        config = config.replace(overrides={**config.overrides, "policy_kwargs": network})
    return config


def train(map_name: str, args: argparse.Namespace) -> None:
    out = RUNS / run_name(map_name, args)
    config_file = out / "config.yaml"
    status = (yaml.safe_load(config_file.read_text()) or {}).get("status") if config_file.exists() else None
    latest = latest_checkpoint_set(out / CHECKPOINTS) if status is not None else None
    if status == "complete" and not within_budget(out, latest, args):
        print(f"{out.name}: complete")
        if not (out / EVALUATION).exists():
            evaluate_best(out, peak_rss_gb=None)  # trained by an earlier process: its memory is not known here
        return
    log = EpisodeLogCallback(out / "episodes.csv")
    callbacks = [log, StopAtBudget(log, args.episodes, args.timesteps)]
    if status == "complete":  # stopped by a smaller budget than this command's: it goes on to this one
        print(f"{out.name}: complete below this command's budget; going on from its latest checkpoint")
        (out / EVALUATION).unlink(missing_ok=True)  # of the weights that stopped there
        resume_training(out, progress_bar=True, callbacks=callbacks, timesteps=args.timesteps)
    elif status in ("running", "interrupted") and latest is not None:
        print(f"{out.name}: resuming from its latest checkpoint")
        resume_training(out, progress_bar=True, callbacks=callbacks)
    else:
        print(f"{out.name}: training from scratch")
        train_model(new_run_config(map_name, args), out, progress_bar=True, callbacks=callbacks)
    evaluate_best(out, peak_rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6)


def within_budget(out: Path, latest: Optional[Path], args: argparse.Namespace) -> bool:
    """Whether a complete run stopped below this command's ``--episodes`` and ``--timesteps`` (an earlier command
    gave it a smaller budget), so that it can go on from its latest checkpoint set."""
    if latest is None or not (out / "episodes.csv").exists():
        return False
    with open(out / "episodes.csv") as f:
        episodes = max(sum(1 for _ in f) - 1, 0)
    step = int(checkpoint_state(latest).get("step", 0))
    return episodes < args.episodes and step < args.timesteps


def evaluate_best(out: Path, peak_rss_gb: Optional[float]) -> Dict:
    """The best checkpoint (``model.zip`` of a complete run) on 20 episodes, and the training process's peak
    memory (None: unknown), into ``out/evaluation.yaml``."""
    from sb3_ecpp.evaluation import evaluate
    from sb3_ecpp.training import TrainedPolicy

    policy = TrainedPolicy.load(out)
    env_kwargs = {k: v for k, v in (policy.config.get("env_kwargs") or {}).items() if k == "map"}
    result = evaluate(policy.model, policy.env_factory(env_kwargs), n_episodes=20, seed=EVALUATION_SEED,
                      deterministic=policy.deterministic, progress_bar=True)
    summary = {f"best_{k}": round(float(result.summary[k].mean), 3)
               for k in ("coverage_pct", "violations", "stranded", "success", "path_length")}
    summary["peak_rss_gb"] = "" if peak_rss_gb is None else round(peak_rss_gb, 2)
    (out / EVALUATION).write_text(yaml.safe_dump(summary, sort_keys=False))
    print(f"{out.name}: complete; best checkpoint on 20 episodes {summary}")
    return summary


def run_rows(folder: Path) -> Optional[Tuple[Dict, List[Dict]]]:
    """One run folder's summary row and its episodes (None before its first episode)."""
    with open(folder / "episodes.csv") as f:
        episodes = list(csv.DictReader(f))
    if not episodes:
        return None
    coverage = np.array([float(e["coverage"]) for e in episodes]) * 100
    failed = sum(float(e["violations"]) > 0 or float(e["stranded"]) > 0 for e in episodes)
    config = yaml.safe_load((folder / "config.yaml").read_text()) or {}
    latest = latest_checkpoint_set(folder / CHECKPOINTS)
    seconds = (config.get("train_seconds") if config.get("status") == "complete" else
               checkpoint_state(latest).get("train_seconds") if latest else None)
    arguments = config.get("arguments") or {}
    paper = TABLE3.get((arguments.get("env_kwargs") or {}).get("map", ""), {}).get("discrete_sac", ("", "", "", ""))
    best = yaml.safe_load((folder / EVALUATION).read_text()) if (folder / EVALUATION).exists() else {}
    row = dict(run=folder.name, status=config.get("status", "?"), episodes=len(episodes),
               timesteps=episodes[-1]["timestep"], failed_episodes=failed,
               failed_pct=f"{100 * failed / len(episodes):.1f}", coverage_last50_pct=f"{coverage[-50:].mean():.1f}",
               train_hours=f"{float(seconds) / 3600:.2f}" if seconds else "",
               best_coverage_pct=best.get("best_coverage_pct", ""), best_violations=best.get("best_violations", ""),
               best_path=best.get("best_path_length", ""), peak_rss_gb=best.get("peak_rss_gb", ""),
               paper_coverage_pct=paper[0], paper_violations=paper[2],
               coverage_below_paper_pp=(f"{float(paper[0]) - float(best['best_coverage_pct']):.1f}"
                                        if paper[0] != "" and "best_coverage_pct" in best else ""))
    return row, [dict(run=folder.name, **e) for e in episodes]


def report() -> None:
    """The results from the runs on disk, and from the committed results for runs no longer on disk (a run
    folder is not committed: its checkpoints and replay buffer are too large)."""
    import matplotlib.pyplot as plt

    rows: Dict[str, Dict] = {}
    episodes: Dict[str, List[Dict]] = {}
    if (RESULTS / "paper_system.csv").exists():
        rows = {r["run"]: r for r in csv.DictReader(open(RESULTS / "paper_system.csv"))}
    if (RESULTS / EPISODES_FILE).exists():
        for e in csv.DictReader(open(RESULTS / EPISODES_FILE)):
            episodes.setdefault(e["run"], []).append(e)
    for folder in sorted(p for p in RUNS.iterdir() if (p / "episodes.csv").exists()) if RUNS.exists() else []:
        run = run_rows(folder)
        if run is not None:
            rows[folder.name], episodes[folder.name] = run
    if not rows:
        raise SystemExit(f"no runs under {RUNS} yet")
    columns = ["run", "status", "episodes", "timesteps", "failed_episodes", "failed_pct", "coverage_last50_pct",
               "train_hours", "best_coverage_pct", "best_violations", "best_path", "peak_rss_gb",
               "paper_coverage_pct", "paper_violations", "coverage_below_paper_pp"]
    write_results("paper_system", "The paper's system at the paper's budget", list(rows.values()), columns, notes=f"""
Runs of `paper_system.py` as far as they have got (runs no longer on disk keep the rows and curves written before).
`failed_episodes`: training episodes that ended stranded or with a violation (the paper's "violations" count failed
episodes over the whole training run, Table 3); `coverage_last50_pct`: mean coverage of the last 50 training
episodes; `train_hours`: training time on one CPU core; `best_*`: the best checkpoint (5 evaluation episodes every
5 000 steps) on 20 evaluation episodes once the run is complete, as the paper's Table 3 reports its final policy;
`peak_rss_gb`: peak memory of the training process; `coverage_below_paper_pp`: the paper's coverage minus the best
checkpoint's, in percentage points. The paper: Table 3's DiscreteSAC row for the map, trained on an
RTX 3090 in 1.8 h with 2.5 GB (Table 4), its curves settling after 400-600 episodes (Figures 3-4). Every training
episode: `{EPISODES_FILE}`; picture: `paper_system.png`.
""")
    with open(RESULTS / EPISODES_FILE, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["run"] + EPISODE_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for run in rows:
            writer.writerows(episodes.get(run, []))
    plot_curves(plt, {name: episodes[name] for name in rows if episodes.get(name)})


def plot_curves(plt, episodes: Dict[str, List[Dict]]) -> None:
    """``results/paper_system.png``: one column per map, coverage above and return below (20-episode means), one
    colour per setting (the run's name without its map) in every column, beside the paper's Table 3 coverage."""
    maps = sorted({name.split("_")[0] for name in episodes})
    settings = sorted({name.split("_", 1)[1] for name in episodes})
    colours = {setting: plt.get_cmap("tab20")(i % 20) for i, setting in enumerate(settings)}
    fig, axes = plt.subplots(2, len(maps), figsize=(4.6 * len(maps), 6.5), sharex=True, squeeze=False)
    for column, map_name in enumerate(maps):
        coverage_axes, return_axes = axes[0, column], axes[1, column]
        for name in (n for n in episodes if n.split("_")[0] == map_name):
            coverage = np.array([float(e["coverage"]) for e in episodes[name]]) * 100
            returns = np.array([float(e["return"]) for e in episodes[name]])
            window = min(20, len(coverage))
            smooth = lambda v: np.convolve(v, np.ones(window) / window, mode="valid")  # noqa: E731
            steps = np.arange(window, len(coverage) + 1)
            colour = colours[name.split("_", 1)[1]]
            coverage_axes.plot(steps, smooth(coverage), color=colour, linewidth=1)
            return_axes.plot(steps, smooth(returns), color=colour, linewidth=1)
        reported = TABLE3.get(map_name, {}).get("discrete_sac")
        if reported:
            coverage_axes.axhline(float(reported[0]), color="black", linestyle="--", linewidth=0.9)
            coverage_axes.text(5, float(reported[0]) + 1, f"paper: {reported[0]} % (Table 3)", fontsize=7)
        coverage_axes.set_title(map_name)
        coverage_axes.set_ylim(0, 102)
        for panel in (coverage_axes, return_axes):
            panel.axvspan(400, 600, color="grey", alpha=0.15)
        return_axes.set_xlabel("training episode")
    axes[0, 0].set_ylabel("coverage % (20-episode mean)")
    axes[1, 0].set_ylabel("episode return (20-episode mean)")
    handles = [plt.Line2D([], [], color=colours[setting], linewidth=2) for setting in settings]
    handles += [plt.Line2D([], [], color="black", linestyle="--", linewidth=0.9),
                plt.Rectangle((0, 0), 1, 1, color="grey", alpha=0.15)]
    labels = settings + ["the paper's coverage on the map (Table 3)", "the paper: converged by 400-600 episodes"]
    legend_below(fig, handles, labels, columns=2)
    fig.savefig(RESULTS / "paper_system.png", dpi=90)


def check_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse a map that does not load and a budget that is not positive before any run folder is made."""
    from sb3_ecpp.envs import MapError
    from sb3_ecpp.envs.maps import load_map

    for map_name in args.maps:
        try:
            load_map(map_name)
        except MapError as error:
            parser.error(f"--maps {map_name}: {error}")
    if args.target_entropy_ratio is not None:
        from sb3_ecpp.discrete_sac.discrete_sac import check_settings
        from sb3_ecpp.recipe import target_entropy_ratio_setting

        try:
            ratio = target_entropy_ratio_setting(args.target_entropy_ratio)
        except ValueError as error:
            parser.error(f"--target-entropy-ratio: {error}")
        try:
            check_settings(target_entropy_ratio=ratio)  # the constructor's range, before any run folder is made
        except ValueError:
            parser.error(f"--target-entropy-ratio must stay in (0, 1], got {args.target_entropy_ratio}")
    for flag in ("episodes", "timesteps", "train_freq", "eval_freq"):
        if getattr(args, flag) < 1:
            parser.error(f"--{flag.replace('_', '-')} must be a whole number >= 1, got {getattr(args, flag)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["map1", "map2", "map3"],
                        help="the paper's maps to train on, one run each (default map1 map2 map3)")
    parser.add_argument("--episodes", type=int, default=600, help="training episodes per run (default 600, the paper's)")
    parser.add_argument("--timesteps", type=int, default=300_000,
                        help="env steps per run at most, whichever bound comes first (default 300000)")
    parser.add_argument("--train-freq", type=int, default=1, help="env steps per gradient step (the paper: 1)")
    parser.add_argument("--extractor", choices=["paper", "fast"], default="paper",
                        help="paper: conv + full self-attention + conv + LSTM (default); fast: the same with attention "
                             "over pooled cells")
    parser.add_argument("--masks", action="store_true", help="the same system with action masks")
    parser.add_argument("--energy", action="store_true",
                        help="the same system with the robot's energy as a fifth input plane (the paper's four "
                             "planes do not show it)")
    parser.add_argument("--eval-freq", type=int, default=5_000,
                        help="env steps between two checkpoints and 5-episode evaluations (default 5000)")
    parser.add_argument("--seed", type=int, default=0, help="training seed, part of the run's name (default 0)")
    parser.add_argument("--view", choices=["global", "egocentric"], default="global",
                        help="what the policy sees: the whole field (the paper's, default) or a 9x9 window centred "
                             "on the robot (the package's recipe's view; the extractor's kernel is then 3)")
    parser.add_argument("--dsac-variant", choices=sorted(learner_variants()), default="soft", metavar="VARIANT",
                        help="DiscreteSAC's critic target and exploration, as in discrete_sac_classic.py "
                             "(default soft: the paper's SAC; one of %(choices)s); a run of its own, named after it")
    parser.add_argument("--target-entropy-ratio", default=None, metavar="RATIO",
                        help="DiscreteSAC's target_entropy_ratio instead of the paper preset's 0.5: a number, or "
                             "lin_START_END_FRACTION to anneal it linearly from START to END over that fraction of "
                             "--timesteps (e.g. lin_0.5_0.1_0.5); a run of its own, named after it")
    parser.add_argument("--report", action="store_true", help="write the results from the runs on disk")
    args = parser.parse_args()
    if args.report:
        report()
        return
    check_arguments(parser, args)
    torch.set_num_threads(1)
    try:
        for map_name in args.maps:
            train(map_name, args)
    except TrainingInterrupted as stopped:
        print(f"stopped and saved: {stopped}; run the same command again to go on")


if __name__ == "__main__":
    main()
