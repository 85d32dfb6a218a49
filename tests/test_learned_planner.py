"""The target-choice decision, its tour demonstrator, and a trained choice policy behind the planners' predict()."""

import functools

import numpy as np
import pytest

from sb3_ecpp.envs import EnergyCoverageEnv, generate_map
from sb3_ecpp.planners.learned.choice import TargetChoice
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.planners.learned.training import (
    TourGuide,
    collect_search_demonstrations,
    collect_tour_demonstrations,
    make_target_env,
    train_learned_planner,
)
from sb3_ecpp.planners import GreedyPlanner, LearnedPlanner
from sb3_ecpp.planners.tour import plan_tour
from sb3_ecpp.planners.walks import moves_per_charge


def run_episode(env, choose, seed=0):
    obs, info = env.reset(seed=seed)
    while True:
        assert env.observation_space.contains(obs)
        obs, _, terminated, truncated, info = env.step(choose(obs, env.action_masks()))
        if terminated or truncated:
            return info


def nearest_else_charger(obs, mask):
    return int(np.flatnonzero(mask)[0])


@pytest.mark.parametrize("map_name", ["map1", "map2", "map3"])
@pytest.mark.parametrize("max_energy", [100.0, 40.0])
def test_always_the_first_candidate_is_the_greedy_planner(map_name, max_energy):
    env = TargetChoice(EnergyCoverageEnv(map=map_name, max_energy=max_energy))
    info = run_episode(env, nearest_else_charger)
    factory = lambda: EnergyCoverageEnv(map=map_name, max_energy=max_energy)  # noqa: E731
    greedy = evaluate(GreedyPlanner(factory()), factory, n_episodes=1).episodes[0]
    assert info["success"] and info["path_length"] == greedy["path_length"]


def test_any_masked_choice_is_safe_and_the_return_is_the_path_saved():
    rng = np.random.default_rng(0)
    for seed in range(6):
        env = make_target_env({"max_energy": 40.0})
        obs, _ = env.reset(seed=seed)
        total = 0.0
        while True:
            mask = env.action_masks()
            obs, reward, terminated, truncated, info = env.step(int(rng.choice(np.flatnonzero(mask))))
            total += reward
            if terminated or truncated:
                break
        assert info["violations"] == 0 and not info["stranded"]
        if info["success"]:
            assert total == info["reachable_cells"] - 1 - info["path_length"]


def test_a_choice_outside_the_mask_is_refused():
    env = TargetChoice(EnergyCoverageEnv(map="map1"))
    env.reset(seed=0)
    mask = env.action_masks()
    assert not mask[-1]  # on the base, with cells in reach: no charger action
    with pytest.raises(ValueError, match="is not allowed here"):
        env.step(len(mask) - 1)


@pytest.mark.parametrize("max_energy, routing_time", [(100.0, 0.0), (40.0, 0.0), (40.0, 0.5)])
def test_the_tour_guide_follows_the_tour_within_two_percent(max_energy, routing_time, monkeypatch):
    """Safe, complete and within 2 % of the tour planner's covering walk; a guide that routes its sorties too (its
    routed walk is kept only where it is shorter)."""
    if routing_time:
        pytest.importorskip("pyvrp")
        from sb3_ecpp.planners import sortie_routing

        # a routing search bounded by iterations, not by the seconds a busy machine gives it: the same walks on
        # every machine (a walk found in some number of iterations can be longer than the plain one)
        monkeypatch.setattr(sortie_routing, "route_sorties",
                            functools.partial(sortie_routing.route_sorties, max_iterations=500))
        routing_time = 60.0
    for seed in range(3):
        env = make_target_env({"max_energy": max_energy})
        env.reset(seed=seed)
        grid_map = env.unwrapped.grid_map
        covered = np.zeros_like(grid_map.free)
        covered[grid_map.base] = True
        tour = plan_tour(grid_map.free, grid_map.chargers, grid_map.base, covered,
                         moves_per_charge(max_energy, 1.0, 10.0))
        guide = TourGuide(env, routing_time=routing_time)
        info = run_episode(env, lambda obs, mask: guide.act(), seed=seed)
        assert info["success"] and info["violations"] == 0
        assert info["path_length"] <= 1.02 * tour.length


def test_the_tour_guide_refuses_a_negative_routing_time():
    with pytest.raises(ValueError, match="routing_time"):
        TourGuide(make_target_env({"max_energy": 40.0}), routing_time=-1.0)


@pytest.fixture(scope="module")
def cloned_model(tmp_path_factory):
    out = tmp_path_factory.mktemp("learned")
    demos = collect_tour_demonstrations(lambda: make_target_env({"max_energy": 40.0}), 3, seed=5)
    assert [e["violations"] for e in demos.episodes] == [0.0, 0.0, 0.0]
    model = train_learned_planner(0, out=out, demonstrations=demos, pretrain_steps=300)
    return model, out


