import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import sb3_ecpp  # noqa: F401
from sb3_ecpp.planners import (
    PLANNERS,
    ACOPlanner,
    BoustrophedonPlanner,
    GreedyPlanner,
    PSOPlanner,
    RandomSafePlanner,
    RRTPlanner,
)
from sb3_ecpp.envs import EnergyCoverageEnv, generate_map
from sb3_ecpp.evaluation import evaluate

ALL = [RRTPlanner, PSOPlanner, ACOPlanner, GreedyPlanner, BoustrophedonPlanner]
MAP_IDS = ["sb3_ecpp/EnergyCoverage-Map1-v0", "sb3_ecpp/EnergyCoverage-Map2-v0", "sb3_ecpp/EnergyCoverage-Map3-v0"]


def generated_worlds(n=20):
    worlds = []
    for seed in range(n):
        grid_map = generate_map(15, layout=["strategic", "random", "path_constrained", "sparse"][seed % 4], seed=seed)
        # a battery between the tightest workable one and the paper's 100
        tight = 2 * int(grid_map.return_distance.max()) + 10 + 2
        worlds.append(dict(map=grid_map, max_energy=float(max(tight, 40 if seed % 2 else 100))))
    return worlds


#: every planner; ACO, the slowest, in the slow run only (its determinism test below stays in the default run)
ALL_ACO_SLOW = [pytest.param(p, marks=pytest.mark.slow) if p is ACOPlanner else p for p in ALL]


@pytest.mark.parametrize("planner_class", ALL_ACO_SLOW)
def test_planner_through_sb3_evaluate_policy_and_ours_with_two_envs(planner_class):
    venv = make_vec_env("sb3_ecpp/EnergyCoverage-Map1-v0", n_envs=2, seed=0)
    planner = planner_class(venv, seed=0)
    mean_reward, _ = evaluate_policy(planner, venv, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean_reward)
    result = evaluate(planner_class(venv, seed=0), "sb3_ecpp/EnergyCoverage-Map1-v0", n_episodes=2, n_envs=2)
    assert len(result.episodes) == 2
    assert result.summary["coverage_pct"].mean > 90
    assert result.summary["stranded"].mean == 0 and result.summary["violations"].mean == 0


@pytest.mark.parametrize("planner_class", ALL_ACO_SLOW)
@pytest.mark.parametrize("mode", ["energy", "paper"])
def test_energy_aware_planners_are_safe_on_the_three_maps(planner_class, mode):
    for env_id in MAP_IDS:
        for max_energy in (100.0, 40.0):
            kwargs = dict(observation_mode=mode, max_energy=max_energy)
            planner = planner_class(EnergyCoverageEnv(**kwargs), seed=1)
            result = evaluate(planner, env_id, n_episodes=1, env_kwargs=kwargs)
            episode = result.episodes[0]
            assert episode["stranded"] == 0 and episode["violations"] == 0, (env_id, max_energy)
            if planner_class is GreedyPlanner:
                assert episode["coverage_pct"] == 100.0 and episode["success"] == 1.0


@pytest.mark.parametrize("planner_class", [pytest.param(p, marks=pytest.mark.slow) if p in (ACOPlanner, PSOPlanner)
                                           else p for p in ALL])
def test_energy_aware_planners_are_safe_on_20_generated_maps(planner_class):
    for world in generated_worlds():
        env = EnergyCoverageEnv(**world)
        planner = planner_class(env, seed=0)
        result = evaluate(planner, lambda: EnergyCoverageEnv(**world), n_episodes=1)
        episode = result.episodes[0]
        assert episode["stranded"] == 0 and episode["violations"] == 0
        if planner_class is GreedyPlanner:
            assert episode["coverage_pct"] == 100.0 and episode["success"] == 1.0


