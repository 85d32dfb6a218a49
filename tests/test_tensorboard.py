"""A short training run writes the coverage metrics and the losses as TensorBoard scalars."""

from pathlib import Path

import pytest

event_accumulator = pytest.importorskip("tensorboard.backend.event_processing.event_accumulator")

from sb3_ecpp.recipe import TrainConfig
from sb3_ecpp.training import train_model


def test_tensorboard_scalars_of_a_short_run(tmp_path):
    train_model(TrainConfig.bare("discrete_sac", env={"map": "map1", "max_steps": 60}, timesteps=400,
                                 overrides={"learning_starts": 100, "batch_size": 16,
                                            "policy_kwargs": {"net_arch": [32]}}),
                tensorboard_log=str(tmp_path))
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


def test_episode_log_appends_each_training_episode_and_goes_on_after_a_resume(logged_run):
    import csv

    from sb3_ecpp.callbacks import EpisodeLogCallback
    from sb3_ecpp.training import resume_training

    out, log, first = logged_run
    assert len(first) >= 6 and [int(r["episode"]) for r in first] == list(range(1, len(first) + 1))
    assert all(0 < int(r["length"]) <= 30 and 0 <= float(r["coverage"]) <= 1 for r in first)
    import yaml

    config = yaml.safe_load((out / "config.yaml").read_text())
    config["arguments"]["timesteps"] = 400  # as if the run had been stopped halfway to 400 steps
    (out / "config.yaml").write_text(yaml.safe_dump({"status": "interrupted", "arguments": config["arguments"]}))
    resume_training(out, callbacks=[EpisodeLogCallback(log)])
    rows = list(csv.DictReader(open(log)))
    assert len(rows) > len(first) and [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    assert int(rows[-1]["timestep"]) > int(first[-1]["timestep"])
