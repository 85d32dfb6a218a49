"""Test-wide settings."""

import os
import tempfile

import matplotlib
import pytest
import torch

# pytest-xdist runs one worker per core: one torch thread each, or the workers' OpenMP threads oversubscribe the
# cores and spin (tens of times slower). Subprocesses (the Zoo tests) inherit the variable.
os.environ["OMP_NUM_THREADS"] = "1"
torch.set_num_threads(1)
# The key that signs the package's own model files (sb3_ecpp.trust): one for the test run, not the user's
os.environ.setdefault("SB3_ECPP_SIGNING_KEY", os.path.join(tempfile.mkdtemp(prefix="sb3-ecpp-tests-"), "signing.key"))
matplotlib.use("Agg")


@pytest.fixture
def logged_run(tmp_path):
    """A complete 200-step DiscreteSAC run in ``tmp_path / "run"`` whose training episodes were logged to
    ``tmp_path / "episodes.csv"``: ``(run folder, log file, the logged rows)``."""
    import csv

    from sb3_ecpp.callbacks import EpisodeLogCallback
    from sb3_ecpp.recipe import TrainConfig
    from sb3_ecpp.training import train_model

    log = tmp_path / "episodes.csv"
    out = tmp_path / "run"
    env = {"map": "paper_example", "max_steps": 30}
    train_model(TrainConfig.bare("discrete_sac", env=env, timesteps=200, eval_freq=100), out,
                callbacks=[EpisodeLogCallback(log)])
    with open(log) as f:
        return out, log, list(csv.DictReader(f))
