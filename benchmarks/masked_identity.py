"""DiscreteSAC on sb3-contrib's masked identity test, for several entropy targets.

sb3-contrib checks MaskablePPO on `InvalidActionEnvDiscrete(dim=80, n_invalid_actions=60)` (100-step episodes, reward
1 for naming the observed state; 60 of the 80 actions masked at each step): `gamma=0.4`, 5 000 steps, then
`evaluate_policy(..., n_eval_episodes=20, reward_threshold=90)` with the masks. The same here with DiscreteSAC
(`use_masking=True`, `gamma=0.4`, otherwise its own defaults) for each `target_entropy_ratio`, over seeds.

Usage: python masked_identity.py [--ratios 0.5 0.1 lin_0.5_0.1_1.0] [--seeds 0 1 2]
"""

from __future__ import annotations

from typing import Union

import numpy as np
from stable_baselines3.common.type_aliases import Schedule
from sb3_contrib.common.envs import InvalidActionEnvDiscrete
from sb3_contrib.common.maskable.evaluation import evaluate_policy

from _common import entropy_ratio_benchmark
from sb3_ecpp import DiscreteSAC


def run(ratio: Union[float, Schedule], seed: int) -> float:
    np.random.seed(seed)  # the env draws its masks from numpy's global generator
    env = InvalidActionEnvDiscrete(dim=80, n_invalid_actions=60)
    model = DiscreteSAC("MlpPolicy", env, gamma=0.4, seed=seed, use_masking=True, target_entropy_ratio=ratio)
    model.learn(5_000)
    score, _ = evaluate_policy(model, InvalidActionEnvDiscrete(dim=80, n_invalid_actions=60), n_eval_episodes=20,
                               warn=False)
    return float(score)


NOTES = """
`mean_reward`: mean ± std over seeds of the mean reward of 20 evaluation episodes (deterministic, masked) after
5 000 steps, out of 100 (sb3-contrib asks MaskablePPO for 90); `reaches_90`: seeds at 90 or above. One core per run.
"""


def main() -> None:
    entropy_ratio_benchmark(__doc__, run, "masked_identity", "DiscreteSAC on sb3-contrib's masked identity test",
                            "mean_reward", NOTES, scale=1.0)


if __name__ == "__main__":
    main()
