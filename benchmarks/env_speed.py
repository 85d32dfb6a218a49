"""Single-process steps per second of EnergyCoverageEnv against Gymnasium's FrozenLake-v1 8x8, in one run.

Usage: python benchmarks/env_speed.py [--steps 200000]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import sb3_ecpp  # noqa: F401
from _common import write_results
from sb3_ecpp.envs import generate_map


def steps_per_second(env: gym.Env, n_steps: int, masked: bool = False, seed: int = 0) -> float:
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, env.action_space.n, size=n_steps)
    env.reset(seed=seed)
    action_masks = env.get_wrapper_attr("action_masks") if masked else None
    start = time.perf_counter()
    for i in range(n_steps):
        if masked:
            valid = np.flatnonzero(action_masks())
            action = valid[actions[i] % len(valid)]
        else:
            action = actions[i]
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return n_steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=200_000, help="steps per measurement (default 200000)")
    args = parser.parse_args()
    cases = [
        ("FrozenLake-v1 8x8 (reference)", lambda: gym.make("FrozenLake-v1", map_name="8x8"), False),
        ("Map 1, random actions", lambda: gym.make("sb3_ecpp/EnergyCoverage-Map1-v0"), False),
        ("Map 1, random masked actions", lambda: gym.make("sb3_ecpp/EnergyCoverage-Map1-v0"), True),
        ("Map 1 paper mode, random actions", lambda: gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", observation_mode="paper"), False),
        ("new generated 15x15 map per reset", lambda: gym.make("sb3_ecpp/EnergyCoverage-v0"), False),
        ("fixed 50x50 generated map", lambda: gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", map=generate_map(50, seed=0)), False),
    ]
    rows = []
    reference = None
    for name, make, masked in cases:
        rate = steps_per_second(make(), args.steps, masked)
        reference = reference or rate
        rows.append({"case": name, "steps_per_s": f"{rate:,.0f}", "ratio_to_frozenlake": f"{rate / reference:.2f}"})
        print(f"{name:40s} {rate:12,.0f} steps/s  {rate / reference:5.2f}x FrozenLake")
    notes = (
        "All envs made with `gym.make` (so with Gymnasium's default wrappers), one process, random actions "
        "drawn up front; resets are inside the timing. Target: at least 1.0x FrozenLake on a fixed map."
    )
    path = write_results("env_speed", "Environment speed", rows, ["case", "steps_per_s", "ratio_to_frozenlake"], notes)
    print(f"written to {path}")


if __name__ == "__main__":
    main()