def test_a_trained_choice_policy_plans_safely_behind_predict(cloned_model):
    from stable_baselines3.common.evaluation import evaluate_policy

    model, out = cloned_model
    assert (out / "model.zip").exists() and (out / "config.yaml").exists()
    factory = lambda: EnergyCoverageEnv(map="map3", max_energy=40.0)  # noqa: E731
    planner = LearnedPlanner(out / "model.zip", factory())
    episode = evaluate(planner, factory, n_episodes=1).episodes[0]
    assert episode["success"] == 1.0 and episode["violations"] == 0 and episode["stranded"] == 0
    env = factory()
    rewards, _ = evaluate_policy(LearnedPlanner(model, env), env, n_eval_episodes=1)
    assert np.isfinite(rewards)


def test_the_learned_planner_and_its_env_make_the_same_walk(cloned_model):
    model, _ = cloned_model
    grid_map = generate_map(15, seed=3)
    env = TargetChoice(EnergyCoverageEnv(map=grid_map, max_energy=40.0))
    info = run_episode(env, lambda obs, mask: int(model.predict(obs[None], deterministic=True,
                                                                 action_masks=mask[None])[0][0]))
    factory = lambda: EnergyCoverageEnv(map=grid_map, max_energy=40.0)  # noqa: E731
    own = evaluate(LearnedPlanner(model, factory(), shorten=False), factory, n_episodes=1).episodes[0]
    assert own["path_length"] == info["path_length"]
    planner = LearnedPlanner(model, factory())
    shortened = evaluate(planner, factory, n_episodes=1).episodes[0]
    assert shortened["success"] == 1.0 and shortened["violations"] == 0
    assert shortened["path_length"] <= own["path_length"] and planner.last_plan_time_s > 0


def test_a_model_of_another_env_is_refused():
    from sb3_ecpp.discrete_sac import DiscreteSAC

    model = DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="map1"))  # Discrete(4) moves, not choices
    with pytest.raises(ValueError, match="not trained on a TargetChoice env"):
        LearnedPlanner(model, EnergyCoverageEnv(map="map1"), n_candidates=8)


def test_reset_option_max_energy_and_the_random_battery():
    from sb3_ecpp.planners.learned.training import RandomBattery

    env = EnergyCoverageEnv(map="map1")
    _, info = env.reset(options={"max_energy": 40.0})
    assert env.max_energy == 40.0 and info["energy"] == 40.0
    with pytest.raises(ValueError, match=r"options\['max_energy'\] must be finite"):
        env.reset(options={"max_energy": float("nan")})
    batteries = RandomBattery(EnergyCoverageEnv(map="random"), (35.0, 100.0))
    drawn = [batteries.reset(seed=s)[1]["energy"] for s in (0, 1, 0)]
    assert drawn[0] == drawn[2] != drawn[1] and all(35.0 <= e <= 100.0 for e in drawn)
    with pytest.raises(ValueError, match="battery must be"):
        RandomBattery(EnergyCoverageEnv(map="map1"), (50.0, 40.0))


def test_the_shipped_policy_plans_without_training():
    from sb3_ecpp import pretrained

    assert pretrained.names() == ["learned-planner-v1"]
    assert pretrained.config("learned-planner-v1")["n_candidates"] == 8
    factory = lambda: EnergyCoverageEnv(map="map2", max_energy=40.0)  # noqa: E731
    episode = evaluate(LearnedPlanner("learned-planner-v1", factory()), factory, n_episodes=1).episodes[0]
    assert episode["success"] == 1.0 and episode["violations"] == 0 and episode["stranded"] == 0
    with pytest.raises(ValueError, match="no shipped policy 'nope'; shipped: learned-planner-v1"):
        pretrained.load("nope")


def test_a_truncated_choice_episode_reports_its_final_choices_and_then_needs_a_reset():
    import gymnasium

    env = TargetChoice(EnergyCoverageEnv(map="map1", max_steps=3))
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(0)  # three moves or fewer: not yet truncated
    while not truncated:
        _, _, terminated, truncated, info = env.step(0)
    assert not terminated and info["action_masks"].shape == (9,) and info["action_masks"].any()
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(0)


def test_the_search_keeps_the_shortest_of_its_walks_and_is_seeded(cloned_model):
    model, _ = cloned_model
    factory = lambda: EnergyCoverageEnv(map="map3", max_energy=40.0)  # noqa: E731
    first = evaluate(LearnedPlanner(model, factory()), factory, n_episodes=1).episodes[0]
    searched = [evaluate(LearnedPlanner(model, factory(), samples=4, seed=1), factory, n_episodes=1).episodes[0]
                for _ in range(2)]
    assert all(e["success"] == 1.0 and e["violations"] == 0 and e["stranded"] == 0 for e in searched)
    assert searched[0]["path_length"] == searched[1]["path_length"] <= first["path_length"]


