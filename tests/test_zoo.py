"""The RL Zoo entry point runs every shipped config on Map 1 and the saved models load."""

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rl_zoo3", reason="the RL Zoo is the optional [zoo] extra")

CONFIGS = Path(__file__).resolve().parent.parent / "zoo_configs"
# Small rollouts and buffers so that a few hundred steps finish quickly; everything else is the file's.
FAST = {
    "discrete_sac": ["learning_starts:200", "batch_size:16"],
    "dqn": ["learning_starts:200", "batch_size:16"],
    "qrdqn": ["learning_starts:200", "batch_size:16"],
    "ppo": ["n_envs:1", "n_steps:64", "batch_size:32", "n_epochs:1"],
    "ppo_lstm": ["n_envs:1", "n_steps:32", "batch_size:32", "n_epochs:1"],
}


@pytest.mark.parametrize("algo", [a if a == "discrete_sac" else pytest.param(a, marks=pytest.mark.slow) for a in FAST])
def test_zoo_trains_and_the_model_loads(tmp_path, algo):
    env_id = "sb3_ecpp/EnergyCoverage-Map1-v0"
    command = [sys.executable, "-m", "sb3_ecpp.zoo", "train", "--algo", algo, "--env", env_id,
               "--conf-file", str(CONFIGS / f"{algo}.yml"), "-n", "256", "-f", str(tmp_path), "--eval-freq", "-1",
               "--seed", "0", "--hyperparams", *FAST[algo]]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    model_file = tmp_path / algo / "sb3_ecpp-EnergyCoverage-Map1-v0_1" / "sb3_ecpp-EnergyCoverage-Map1-v0.zip"
    assert model_file.exists()
    from rl_zoo3.utils import ALGOS

    from sb3_ecpp.zoo import register_with_zoo

    register_with_zoo()
    model = ALGOS[algo].load(model_file)
    assert model.num_timesteps >= 256


@pytest.mark.slow  # 30 s: trains, then enjoys, through the Zoo's command line
def test_zoo_enjoy_runs_a_trained_agent(tmp_path):
    env_id = "sb3_ecpp/EnergyCoverage-Map1-v0"
    train = [sys.executable, "-m", "sb3_ecpp.zoo", "train", "--algo", "discrete_sac", "--env", env_id,
             "--conf-file", str(CONFIGS / "discrete_sac.yml"), "-n", "256", "-f", str(tmp_path), "--eval-freq", "-1",
             "--hyperparams", *FAST["discrete_sac"]]
    assert subprocess.run(train, capture_output=True, timeout=300).returncode == 0
    enjoy = [sys.executable, "-m", "sb3_ecpp.zoo", "enjoy", "--algo", "discrete_sac", "--env", env_id,
             "-f", str(tmp_path), "-n", "50", "--no-render", "--exp-id", "1"]
    done = subprocess.run(enjoy, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


def test_zoo_entry_point_explains_itself():
    done = subprocess.run([sys.executable, "-m", "sb3_ecpp.zoo"], capture_output=True, text=True, timeout=60)
    assert "python -m sb3_ecpp.zoo train" in done.stdout


@pytest.mark.slow  # 19 s: the Zoo trains the egocentric recipe
def test_zoo_runs_the_egocentric_recipe(tmp_path):
    env_id = "sb3_ecpp/EnergyCoverage-Map1-v0"
    command = [sys.executable, "-m", "sb3_ecpp.zoo", "train", "--algo", "discrete_sac", "--env", env_id,
               "--conf-file", str(CONFIGS / "discrete_sac_egocentric.yml"), "-n", "256", "-f", str(tmp_path),
               "--eval-freq", "-1", "--seed", "0", "--hyperparams", *FAST["discrete_sac"]]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    model_file = tmp_path / "discrete_sac" / "sb3_ecpp-EnergyCoverage-Map1-v0_1" / "sb3_ecpp-EnergyCoverage-Map1-v0.zip"
    from sb3_ecpp import DiscreteSAC

    model = DiscreteSAC.load(model_file)
    assert model.observation_space.shape == (5, 9, 9)  # the egocentric window of the frontier planes


def test_the_classic_tasks_file_is_what_the_benchmark_writes(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(CONFIGS.parent / "benchmarks"))
    import discrete_sac_classic

    discrete_sac_classic.write_zoo_config(tmp_path / "written.yml")
    assert (tmp_path / "written.yml").read_text() == (CONFIGS / "discrete_sac_classic.yml").read_text(), (
        "zoo_configs/discrete_sac_classic.yml drifted: python benchmarks/discrete_sac_classic.py --write-zoo-config")


def test_zoo_trains_discrete_sac_on_a_classic_task_with_its_entry(tmp_path):
    command = [sys.executable, "-m", "sb3_ecpp.zoo", "train", "--algo", "discrete_sac", "--env", "Acrobot-v1",
               "--conf-file", str(CONFIGS / "discrete_sac_classic.yml"), "-n", "256", "-f", str(tmp_path),
               "--eval-freq", "-1", "--seed", "0"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    from sb3_ecpp import DiscreteSAC

    model = DiscreteSAC.load(tmp_path / "discrete_sac" / "Acrobot-v1_1" / "Acrobot-v1.zip")
    assert (model.exploration, model.critic_entropy, model.buffer_size) == ("epsilon_greedy", "centred", 100_000)
    assert model.num_timesteps >= 256 and model._n_updates > 0
