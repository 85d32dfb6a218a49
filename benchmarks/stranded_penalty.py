"""How the stranded penalty changes what an unmasked learner does: DQN on Map 1 for each penalty value.

Without a penalty, ending the episode by stranding stops the revisit penalties, so an agent can learn
to strand itself. This trains SB3's DQN (MlpPolicy, no action masks, no shield) with each penalty and
reports how its greedy policy's episodes end.

Usage: python benchmarks/stranded_penalty.py [--timesteps 60000] [--penalties 0 20 100] [--seeds 0]
"""

from __future__ import annotations

import argparse
import time

from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from _common import write_results
from sb3_ecpp.envs import EnergyCoverageEnv


class StrandedCounter(BaseCallback):
    """Remember, per finished training episode, whether it stranded and how long it was."""

    def __init__(self):
        super().__init__()
        self.stranded, self.lengths = [], []

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.stranded.append(bool(info["stranded"]))
                self.lengths.append(info["path_length"] + info["collisions"])
        return True


def greedy_episode(model: DQN, env: EnergyCoverageEnv, seed: int) -> dict:
    obs, _ = env.reset(seed=seed)
    done, steps = False, 0
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(int(action))
        done, steps = terminated or truncated, steps + 1
    return {**info, "steps": steps}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=int, default=60_000)
    parser.add_argument("--penalties", type=float, nargs="+", default=[0.0, 20.0, 100.0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = parser.parse_args()
    rows = []
    for penalty in args.penalties:
        for seed in args.seeds:
            env = EnergyCoverageEnv(map="map1", stranded_penalty=penalty)
            model = DQN("MlpPolicy", env, learning_rate=5e-4, buffer_size=50_000, learning_starts=1_000,
                        exploration_fraction=0.3, target_update_interval=1_000, gamma=0.98, seed=seed, verbose=0)
            start = time.time()
            metrics = StrandedCounter()
            model.learn(args.timesteps, callback=metrics)
            result = greedy_episode(model, EnergyCoverageEnv(map="map1", stranded_penalty=penalty), seed)
            rows.append({
                "stranded_penalty": penalty, "seed": seed, "timesteps": args.timesteps,
                "greedy_stranded": result["stranded"], "greedy_steps": result["steps"],
                "greedy_coverage_%": f"{100 * result['coverage']:.1f}", "greedy_violations": result["violations"],
                "train_s": f"{time.time() - start:.0f}",
            })
            print(rows[-1], flush=True)
    notes = ("SB3 DQN, MlpPolicy, no masks and no shield, gamma 0.98, lr 5e-4, 30 % of the budget exploring; "
             "one greedy episode after training. `greedy_stranded` says whether that episode ended by stranding; the last two columns describe the last 50 training episodes (exploration at its final 5 %).")
    columns = ["stranded_penalty", "seed", "timesteps", "greedy_stranded", "greedy_steps", "greedy_coverage_%",
               "greedy_violations", "stranded_last_50_train_episodes_%", "mean_len_last_50_train_episodes", "train_s"]
    print(write_results("stranded_penalty", "Stranded penalty vs. self-stranding (DQN, Map 1)", rows, columns, notes))


if __name__ == "__main__":
    main()