def test_self_imitation_records_the_shortest_of_the_models_own_tries(cloned_model):
    model, _ = cloned_model
    factory = lambda: make_target_env({"max_energy": 40.0})  # noqa: E731
    greedy_only = collect_search_demonstrations(factory, model, 3, seed=7, samples=0)
    searched = collect_search_demonstrations(factory, model, 3, seed=7, samples=4)
    assert all(e["coverage"] == 1.0 and e["stranded"] == 0 for e in searched.episodes)
    paths = [e["path_length"] for e in searched.episodes]
    assert all(s <= g for s, g in zip(paths, [e["path_length"] for e in greedy_only.episodes]))
    # one whole try per episode, every recorded action an allowed one
    assert searched.dones.sum() == 3
    assert searched.action_masks[np.arange(len(searched)), searched.actions].all()
    with pytest.raises(ValueError, match="temperature"):
        collect_search_demonstrations(factory, model, 1, temperature=0.0)


def test_the_time_limit_stops_the_search_after_the_first_walk(cloned_model):
    model, _ = cloned_model
    factory = lambda: EnergyCoverageEnv(map="map3", max_energy=40.0)  # noqa: E731
    unlimited, limited = (LearnedPlanner(model, factory(), samples=3, seed=1, time_limit=limit)
                          for limit in (None, 1e-6))
    episodes = [evaluate(planner, factory, n_episodes=1).episodes[0] for planner in (unlimited, limited)]
    assert (unlimited.last_plan_walks, limited.last_plan_walks) == (4, 1)
    # the limited search is the first walk alone, safe and complete
    first = evaluate(LearnedPlanner(model, factory()), factory, n_episodes=1).episodes[0]
    assert episodes[1]["path_length"] == first["path_length"] and episodes[1]["success"] == 1.0


def test_the_search_settings_are_checked(cloned_model):
    model, _ = cloned_model
    env = EnergyCoverageEnv(map="map1")
    with pytest.raises(ValueError, match="samples must be a whole number >= 0"):
        LearnedPlanner(model, env, samples=-1)
    with pytest.raises(ValueError, match="temperature must be a finite number > 0"):
        LearnedPlanner(model, env, samples=2, temperature=0.0)
    with pytest.raises(ValueError, match="time_limit must be a finite number of seconds > 0"):
        LearnedPlanner(model, env, samples=2, time_limit=0)

    class PredictOnly:  # SB3's predict() and nothing else: no logits to sample from
        action_space = model.action_space

        def predict(self, observation, **kwargs):
            return model.predict(observation, **kwargs)

    assert LearnedPlanner(PredictOnly(), env).samples == 0
    with pytest.raises(ValueError, match="samples=2 needs the actor's logits"):
        LearnedPlanner(PredictOnly(), env, samples=2)


def test_the_numpy_forward_is_the_actors_own(cloned_model):
    import torch as th

    from sb3_ecpp.planners.learned.planner import _logits_function

    model, _ = cloned_model
    env = make_target_env({"max_energy": 40.0})
    observations = np.stack([env.reset(seed=s)[0] for s in range(5)])
    logits = _logits_function(model)
    assert logits.__name__ == "numpy_logits"
    with th.no_grad():
        expected = model.policy.actor.logits(th.as_tensor(observations)).numpy()
    np.testing.assert_allclose(np.stack([logits(o) for o in observations]), expected, rtol=1e-5, atol=1e-5)


def _python_and_compiled(model, grid_map, max_energy):
    """The Python reference walk's decisions and the compiled walk's trace, from the episode start."""
    from sb3_ecpp.planners.learned.choice import TargetChooser
    from sb3_ecpp.planners.base import EnvPlan
    from sb3_ecpp.planners.learned.planner import numpy_layers
    from sb3_ecpp.planners.learned.compiled import CompiledRollout

    env = EnergyCoverageEnv(map=grid_map, max_energy=max_energy)
    planner = LearnedPlanner(model, env, compiled=False)
    obs, _ = env.reset(seed=0)
    view = planner._decode(obs, EnvPlan(energy=max_energy))
    chooser = TargetChooser(view.free, view.chargers, view.return_distance,
                            moves_per_charge(max_energy, 1.0, 10.0), planner.n_candidates)
    return planner, view, chooser, CompiledRollout(chooser, numpy_layers(model))


