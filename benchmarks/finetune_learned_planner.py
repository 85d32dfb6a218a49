"""Fine-tune the cloned learned planner with Soft Actor-Critic: can RL make it walk shorter than its clone?

Starts from a cloned policy (default: the shipped `learned-planner-v1`, cloned from the tour guide with one DAgger
round and 0 RL steps), gives the model the same tour-guide demonstrations again (recorded in chunks under
``--demonstrations-dir`` with the seeds `train_learned_planner.py` uses, so the shipped run's are reproduced; they
fill the replay buffer and feed the cloning term ``bc_coef``), and goes on with DiscreteSAC on the target-choice env
(random 15x15 fields, a battery drawn from [35, 100] per episode, the shortening reward ``new cells - moves``, masks).

Every ``--eval-freq`` decisions the policy's plain walk (no search) is measured on ``--val-fields`` validation fields
at E_max 40 (generator seeds 20000+: neither training fields nor the 10000+ fields `beat_greedy.py --ablation`
reports on) as the mean over fields of its path divided by the greedy planner's; the best is kept as
``OUT/best_model.zip`` and every evaluation is a row of ``OUT/curve.csv``. The first row (step 0) is the clone.
The run writes a checkpoint set at each evaluation and resumes from the latest (Ctrl-C / SIGTERM save too).
Then `beat_greedy.py --ablation --maps 50 --e-max 40 --ablation-models cloned=learned-planner-v1
finetuned=OUT/best_model.zip` compares the two on the unseen test fields.

Changes to try, one flag each: ``--dsac-variant`` (a critic target / exploration of `discrete_sac_classic.py`),
``--actor-learning-starts`` (the critics warm up on the cloned policy before the actor moves), ``--ent-coef``
(SAC's ``auto`` starts the temperature at 1, far above the reward's scale here), ``--learning-rate`` (the actor's,
the critics keep ``--critic-learning-rate``), ``--bc-coef``, ``--train-freq`` (decisions per gradient step: more
episodes for the same time).

``--self-imitation-rounds R`` replaces SAC by R rounds of self-imitation: the model's best of 1 + 7 tries (its
greedy walk and 7 sampled at temperature 0.3, the learned planner's search) on ``--search-episodes`` training
episodes, cloned into the actor with what it was cloned on before (`collect_search_demonstrations`).

Usage: python finetune_learned_planner.py --timesteps 30000 --out runs/finetune/plain
       python finetune_learned_planner.py --timesteps 30000 --actor-learning-starts 10000 --ent-coef auto_0.01 \\
           --out runs/finetune/warmup_low_temperature
       python finetune_learned_planner.py --self-imitation-rounds 2 --out runs/finetune/self_imitation
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path
from typing import Any, Dict, Optional

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from tqdm import tqdm

from _common import append_row, provenance, read_rows
from beat_greedy import ablation_episode, ablation_fields
from discrete_sac_classic import options_and_critic_options, variants_on_own_network
from train_learned_planner import RUNS, recorded_in_chunks
from sb3_ecpp import DiscreteSAC
from sb3_ecpp.checkpoints import LatestCheckpoint, StopOnSignal, load_latest
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.files import atomic_write_text
from sb3_ecpp.planners import LearnedPlanner
from sb3_ecpp.planners.learned.training import (
    LEARNED_PLANNER_HYPERPARAMETERS,
    collect_search_demonstrations,
    concatenate_demonstrations,
    make_target_env,
)
from sb3_ecpp.trust import write_signed

#: Validation fields: generator seeds from here on (beat_greedy's test fields start at 10 000)
VALIDATION_SEED = 20_000
VALIDATION_E_MAX = 40.0
CURVE_FIELDS = ("step", "vs_greedy", "path", "coverage_pct", "stranded", "seconds", "best")


def validation_fields(n: int) -> list:
    """``n`` random 15x15 fields (seeds 20000+) the validation battery can cover."""
    return ablation_fields(n, VALIDATION_E_MAX, first_seed=VALIDATION_SEED)


def plain_walk(grid_map, model: Any = None) -> Dict[str, float]:
    """One episode of the choice env on ``grid_map`` at the validation battery, driven by ``model``'s greedy
    choice (None: the first candidate, which is the greedy planner's walk)."""
    if model is None:
        return ablation_episode(grid_map, VALIDATION_E_MAX, "first candidate", {}, seed=0)
    return ablation_episode(grid_map, VALIDATION_E_MAX, "model", {"model": model}, seed=0)


class ValidationWalks(BaseCallback):
    """Every ``every`` steps: the plain walk on the validation fields; the best model (shortest mean ratio to
    greedy, every field covered, none stranded) is written to ``out/best_model.zip``, each evaluation appended to
    ``out/curve.csv``."""

    def __init__(self, out: Path, fields: list, every: int):
        super().__init__()
        self.out, self.fields, self.every = out, fields, int(every)
        self.greedy = np.array([plain_walk(f)["path"] for f in fields])
        self.curve = out / "curve.csv"
        rows = read_rows(self.curve)
        fit = [float(r["vs_greedy"]) for r in rows if r["best"] == "1"]
        self.best = min(fit) if fit else float("inf")
        self.done_steps = {int(r["step"]) for r in rows}

    def evaluate(self, step: Optional[int] = None, model: Any = None) -> None:
        """Validate ``model`` (default the callback's) as of ``step`` (default its steps so far)."""
        self.model = model if model is not None else self.model
        step = int(self.model.num_timesteps) if step is None else int(step)
        if step in self.done_steps:
            return
        begin = time.perf_counter()
        walks = [plain_walk(f, self.model) for f in self.fields]
        path = np.array([w["path"] for w in walks])
        ratio = float(np.mean(path / self.greedy))
        valid = all(w["coverage"] >= 100.0 for w in walks) and not any(w["stranded"] for w in walks)
        best = valid and ratio < self.best
        if best:
            self.best = ratio
            write_signed(self.out / "best_model.zip", self.model.save)
        row = dict(step=step, vs_greedy=f"{ratio:.4f}", path=f"{path.mean():.2f}",
                   coverage_pct=f"{np.mean([w['coverage'] for w in walks]):.2f}",
                   stranded=int(sum(w["stranded"] for w in walks)), seconds=f"{time.perf_counter() - begin:.1f}",
                   best=int(best))
        append_row(self.curve, row, CURVE_FIELDS)
        self.done_steps.add(step)
        tqdm.write(f"step {step}: plain walk {ratio:.4f}x greedy{' (best)' if best else ''}")

    def _on_training_start(self) -> None:
        self.evaluate()

    def _on_step(self) -> bool:
        if self.model.num_timesteps % self.every == 0:
            self.evaluate()
        return True


def build(args: argparse.Namespace, env: Any) -> DiscreteSAC:
    """A new DiscreteSAC with the learned planner's settings and the flags' changes, holding the clone's weights."""
    variant, critic_kwargs = options_and_critic_options(args.dsac_variant)
    settings: Dict[str, Any] = {**LEARNED_PLANNER_HYPERPARAMETERS, **variant}
    settings["policy_kwargs"] = {**LEARNED_PLANNER_HYPERPARAMETERS["policy_kwargs"], **critic_kwargs}
    for flag in ("actor_learning_starts", "ent_coef", "learning_rate", "critic_learning_rate", "bc_coef",
                 "learning_starts", "train_freq"):
        value = getattr(args, flag)
        if value is not None:
            settings[flag] = value
    if settings.get("critic_learning_rate") is None and args.learning_rate is not None:
        settings["critic_learning_rate"] = LEARNED_PLANNER_HYPERPARAMETERS["learning_rate"]
    model = DiscreteSAC("MlpPolicy", env, seed=args.seed, **settings)
    cloned = LearnedPlanner(args.start, EnergyCoverageEnv(map="map1")).model
    if critic_kwargs:  # cloning fits the actor only, so the clone's critics are untrained: these start afresh
        model.actor.load_state_dict(cloned.actor.state_dict())
    else:
        model.policy.load_state_dict(cloned.policy.state_dict())
    return model


def self_imitation(args: argparse.Namespace, model: DiscreteSAC, teacher: Any, out: Path) -> None:
    """Rounds of self-imitation instead of SAC: each round records the model's best of 1 + ``--search-samples``
    tries on ``--search-episodes`` training episodes, adds them to what it was cloned on, and clones again for
    ``--pretrain-steps``. Each round's episodes and model are written as it ends, and a rerun goes on after the last
    round on disk. The validation's ``step`` is the round (0: the clone)."""
    from sb3_ecpp.discrete_sac import Demonstrations

    validation = ValidationWalks(out, validation_fields(args.val_fields), args.eval_freq)
    validation.evaluate(0, model)
    parts = [teacher]
    for round_ in range(1, args.self_imitation_rounds + 1):
        episodes, saved = out / f"search_round{round_}.npz", out / f"round{round_}.zip"
        if saved.exists() and episodes.exists():
            model = DiscreteSAC.load(saved, env=model.env, device="cpu")  # this script's own run: trusted
            parts.append(Demonstrations.load(episodes))
            print(f"round {round_}: on disk")
            continue
        found = collect_search_demonstrations(make_target_env, model, args.search_episodes,
                                              seed=3 * 10**6 + 10**4 * round_ + 1000 * args.seed,
                                              samples=args.search_samples, progress_bar=True)
        found.save(episodes)
        parts.append(found)
        mean_path = np.mean([e["path_length"] for e in found.episodes])
        model.add_demonstrations(concatenate_demonstrations(parts), to_replay_buffer=False)
        loss = model.pretrain_actor(args.pretrain_steps)
        write_signed(saved, model.save)
        print(f"round {round_}: {len(found.episodes)} searched episodes (mean path {mean_path:.1f}), cloning loss "
              f"{loss:.3f}")
        validation.evaluate(round_, model)
    print(provenance())
    print(f"best plain walk {validation.best:.4f}x greedy (validation); {out / 'best_model.zip'}")


def report(folders: list) -> None:
    """Every run's validation curve into ``results/learned_planner_finetune_curves.csv`` (with the run's settings)
    and ``.png`` (plain walk against greedy by step; self-imitation rounds are drawn at the step they end)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from _common import RESULTS

    rows = []
    for folder in folders:
        folder = Path(folder)
        if not (folder / "curve.csv").exists():
            raise SystemExit(f"--report {folder}: no curve.csv there (is it a run's --out?)")
        settings = (folder / "command.txt").read_text().strip() if (folder / "command.txt").exists() else ""
        for row in read_rows(folder / "curve.csv"):
            rows.append(dict(run=folder.name, settings=settings, **{k: row[k] for k in CURVE_FIELDS}))
    with open(RESULTS / "learned_planner_finetune_curves.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=["run", *CURVE_FIELDS, "settings"])
        writer.writeheader()
        writer.writerows(rows)
    figure, axes = plt.subplots(figsize=(8, 4.5))
    for name in dict.fromkeys(r["run"] for r in rows):
        curve = [r for r in rows if r["run"] == name]
        settings = curve[0]["settings"]
        rounds = "self_imitation_rounds=" in settings and "self_imitation_rounds=0 " not in settings
        steps = [int(r["step"]) * (1 if not rounds else 10_000) for r in curve]
        axes.plot(steps, [float(r["vs_greedy"]) for r in curve], marker="o", ms=3,
                  label=name + (" (a round per 10 000)" if rounds else ""))
    axes.axhline(float(rows[0]["vs_greedy"]), color="grey", ls=":", label="the clone (step 0)")
    axes.set_xlabel("RL decisions")
    axes.set_ylabel("plain walk / greedy's, 20 validation fields, E_max 40")
    axes.set_title("Fine-tuning the cloned learned planner (lower is shorter)")
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(RESULTS / "learned_planner_finetune.png", dpi=110)
    print(f"wrote {RESULTS / 'learned_planner_finetune_curves.csv'} and .png ({len(rows)} evaluations)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--start", default="learned-planner-v1",
                        help="the cloned policy: a shipped name or a model.zip (default learned-planner-v1)")
    parser.add_argument("--timesteps", type=int, default=30_000, help="RL decisions (default 30000)")
    parser.add_argument("--demonstrations", type=int, default=800,
                        help="tour-guide episodes for the replay buffer and the cloning term (default 800)")
    parser.add_argument("--demonstrations-dir", default=str(RUNS / "learned_planner" / "demonstrations"),
                        help="where the tour-guide episodes are recorded, or read from where recorded before")
    parser.add_argument("--dsac-variant", choices=sorted(variants_on_own_network()),
                        default="soft", metavar="VARIANT", help="a critic target / exploration of "
                        "discrete_sac_classic.py (default soft)")
    parser.add_argument("--actor-learning-starts", type=int, help="DiscreteSAC(actor_learning_starts=...)")
    parser.add_argument("--ent-coef", help="DiscreteSAC(ent_coef=...), e.g. auto_0.01 or 0.001 (default auto)")
    parser.add_argument("--learning-rate", type=float, help="the actor's learning rate (the critics keep theirs)")
    parser.add_argument("--critic-learning-rate", type=float, help="DiscreteSAC(critic_learning_rate=...)")
    parser.add_argument("--bc-coef", type=float, help="DiscreteSAC(bc_coef=...): the cloning term's weight")
    parser.add_argument("--learning-starts", type=int, help="DiscreteSAC(learning_starts=...)")
    parser.add_argument("--train-freq", type=int, help="decisions per gradient step (default 1)")
    parser.add_argument("--eval-freq", type=int, default=2_500, help="decisions between two validations")
    parser.add_argument("--val-fields", type=int, default=20,
                        help="unseen 15x15 validation fields at E_max 40 (default 20)")
    parser.add_argument("--self-imitation-rounds", type=int, default=0,
                        help="instead of SAC: rounds of cloning the model's own best sampled episodes (default 0)")
    parser.add_argument("--search-episodes", type=int, default=400, help="episodes searched per round")
    parser.add_argument("--search-samples", type=int, default=7,
                        help="sampled tries per episode besides the greedy one (temperature 0.3)")
    parser.add_argument("--pretrain-steps", type=int, default=20_000, help="cloning steps per round")
    parser.add_argument("--report", nargs="+", metavar="OUT",
                        help="instead: these runs' validation curves into results/learned_planner_finetune_curves.csv "
                             "and .png")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--out", default=str(RUNS / "finetune" / "run"),
                        help="run folder: checkpoints, best_model.zip and curve.csv (default runs/finetune/run)")
    args = parser.parse_args()
    if args.report:
        report(args.report)
        return
    for flag in ("timesteps", "eval_freq", "val_fields", "search_episodes", "pretrain_steps"):
        if getattr(args, flag) <= 0:
            parser.error(f"--{flag.replace('_', '-')} must be > 0, got {getattr(args, flag)}")
    for flag in ("train_freq", "actor_learning_starts", "learning_starts", "search_samples"):
        value = getattr(args, flag)
        if value is not None and value < (1 if flag == "train_freq" else 0):
            parser.error(f"--{flag.replace('_', '-')} must be >= {1 if flag == 'train_freq' else 0}, got {value}")
    if args.ent_coef is not None:
        try:
            args.ent_coef = float(args.ent_coef)
        except ValueError:
            pass
    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    demonstrations = recorded_in_chunks(Path(args.demonstrations_dir), "small", {}, (35.0, 100.0),
                                        args.demonstrations, 10**6)
    env = make_target_env()
    env.reset(seed=args.seed)
    if args.self_imitation_rounds:
        model = build(args, env)
        model.add_demonstrations(demonstrations, to_replay_buffer=False)
        atomic_write_text(out / "command.txt", " ".join(f"{k}={v}" for k, v in vars(args).items()) + "\n")
        self_imitation(args, model, demonstrations, out)
        return
    loaded = load_latest(out / "checkpoints", DiscreteSAC, env, device="cpu")  # this script's own run: trusted
    if loaded:
        model, state = loaded
        model.add_demonstrations(demonstrations, to_replay_buffer=False)
        print(f"{out.name}: resuming at step {state['step']}")
    else:
        model = build(args, env)
        model.add_demonstrations(demonstrations)
        atomic_write_text(out / "command.txt", " ".join(f"{k}={v}" for k, v in vars(args).items()) + "\n")
    validation = ValidationWalks(out, validation_fields(args.val_fields), args.eval_freq)
    checkpoint = LatestCheckpoint(out / "checkpoints", args.eval_freq)
    begin = time.perf_counter()
    with StopOnSignal() as stop:
        try:
            model.learn(args.timesteps - model.num_timesteps, callback=CallbackList([validation, checkpoint, stop]),
                        reset_num_timesteps=not loaded, progress_bar=True)
        except KeyboardInterrupt:
            checkpoint.save(time.perf_counter() - begin)
            print(f"stopped at step {model.num_timesteps}: saved, run again to resume")
            return
    validation.evaluate()
    print(provenance())
    print(f"done in {time.perf_counter() - begin:.0f} s; best plain walk {validation.best:.4f}x greedy "
          f"(validation); {out / 'best_model.zip'}")


if __name__ == "__main__":
    main()
