"""The ``sb3-ecpp`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

import numpy as np


def _add_env_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--map", default="map1",
                        help="built-in map (map1, map2, map3, paper_example), a map file, or 'random' (default: map1)")
    parser.add_argument("--max-energy", type=float, default=100.0, help="battery capacity E_max (default: 100)")
    parser.add_argument("--min-energy", type=float, default=10.0, help="reserve e_min kept for the way back (default: 10)")
    parser.add_argument("--observation-mode", choices=["energy", "paper"], default="energy",
                        help="'energy' adds the battery plane to the paper's 4 planes (default: energy)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    parser.add_argument("--out", default="ecpp_output", help="folder for pictures and results (default: ecpp_output)")


def _make_env(args: argparse.Namespace):
    from sb3_ecpp.envs import EnergyCoverageEnv

    return EnergyCoverageEnv(map=args.map, max_energy=args.max_energy, min_energy=args.min_energy,
                             observation_mode=args.observation_mode)


def demo(args: argparse.Namespace) -> int:
    """Run one episode of a random-but-safe policy, print its metrics and save a picture of its path."""
    from sb3_ecpp.envs import plot_episode

    env = _make_env(args)
    rng = np.random.default_rng(args.seed)
    env.reset(seed=args.seed)
    total_reward, done = 0.0, False
    while not done:
        action = int(rng.choice(np.flatnonzero(env.action_masks())))
        _, reward, terminated, truncated, info = env.step(action)
        total_reward += reward
        done = terminated or truncated
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    picture = out / f"demo_{env.grid_map.name or 'map'}.png"
    plot_episode(env.grid_map, env.trajectory, str(picture), covered=env.covered, recharge_points=env.recharge_points,
                 title=f"random safe policy on {env.grid_map.name}: {100 * info['coverage']:.1f}% covered")
    print(f"Random-but-safe policy on {env.grid_map.name} ({env.grid_map.shape[0]}x{env.grid_map.shape[1]}, "
          f"E_max={env.max_energy:g}), seed {args.seed}:")
    rows = [
        ("coverage", f"{100 * info['coverage']:.1f} % ({info['cells_covered']}/{info['reachable_cells']} cells)"),
        ("success", info["success"]), ("stranded", info["stranded"]), ("violations", info["violations"]),
        ("collisions", info["collisions"]), ("recharges", info["recharges"]), ("path length", info["path_length"]),
        ("energy used", f"{info['energy_used']:g}"),
        ("energy efficiency", f"{100 * info['cells_covered'] / max(info['energy_used'], 1e-9):.1f} %"),
        ("mission time", info["mission_time"]), ("return", f"{total_reward:.2f}"),
    ]
    for key, value in rows:
        print(f"  {key:18s} {value}")
    print(f"Path picture: {picture}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sb3-ecpp",
        description="Energy-aware coverage path planning with Stable-Baselines3: environments, DiscreteSAC, planners.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    demo_parser = sub.add_parser("demo", help="run a random-but-safe policy on a map and draw its path",
                                 description=demo.__doc__)
    _add_env_arguments(demo_parser)
    demo_parser.set_defaults(func=demo)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        args = parser.parse_args(["demo"] + (argv if argv is not None else sys.argv[1:]))
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as error:
        parser.exit(2, f"sb3-ecpp: error: {error}\n")


if __name__ == "__main__":
    sys.exit(main())
