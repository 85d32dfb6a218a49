"""The training recipes: their settings, checkpoint selection, reloading, and a cheap learning check."""

import numpy as np
import pytest

from sb3_ecpp import DiscreteSAC
from sb3_ecpp.paper import PAPER_HYPERPARAMETERS
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.training import TrainedPolicy, train_model
from sb3_ecpp.recipe import PRESETS, TrainConfig, hyperparameters, recipe_env_kwargs

FAST = {"learning_starts": 100, "batch_size": 16, "policy_kwargs": {"net_arch": [32]}}


def test_egocentric_recipe_settings():
    settings = hyperparameters("discrete_sac")
    assert settings["policy"] == "MlpPolicy"
    assert settings["use_masking"] and settings["n_steps"] == 3
    assert (settings["gamma"], settings["critic_learning_rate"], settings["target_entropy_ratio"]) == (0.9, 3e-4, 0.1)
    assert recipe_env_kwargs({"map": "map2", "observation_mode": None}, "egocentric") == {
        "map": "map2", "observation_mode": "frontier"}
    assert recipe_env_kwargs({"map": "map2", "observation_mode": "energy"}, "egocentric")["observation_mode"] == "energy"


def test_paper_settings_are_table_1():
    settings = hyperparameters("discrete_sac", extractor="paper", paper=True, view="global")
    assert settings["policy"] == "CoveragePolicy"
    assert settings["policy_kwargs"]["features_extractor_kwargs"]["attention"] == "full"
    for key, value in PAPER_HYPERPARAMETERS.items():
        assert settings[key] == value, key
    assert "use_masking" not in settings
    # not Table 1's (it has none) but the ratio every run of the paper's system here has used, whatever the default
    assert settings["target_entropy_ratio"] == 0.5
    assert settings["policy_kwargs"]["net_arch"] == []  # the paper's linear output layer after the LSTM


def test_the_paper_preset_trains_on_the_papers_reward_unless_told_otherwise():
    paper = PRESETS["paper"]
    assert paper.env_kwargs({"map": "map1"})["stranded_penalty"] == 0.0  # eq. 4 alone
    assert paper.env_kwargs({"map": "map1", "stranded_penalty": 50.0})["stranded_penalty"] == 50.0
    assert "stranded_penalty" not in PRESETS["recipe"].env_kwargs({"map": "map1"})
    env = paper.make_env({"map": "map1"})()
    assert env.unwrapped.stranded_penalty == 0.0


def test_recipe_rejects_bad_choices():
    with pytest.raises(ValueError, match="view"):
        hyperparameters("discrete_sac", view="sideways")
    with pytest.raises(ValueError, match="extractor"):
        hyperparameters("discrete_sac", extractor="resnet")
    with pytest.raises(ValueError, match="LSTM"):
        hyperparameters("discrete_sac", extractor="mlp", history=4)
    with pytest.raises(ValueError, match="unknown algorithm"):
        hyperparameters("a2c")


def test_best_checkpoint_is_kept_and_reloads_on_another_map(tmp_path):
    model, config = train_model(TrainConfig.bare("discrete_sac", env={"map": "map1", "max_steps": 60}, timesteps=600,
                                                 overrides=FAST, eval_freq=200, eval_episodes=1), out=tmp_path)
    checkpoint = config["checkpoint"]
    assert checkpoint["best_step"] in (200, 400, 600)
    assert 0.0 < checkpoint["best_coverage_pct"] <= 100.0
    assert (tmp_path / "model.zip").exists() and (tmp_path / "last_model.zip").exists()
    if checkpoint["best_step"] != 600:  # an earlier checkpoint won: the final weights are kept beside it
        last = DiscreteSAC.load(tmp_path / "last_model.zip")
        best, final = model.policy.state_dict(), last.policy.state_dict()
        assert any(not (best[k] == final[k]).all() for k in best)
    assert config["deterministic_eval"] is False and config["view"] == "egocentric"
    trained = TrainedPolicy.load(tmp_path)
    factory = trained.env_factory({"map": "map2", "max_steps": 60})  # the observation settings come from the run
    assert factory().observation_space.shape == model.observation_space.shape
    result = evaluate(trained.model, factory, n_episodes=1, seed=0, deterministic=trained.deterministic)
    assert result.summary["violations"].mean == 0.0  # masks keep it safe whatever it learned


