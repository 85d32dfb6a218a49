"""Train the learned planner (DiscreteSAC choosing the next cell) the way the package ships it, and time each stage.

Recipe (`sb3_ecpp.learned_planner.train_learned_planner`): tour-guide episodes on random 15x15 fields with a battery
drawn from [35, 100] per episode, behaviour cloning of the actor, DAgger rounds (the model drives, the tour guide
labels), then optionally Soft Actor-Critic on the shortening reward with the cloning term kept.

Usage: python benchmarks/train_learned_planner.py [--demonstrations 800] [--dagger-rounds 1] [--timesteps 0]
       python benchmarks/train_learned_planner.py --ship-only --ship learned-planner-v1   # into the package
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import torch

from _common import provenance
from sb3_ecpp.learned_planner import train_learned_planner

RUNS = Path(__file__).resolve().parent / "runs"
PRETRAINED = Path(__file__).resolve().parent.parent / "sb3_ecpp" / "pretrained"


def ship(run: Path, name: str) -> Path:
    """Copy a trained run into the package as a shipped policy: the model without optimiser moments, its config."""
    from sb3_ecpp.discrete_sac import DiscreteSAC

    model = DiscreteSAC.load(run / "model.zip", device="cpu")
    for optimizer in (model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer):
        if optimizer is not None:
            optimizer.state.clear()  # Adam's moments: needed to go on training, not to act
    model.save(PRETRAINED / f"{name}.zip")
    (PRETRAINED / f"{name}.yaml").write_text((run / "config.yaml").read_text())
    return PRETRAINED / f"{name}.zip"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demonstrations", type=int, default=800, help="tour-guide episodes (default 800)")
    parser.add_argument("--pretrain-steps", type=int, default=20_000, help="cloning steps per round (default 20000)")
    parser.add_argument("--dagger-rounds", type=int, default=1)
    parser.add_argument("--dagger-episodes", type=int, default=40)
    parser.add_argument("--timesteps", type=int, default=0, help="RL decisions after the cloning (default 0)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(RUNS / "learned_planner"))
    parser.add_argument("--ship", metavar="NAME", help="then copy the run into sb3_ecpp/pretrained/NAME.zip")
    parser.add_argument("--ship-only", action="store_true", help="copy the run in --out without training")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.ship_only:
        print(f"shipped {ship(Path(args.out), args.ship or 'learned-planner-v1')}")
        return
    begin = time.perf_counter()
    model = train_learned_planner(args.timesteps, out=args.out, demonstrations=args.demonstrations,
                                  pretrain_steps=args.pretrain_steps, dagger_rounds=args.dagger_rounds,
                                  dagger_episodes=args.dagger_episodes, seed=args.seed, progress_bar=True)
    config = model.learned_planner_config
    print(provenance())
    print(f"done in {time.perf_counter() - begin:.0f} s (demonstrations {config['demonstration_seconds']:.0f} s), "
          f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB; saved to {args.out}")
    if args.ship:
        print(f"shipped {ship(Path(args.out), args.ship)}")


if __name__ == "__main__":
    main()
