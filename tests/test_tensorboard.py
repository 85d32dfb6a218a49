"""A short training run writes the coverage metrics and the losses as TensorBoard scalars."""

from pathlib import Path

import pytest

event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")

from sb3_ecpp.training import train_model  # noqa: E402


def test_tensorboard_scalars_of_a_short_run(tmp_path):
    train_model("discrete_sac", {"map": "map1", "max_steps": 60}, 400, seed=0, tensorboard_log=str(tmp_path),
                overrides={"learning_starts": 100, "batch_size": 16,
                           "policy_kwargs": {"net_arch": [32]}})
    runs = sorted(Path(tmp_path).glob("DiscreteSAC_*"))
    assert runs, "no TensorBoard run folder"
    events = event_accumulator.EventAccumulator(str(runs[0]))
    events.Reload()
    scalars = set(events.Tags()["scalars"])
    for tag in ("rollout/coverage", "rollout/violations", "rollout/energy_efficiency_pct", "rollout/ep_rew_mean", "rollout/episodes",
                "train/critic_loss", "train/actor_loss", "train/ent_coef"):
        assert tag in scalars, tag
    coverage = [event.value for event in events.Scalars("rollout/coverage")]
    assert all(0.0 < value <= 1.0 for value in coverage)