@pytest.mark.slow  # 40 s: a learning check
def test_recipe_learns_the_small_example_map():
    model, config = train_model(TrainConfig.bare("discrete_sac", env={"map": "paper_example", "max_energy": 30},
                                                 timesteps=2_000, eval_freq=500, eval_episodes=2))
    assert isinstance(model, DiscreteSAC)
    trained = TrainedPolicy(model, config)
    result = evaluate(model, trained.env_factory({"map": "paper_example", "max_energy": 30}), n_episodes=5, seed=1,
                      deterministic=False)
    # random safe moves cover 72 % of this map and always run into the 66-step limit
    assert result.summary["coverage_pct"].mean >= 95.0
    assert result.summary["stranded"].mean == 0.0
    assert np.mean([e["path_length"] for e in result.episodes]) < 60


def test_the_zoo_files_of_the_recipe_are_the_recipe():
    """Every file in zoo_configs/ but the classic tasks' is written from sb3_ecpp.recipe; none may drift from it (the
    classic tasks' file is written by benchmarks/discrete_sac_classic.py, and tests/test_zoo.py checks it)."""
    from pathlib import Path

    import yaml

    from sb3_ecpp.recipe import PRESETS, ZOO_FILES, zoo_hyperparameters

    folder = Path(__file__).resolve().parent.parent / "zoo_configs"
    assert sorted(p.name for p in folder.glob("*.yml") if p.name != "discrete_sac_classic.yml") == sorted(ZOO_FILES)
    for name, (_, config, budgets, _, policy) in ZOO_FILES.items():
        on_disk = yaml.safe_load((folder / name).read_text())
        assert on_disk == zoo_hyperparameters(config, budgets, policy), f"{name}: regenerate: python -m sb3_ecpp.recipe"
    on_disk = yaml.safe_load((folder / "discrete_sac_egocentric.yml").read_text())
    entry = on_disk["sb3_ecpp/EnergyCoverage-Map1-v0"]
    recipe = PRESETS["recipe"].hyperparameters()
    assert entry["gamma"] == recipe["gamma"] and entry["n_steps"] == recipe["n_steps"]
    assert entry["env_kwargs"] == {"observation_mode": "frontier"}
    dqn = yaml.safe_load((folder / "dqn.yml").read_text())["sb3_ecpp/EnergyCoverage-Map1-v0"]
    assert dqn["env_wrapper"] == ["sb3_ecpp.envs.wrappers.SafetyShield"]  # as sb3-ecpp train --algo dqn runs it
    assert "features_extractor_class=CoverageAttentionLSTMExtractor" in dqn["policy_kwargs"]


def test_a_preset_trains_as_the_command_line_does(tmp_path):
    """train_model(PRESETS["recipe"].replace(...)) is what sb3-ecpp train runs: the same arguments reach the run."""
    import yaml

    from sb3_ecpp.cli import _resolve_paper_settings, _training_kwargs, build_parser
    from sb3_ecpp.recipe import PRESETS, TrainConfig

    _, config = train_model(PRESETS["recipe"].replace(eval_freq=0, pretrain_steps=50, env={"map": "paper_example"},
                                                      timesteps=200), out=tmp_path / "preset")
    args = build_parser().parse_args(["train", "--map", "paper_example", "--eval-freq", "0", "--pretrain-steps", "50"])
    _resolve_paper_settings(args)
    cli = _training_kwargs(args)
    recorded = yaml.safe_load((tmp_path / "preset" / "config.yaml").read_text())["arguments"]
    for key in ("view", "extractor", "history", "paper", "eval_freq", "demonstrations", "pretrain_steps", "overrides"):
        assert recorded[key] == cli[key], key
    assert recorded["env_kwargs"]["observation_mode"] == "frontier"
    # config.yaml holds the run's TrainConfig, which loads back into the dataclass
    trained = TrainedPolicy.load(tmp_path / "preset")
    assert trained.train_config == PRESETS["recipe"].replace(eval_freq=0, pretrain_steps=50, timesteps=200,
                                                             env=recorded["env_kwargs"], deterministic_eval=False)
    paper = PRESETS["paper"]
    assert (paper.view, paper.extractor, paper.observation_mode, paper.demonstrations) == ("global", "paper", "paper", 0)
    assert TrainConfig.from_dict(paper.to_dict()) == paper
    with pytest.raises(ValueError, match="unknown TrainConfig fields \\['nope'\\]"):
        TrainConfig.from_dict({"nope": 1})