def test_greedy_in_a_tight_30x30_field_with_three_chargers():
    grid_map = generate_map(30, n_chargers=3, seed=4)
    max_energy = float(2 * grid_map.return_distance.max() + 10 + 4)
    env_factory = lambda: EnergyCoverageEnv(map=grid_map, max_energy=max_energy)  # noqa: E731
    result = evaluate(GreedyPlanner(env_factory(), seed=0), env_factory, n_episodes=1)
    episode = result.episodes[0]
    assert episode["coverage_pct"] == 100.0 and episode["violations"] == 0 and episode["recharges"] > 5


def test_a_sweep_hops_chargers_to_a_cell_out_of_range_from_where_it_recharged():
    # on this field at E_max 30 the sweep's next cell after a recharge lies out of range from that charger: going for
    # it turned back to the same charger for ever (39 % coverage at the step limit) until the planner hopped
    grid_map = generate_map(15, seed=10_022)
    env_factory = lambda: EnergyCoverageEnv(map=grid_map, max_energy=30.0)  # noqa: E731
    episode = evaluate(BoustrophedonPlanner(env_factory()), env_factory, n_episodes=1).episodes[0]
    assert episode["coverage_pct"] == 100.0 and episode["success"] == 1.0 and episode["violations"] == 0


def test_energy_unaware_planner_runs_out():
    env_factory = lambda: EnergyCoverageEnv(map="map2", max_energy=40)  # noqa: E731
    aware = evaluate(BoustrophedonPlanner(env_factory()), env_factory, n_episodes=1).episodes[0]
    unaware = evaluate(BoustrophedonPlanner(env_factory(), energy_aware=False), env_factory, n_episodes=1).episodes[0]
    assert aware["stranded"] == 0 and aware["violations"] == 0
    assert unaware["violations"] > 0 or unaware["stranded"] == 1


@pytest.mark.parametrize("planner_class", [RRTPlanner, PSOPlanner, ACOPlanner, RandomSafePlanner])
def test_planners_are_deterministic_for_a_seed(planner_class):
    env_factory = lambda: EnergyCoverageEnv(map="map3")  # noqa: E731
    runs = [evaluate(planner_class(env_factory(), seed=7), env_factory, n_episodes=1).episodes[0] for _ in range(2)]
    assert runs[0] == runs[1]


def test_planner_predict_is_batched_like_sb3():
    venv = make_vec_env("sb3_ecpp/EnergyCoverage-Map2-v0", n_envs=3, seed=0)
    obs = venv.reset()
    planner = GreedyPlanner(venv)
    actions, state = planner.predict(obs, episode_start=np.ones(3, dtype=bool))
    assert actions.shape == (3,) and state is None
    single, _ = planner.predict(obs[0])
    assert np.shape(single) == ()
    with pytest.raises(ValueError, match="expected observations of shape"):
        planner.predict(obs[0, 0])


def test_planner_reads_stacked_frames_and_rejects_ambiguous_ones():
    from sb3_ecpp.envs import FrameHistory

    env = FrameHistory(EnergyCoverageEnv(map="map1"), history=4)
    obs, _ = env.reset(seed=0)
    planner = GreedyPlanner(env.unwrapped)
    action, _ = planner.predict(obs)
    assert action in range(4)
    with pytest.raises(ValueError, match="cannot tell the frame layout"):
        GreedyPlanner(max_energy=100.0, energy_per_move=1.0, min_energy=10.0).predict(obs)


def test_registry_and_bad_arguments():
    assert set(PLANNERS) >= {"rrt", "pso", "aco", "greedy", "boustrophedon"}
    with pytest.raises(ValueError, match="goal_bias"):
        RRTPlanner(goal_bias=2.0)
    with pytest.raises(ValueError, match="sweep"):
        BoustrophedonPlanner(sweep="diagonal")
    with pytest.raises(ValueError, match=r"max_energy \(E_max\) must be > 0"):
        GreedyPlanner(max_energy=0, energy_per_move=1, min_energy=10)


