"""DiscreteSAC on SB3's own HER test: BitFlipping with 10 bits, SB3's settings for DQN, for several entropy targets.

SB3's `test_performance_her` trains DQN with `HerReplayBuffer(n_sampled_goal=5, "future")`, learning rate 5e-4,
`train_freq=1`, `learning_starts=100`, batch 32, a 1e5 buffer, for 5 000 steps, and asks for > 90 % success over the
last 100 training episodes (`model.ep_success_buffer`). The same here with DiscreteSAC in DQN's place, for each
`target_entropy_ratio`, over seeds.

Usage: python her_bitflipping.py [--ratios 0.5 0.1 lin_0.5_0.1_1.0] [--seeds 0 1 2]
"""

from __future__ import annotations

from typing import Tuple, Union

import numpy as np
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.envs import BitFlippingEnv

from _common import entropy_ratio_benchmark
from sb3_ecpp import DiscreteSAC


def run(ratio: Union[float, Schedule], seed: int) -> Tuple[float, float]:
    env = BitFlippingEnv(n_bits=10, continuous=False)
    model = DiscreteSAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                        replay_buffer_kwargs=dict(n_sampled_goal=5, goal_selection_strategy="future"),
                        learning_rate=5e-4, train_freq=1, learning_starts=100, seed=seed, batch_size=32,
                        buffer_size=int(1e5), target_entropy_ratio=ratio)
    model.learn(5_000)
    return float(np.mean(model.ep_success_buffer)), deterministic_success(model, episodes=100)


def deterministic_success(model: DiscreteSAC, episodes: int) -> float:
    """Share of ``episodes`` fresh episodes (seeds 0, 1, ...) that the greedy policy solves."""
    env = BitFlippingEnv(n_bits=10, continuous=False)
    solved = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        done, info = False, {}
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(int(action))
            done = terminated or truncated
        solved += bool(info.get("is_success", False))
    return solved / episodes


NOTES = """
`training_success_pct`: mean ± std over seeds of the success rate of the last 100 training episodes after 5 000 steps
(SB3's test asks DQN for > 90 %); `reaches_90`: seeds at 90 % or above; `deterministic_success_pct`: mean ± std over
seeds of the share of 100 fresh episodes the trained policy solves with `predict(deterministic=True)` (not SB3's
criterion; it says whether the policy learned the task, apart from how random its training episodes were). Settings
as SB3's test for DQN, DiscreteSAC's own defaults otherwise (gamma 0.98, twin critics, (256, 256) MLPs). One core per
run.
"""


def main() -> None:
    entropy_ratio_benchmark(__doc__, run, "her_bitflipping", "DiscreteSAC on SB3's HER test (BitFlipping, 10 bits)",
                            "training_success_pct", NOTES, scale=100.0,
                            extra_columns=["deterministic_success_pct"])


if __name__ == "__main__":
    main()