@pytest.mark.parametrize("size, max_energy, seed", [(15, 40.0, 3), (15, 100.0, 4), (20, 45.0, 5)])
def test_the_compiled_walk_makes_the_python_walks_decisions(cloned_model, size, max_energy, seed):
    from sb3_ecpp.planners.learned.planner import _logits_function

    model, _ = cloned_model
    planner, view, chooser, compiled = _python_and_compiled(model, generate_map(size, seed=seed), max_energy)
    here = view.position[0] * chooser.n_cols + view.position[1]
    logits = _logits_function(model)
    decisions = []

    def record(observation, mask):
        decisions.append((observation.copy(), mask.copy()))
        return int(np.argmax(np.where(mask, logits(observation), -np.inf)))

    walk, complete = planner._rollout(view, chooser, 0, record)
    trace = np.zeros((len(decisions) + 5, chooser.observation_size + chooser.n_actions), dtype=np.float32)
    cells, compiled_complete = compiled.walk(here, 0, view.covered, trace=trace)
    assert compiled.decisions == len(decisions) and complete and compiled_complete
    observations = np.stack([o for o, _ in decisions])
    masks = np.stack([m for _, m in decisions])
    np.testing.assert_array_equal(trace[: len(decisions), : chooser.observation_size], observations)
    np.testing.assert_array_equal(trace[: len(decisions), chooser.observation_size:] > 0.5, masks)
    assert [divmod(c, chooser.n_cols) for c in cells] == walk
    # a sampled walk: the same draws give the same choices
    uniforms = np.random.default_rng(seed).random(20 * chooser.n_free)
    draws = iter(uniforms)

    def sample(observation, mask, temperature=0.3):
        scaled = np.where(mask, logits(observation) / temperature, -np.inf)
        cumulative = np.cumsum(np.exp(scaled - scaled.max()))
        return min(int(np.searchsorted(cumulative, next(draws) * cumulative[-1], side="right")),
                   int(np.flatnonzero(mask)[-1]))

    sampled, _ = planner._rollout(view, chooser, 0, sample)
    cells, _ = compiled.walk(here, 0, view.covered, 0.3, uniforms)
    assert [divmod(c, chooser.n_cols) for c in cells] == sampled


def test_the_compiled_and_the_python_planner_plan_the_same_first_walk(cloned_model):
    model, _ = cloned_model
    factory = lambda: EnergyCoverageEnv(map="map2", max_energy=40.0)  # noqa: E731
    episodes = [evaluate(LearnedPlanner(model, factory(), compiled=compiled), factory, n_episodes=1).episodes[0]
                for compiled in (True, False)]
    assert episodes[0]["path_length"] == episodes[1]["path_length"] and episodes[0]["success"] == 1.0
    from sb3_ecpp.planners.learned.compiled import CompiledRollout
    from sb3_ecpp.planners.learned.choice import TargetChooser

    chooser = TargetChooser(np.ones((3, 3), bool), np.eye(3, dtype=bool), np.zeros((3, 3), int), 10, 8)
    with pytest.raises(ValueError, match="cannot compile a layer 'Sigmoid'"):
        CompiledRollout(chooser, [("linear", np.zeros((113, 9)), np.zeros(9)), ("Sigmoid", None, None)])
    with pytest.raises(ValueError, match="the network maps 5 inputs to 9 outputs; the decision has 113 and 9"):
        CompiledRollout(chooser, [("linear", np.zeros((5, 9)), np.zeros(9))])


@pytest.mark.parametrize("compiled", [True, False])
def test_the_greedy_walk_is_greedys_and_bounds_the_plan(cloned_model, compiled):
    model, _ = cloned_model
    factory = lambda: EnergyCoverageEnv(map="map3", max_energy=40.0)  # noqa: E731
    greedy = evaluate(GreedyPlanner(factory()), factory, n_episodes=1).episodes[0]["path_length"]
    own = LearnedPlanner(model, factory(), shorten=False, compiled=compiled)
    alone = evaluate(own, factory, n_episodes=1).episodes[0]["path_length"]
    with_greedy = LearnedPlanner(model, factory(), shorten=False, greedy_walk=True, compiled=compiled)
    episode = evaluate(with_greedy, factory, n_episodes=1).episodes[0]
    assert episode["success"] == 1.0 and episode["violations"] == 0 and with_greedy.last_plan_walks == 2
    assert episode["path_length"] == min(alone, greedy)
    assert with_greedy.last_plan_kept == ("greedy" if greedy < alone else "first")
    # a time limit leaves the greedy walk in: only samples are cut
    limited = LearnedPlanner(model, factory(), samples=3, greedy_walk=True, time_limit=1e-6, compiled=compiled)
    evaluate(limited, factory, n_episodes=1)
    assert limited.last_plan_walks == 2