def _final_infos_of_evaluate_policy(planner, env, n_episodes=1):
    """SB3's own evaluate_policy on a planner, with the last info of each episode."""
    from stable_baselines3.common.evaluation import evaluate_policy

    finals = []

    def keep_final(locals_, _globals):
        if locals_["done"]:
            finals.append(locals_["info"])

    evaluate_policy(planner, env, n_eval_episodes=n_episodes, callback=keep_final)
    return finals


@pytest.mark.parametrize("name", sorted(set(PLANNERS) - {"tour_quality"}))  # 20 s of polishing; see test_tour.py
@pytest.mark.parametrize("how", ["constructor", "bind"])
def test_each_planner_bound_the_documented_way_is_safe_at_emax_40_in_sb3_evaluate_policy(name, how):
    import gymnasium as gym

    env = gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", map="map3", max_energy=40.0)
    planner = PLANNERS[name](env, seed=0) if how == "constructor" else PLANNERS[name](seed=0).bind(env)
    assert planner.max_energy == 40.0
    (info,) = _final_infos_of_evaluate_policy(planner, env)
    assert not info["stranded"] and info["violations"] == 0
    if name != "random_safe":  # the safe random walk is a floor, not a planner that finishes
        assert info["coverage"] == 1.0 and info["success"]


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_a_planner_without_its_env_refuses_to_act(name):
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy

    from sb3_ecpp.planners import UnboundPlannerError

    env = gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", max_energy=40.0)
    planner = PLANNERS[name](seed=0)
    assert not planner.is_bound
    with pytest.raises(UnboundPlannerError, match=r"bind\(env\)"):
        evaluate_policy(planner, env, n_eval_episodes=1)
    with pytest.raises(UnboundPlannerError, match="does not know the battery"):
        evaluate(planner, lambda: EnergyCoverageEnv(map="map1", max_energy=40.0), n_episodes=1)


def test_a_planner_bound_to_another_battery_is_refused():
    planner = GreedyPlanner(EnergyCoverageEnv(map="map1"))  # E_max 100
    with pytest.raises(ValueError, match="bound to max_energy=100.0, but the env .* has max_energy=40.0"):
        evaluate(planner, lambda: EnergyCoverageEnv(map="map1", max_energy=40.0), n_episodes=1)
    with pytest.raises(ValueError, match="was given max_energy=40.0, but the env it acts on has max_energy=100.0"):
        GreedyPlanner(EnergyCoverageEnv(map="map1"), max_energy=40.0)
    with pytest.raises(ValueError, match="but not energy_per_move, min_energy"):
        GreedyPlanner(max_energy=40.0)
    with pytest.raises(TypeError, match="has no 'max_energy'"):
        GreedyPlanner().bind(object())


def test_a_planner_given_all_three_energy_parameters_needs_no_env():
    planner = GreedyPlanner(max_energy=40.0, energy_per_move=1.0, min_energy=10.0)
    result = evaluate(planner, lambda: EnergyCoverageEnv(map="map2", max_energy=40.0), n_episodes=1)
    assert result.episodes[0]["coverage_pct"] == 100.0 and result.episodes[0]["violations"] == 0


def test_the_compiled_path_search_takes_the_path_of_the_distance_field():
    from sb3_ecpp.envs.grid import bfs_distances, descend
    from sb3_ecpp.planners.grid_paths import shortest_path

    rng = np.random.default_rng(0)
    found = 0
    for trial in range(300):
        n_rows, n_cols = (int(v) for v in rng.integers(1, 12, 2))
        free = rng.random((n_rows, n_cols)) > 0.3
        start = (int(rng.integers(n_rows)), int(rng.integers(n_cols)))
        goal = (int(rng.integers(n_rows)), int(rng.integers(n_cols)))
        limit = None if trial % 3 else int(rng.integers(0, 10))
        expected = descend(free, bfs_distances(free, [goal], max_distance=limit), start)
        assert shortest_path(free, start, goal, limit) == expected
        found += bool(expected)
    assert found > 50  # most trials have a path to compare, not only empty ones
