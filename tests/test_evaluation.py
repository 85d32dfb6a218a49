import numpy as np
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure

import sb3_ecpp  # noqa: F401
from sb3_ecpp import DiscreteSAC
from sb3_ecpp.planners import GreedyPlanner
from sb3_ecpp.callbacks import CoverageEvalCallback, CoverageMetricsCallback
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import METRICS, evaluate, summarize, t_quantile_95


def test_summary_statistics():
    stat = summarize([1.0, 2.0, 3.0, 4.0])
    assert stat.mean == 2.5 and stat.std == pytest.approx(np.std([1, 2, 3, 4], ddof=1))
    assert stat.ci95 == pytest.approx(3.182 * stat.std / 2)
    assert t_quantile_95(1000) == 1.96
    assert summarize([5.0]).std == 0.0


def test_records_match_the_env_info():
    env_factory = lambda: EnergyCoverageEnv(map="map1")  # noqa: E731
    result = evaluate(GreedyPlanner(env_factory()), env_factory, n_episodes=2, seed=0)
    assert len(result.episodes) == 2 and set(result.summary) == set(METRICS)
    episode = result.episodes[0]
    assert episode["coverage_pct"] == 100.0 and episode["success"] == 1.0
    assert episode["path_ratio"] == pytest.approx(episode["path_length"] / 201)
    assert episode["energy_efficiency_pct"] == pytest.approx(100 * 202 / episode["energy_used"])
    assert episode["length"] == episode["path_length"] + episode["collisions"]


def test_evaluate_and_sb3_evaluate_policy_agree_for_a_model():
    venv = make_vec_env("sb3_ecpp/EnergyCoverage-Map1-v0", n_envs=1, seed=0, env_kwargs={"max_steps": 50})
    model = DQN("MlpPolicy", venv, seed=0, learning_starts=10, buffer_size=500)
    sb3_mean, _ = evaluate_policy(model, venv, n_eval_episodes=2, warn=False)
    ours = evaluate(model, "sb3_ecpp/EnergyCoverage-Map1-v0", n_episodes=2, env_kwargs={"max_steps": 50})
    assert ours.summary["return"].mean == pytest.approx(sb3_mean, rel=1e-5)
    assert ours.summary["length"].mean == 50


def test_masks_are_passed_to_methods_that_take_them():
    model = DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="map2", max_energy=40), use_masking=True, seed=0)
    result = evaluate(model, "sb3_ecpp/EnergyCoverage-Map2-v0", n_episodes=2, env_kwargs={"max_energy": 40},
                      deterministic=False)
    # an untrained policy restricted to the masks never collides, strands or violates
    assert result.summary["collisions"].mean == 0 and result.summary["violations"].mean == 0
    assert result.summary["stranded"].mean == 0
    unmasked = evaluate(model, "sb3_ecpp/EnergyCoverage-Map2-v0", n_episodes=2, use_masks=False,
                        env_kwargs={"max_energy": 40}, deterministic=False)
    assert unmasked.summary["collisions"].mean > 0


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_episodes"):
        evaluate(GreedyPlanner(), "sb3_ecpp/EnergyCoverage-Map1-v0", n_episodes=0)
    with pytest.raises(TypeError, match="has no predict"):
        evaluate(object(), "sb3_ecpp/EnergyCoverage-Map1-v0", n_episodes=1)


def test_callbacks_record_the_metrics(tmp_path):
    env_kwargs = {"max_steps": 60}
    venv = make_vec_env("sb3_ecpp/EnergyCoverage-Map1-v0", n_envs=2, seed=0, env_kwargs=env_kwargs)
    eval_env = make_vec_env("sb3_ecpp/EnergyCoverage-Map1-v0", n_envs=1, seed=1, env_kwargs=env_kwargs)
    model = DiscreteSAC("MlpPolicy", venv, learning_starts=50, buffer_size=1_000, seed=0,
                        policy_kwargs=dict(net_arch=[32]), use_masking=True)
    eval_callback = CoverageEvalCallback(eval_env, n_eval_episodes=2, eval_freq=100,
                                         best_model_save_path=str(tmp_path), log_path=str(tmp_path))
    metrics = CoverageMetricsCallback()
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(400, callback=[eval_callback, metrics], log_interval=1)
    assert metrics.episodes == 6  # 2 envs x 200 steps / 60 steps per episode
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in ("rollout/coverage", "rollout/violations", "rollout/stranded", "rollout/energy_efficiency_pct",
                "eval/coverage_pct", "eval/violations", "eval/success_rate", "train/ent_coef"):
        assert key in header
    assert eval_callback.last_summary["violations"].mean == 0
    assert (tmp_path / "best_model.zip").exists() and (tmp_path / "evaluations.npz").exists()
    data = np.load(tmp_path / "evaluations.npz")
    assert data["coverage"].shape == (2, 2)


def test_a_model_trained_without_masks_is_evaluated_without_them():
    from sb3_ecpp.evaluation import takes_action_masks

    env = EnergyCoverageEnv(map="paper_example", max_energy=30)
    assert takes_action_masks(DiscreteSAC("MlpPolicy", env, use_masking=True))
    assert not takes_action_masks(DiscreteSAC("MlpPolicy", env, use_masking=False))


def test_turns_are_a_metric_of_every_evaluation():
    from sb3_ecpp.envs import EnergyCoverageEnv
    from sb3_ecpp.planners import GreedyPlanner

    result = evaluate(GreedyPlanner(EnergyCoverageEnv(map="map1")), lambda: EnergyCoverageEnv(map="map1"),
                      n_episodes=1)
    episode = result.episodes[0]
    assert episode["turns"] > 0 and result.summary["turns"].mean == episode["turns"]
    assert episode["turns_per_100_moves"] == pytest.approx(100 * episode["turns"] / episode["path_length"])
