"""Train the learned planner (DiscreteSAC choosing the next cell) the way the package ships it, and time each stage.

Recipe (`sb3_ecpp.planners.learned.training.train_learned_planner`): tour-guide episodes on random 15x15 fields with a battery
drawn from [35, 100] per episode, behaviour cloning of the actor, DAgger rounds (the model drives, the tour guide
labels), then optionally Soft Actor-Critic on the shortening reward with the cloning term kept.

With ``--large-demonstrations N`` the cloning also sees N tour-guide episodes on larger fields (``--large-size``,
``--large-chargers``, a battery drawn from ``--large-battery``). With ``--teacher-routing SECONDS`` the tour guide
routes its sorties (PyVRP) for that long in each plan it makes from a charger with a full battery: a shorter
teacher where the battery binds (`benchmarks/results/teacher_routing.md`). Demonstrations are recorded in chunks of
10 episodes under ``OUT/demonstrations/`` as they go, so a stopped run picks up where it was.

Usage: python benchmarks/train_learned_planner.py [--demonstrations 800] [--dagger-rounds 1] [--timesteps 0]
       python benchmarks/train_learned_planner.py --large-demonstrations 150 --out runs/learned_planner_mixed
       python benchmarks/train_learned_planner.py --teacher-routing 0.5 --out runs/learned_planner_routed
       python benchmarks/train_learned_planner.py --ship-only --ship learned-planner-v1   # into the package
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import torch

from _common import provenance
from sb3_ecpp.discrete_sac import Demonstrations
from sb3_ecpp.planners.learned.training import (
    collect_tour_demonstrations,
    concatenate_demonstrations,
    make_target_env,
    train_learned_planner,
)

RUNS = Path(__file__).resolve().parent / "runs"
PRETRAINED = Path(__file__).resolve().parent.parent / "sb3_ecpp" / "pretrained"


def ship(run: Path, name: str) -> Path:
    """Copy a trained run into the package as a shipped policy: its weights (no pickle, no optimiser) and config."""
    import yaml

    from sb3_ecpp.discrete_sac import DiscreteSAC
    from sb3_ecpp.pretrained import export

    model = DiscreteSAC.load(run / "model.zip", device="cpu")  # our own run: trusted
    export(model, PRETRAINED / f"{name}.pt", yaml.safe_load((run / "config.yaml").read_text()))
    return PRETRAINED / f"{name}.pt"


def recorded_in_chunks(folder: Path, label: str, env_kwargs: dict, battery, n_episodes: int, seed: int,
                       routing_time: float = 0.0, chunk: int = 10) -> Demonstrations:
    """Tour-guide episodes recorded ``chunk`` at a time into ``folder`` (chunks already there are reused; a guide
    that routes its sorties records under its own label)."""
    if routing_time:
        label = f"{label}_routing{routing_time:g}s"
    folder.mkdir(parents=True, exist_ok=True)
    factory = lambda: make_target_env(env_kwargs, 8, tuple(battery))  # noqa: E731
    parts = []
    for start in range(0, n_episodes, chunk):
        path = folder / f"{label}_{start:05d}.npz"
        if not path.exists():
            part = collect_tour_demonstrations(factory, min(chunk, n_episodes - start), seed=seed + start,
                                               routing_time=routing_time)
            part.save(path)
            print(f"{path.name}: {len(part.episodes)} episodes, {len(part)} decisions", flush=True)
        parts.append(Demonstrations.load(path))
    return concatenate_demonstrations(parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demonstrations", type=int, default=800, help="tour-guide episodes (default 800)")
    parser.add_argument("--pretrain-steps", type=int, default=20_000, help="cloning steps per round (default 20000)")
    parser.add_argument("--dagger-rounds", type=int, default=1,
                        help="rounds of DAgger after the cloning: the model drives, the tour guide labels (default 1)")
    parser.add_argument("--dagger-episodes", type=int, default=40, help="episodes the model drives per DAgger round (default 40)")
    parser.add_argument("--timesteps", type=int, default=0, help="RL decisions after the cloning (default 0)")
    parser.add_argument("--large-demonstrations", type=int, default=0,
                        help="tour-guide episodes on larger fields added to the cloning (default 0)")
    parser.add_argument("--large-size", type=int, default=30, help="side of the larger fields in cells (default 30)")
    parser.add_argument("--large-chargers", type=int, default=3, help="chargers on each larger field (default 3)")
    parser.add_argument("--large-battery", type=float, nargs=2, default=[50.0, 120.0], metavar=("LOW", "HIGH"),
                        help="the larger fields' battery E_max is drawn from LOW to HIGH, in energy units of one per move (default 50 120)")
    parser.add_argument("--teacher-routing", type=float, default=0.0, metavar="SECONDS",
                        help="the tour guide routes its sorties (PyVRP) for this long in each plan it makes from a "
                             "charger with a full battery (default 0: the covering walk cut into sorties)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--out", default=str(RUNS / "learned_planner"), help="run folder (default runs/learned_planner)")
    parser.add_argument("--ship", metavar="NAME", help="then copy the run into sb3_ecpp/pretrained/NAME.pt (weights) and NAME.yaml")
    parser.add_argument("--ship-only", action="store_true", help="copy the run in --out without training")
    args = parser.parse_args()
    if args.teacher_routing < 0:
        parser.error(f"--teacher-routing must be >= 0 seconds, got {args.teacher_routing:g}")
    torch.set_num_threads(1)
    if args.ship_only:
        print(f"shipped {ship(Path(args.out), args.ship or 'learned-planner-v1')}")
        return
    begin = time.perf_counter()
    # recorded in chunks as they go (a stopped run picks up where it was), with the seeds train_learned_planner
    # would draw for the 15x15 episodes, then seeds no evaluation draws
    folder = Path(args.out) / "demonstrations"
    parts = [recorded_in_chunks(folder, "small", {}, (35.0, 100.0), args.demonstrations, 10**6 + 1000 * args.seed,
                                args.teacher_routing)] if args.demonstrations else []
    if args.large_demonstrations:
        parts.append(recorded_in_chunks(folder, f"size{args.large_size}",
                                        dict(map_size=args.large_size, n_chargers=args.large_chargers),
                                        args.large_battery, args.large_demonstrations, 5 * 10**6 + 1000 * args.seed,
                                        args.teacher_routing))
    demonstrations = concatenate_demonstrations(parts) if parts else 0
    recording_seconds = time.perf_counter() - begin
    train_learned_planner(args.timesteps, out=args.out, demonstrations=demonstrations,
                          pretrain_steps=args.pretrain_steps, dagger_rounds=args.dagger_rounds,
                          dagger_episodes=args.dagger_episodes, seed=args.seed, progress_bar=True,
                          teacher_routing_time=args.teacher_routing)
    print(provenance())
    print(f"done in {time.perf_counter() - begin:.0f} s (demonstrations {recording_seconds:.0f} s in this run), "
          f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB; saved to {args.out}")
    if args.ship:
        print(f"shipped {ship(Path(args.out), args.ship)}")


if __name__ == "__main__":
    main()
