"""The compiled walk of the learned planner against the reference Python walk, on generated fields."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_ecpp.envs import generate_map
from sb3_ecpp.planners.learned import TargetChoice, TargetChooser, walk_choices
from sb3_ecpp.planners.learned.choice import STATE_FEATURES
from sb3_ecpp.planners.learned.compiled import CompiledRollout

K = 8
ON_CHARGER = K * 13 + STATE_FEATURES.index("on_charger")
CANDIDATES = K * 13 + STATE_FEATURES.index("candidates")


def random_actor(chooser, seed):
    """A random MLP actor as (kind, weight (in, out), bias) layers, and its numpy forward."""
    rng = np.random.default_rng(seed)
    w1 = rng.normal(0, 0.5, (chooser.observation_size, 32)).astype(np.float32)
    b1 = rng.normal(0, 0.1, 32).astype(np.float32)
    w2 = rng.normal(0, 0.5, (32, chooser.n_actions)).astype(np.float32)
    b2 = rng.normal(0, 0.1, chooser.n_actions).astype(np.float32)
    layers = [("linear", w1, b1), ("Tanh", None, None), ("linear", w2, b2)]
    return layers, lambda x: np.tanh(x @ w1 + b1) @ w2 + b2


def tight_chooser(size, n_chargers, seed, slack):
    """A generated field whose battery allows just its farthest cell and back, plus ``slack`` moves."""
    grid_map = generate_map(size, n_chargers=n_chargers, seed=seed)
    moves = int(2 * grid_map.return_distance.max()) + slack
    chooser = TargetChooser(grid_map.free, grid_map.chargers, grid_map.return_distance, moves, K)
    return grid_map, chooser


def compare_walks(grid_map, chooser, seed):
    """Both walks (greedy: the first allowed choice; the random actor's argmax; a sampled one) must be the same
    decisions, observations and masks bit for bit; returns how many decisions were charger hops."""
    layers, forward = random_actor(chooser, seed)
    compiled = CompiledRollout(chooser, layers)
    base = grid_map.base[0] * chooser.n_cols + grid_map.base[1]
    covered = np.zeros(grid_map.shape, dtype=bool)
    uniforms = np.random.default_rng(seed).random(20 * chooser.n_free)
    hops = 0
    for mode in ("greedy", "argmax", "sampled"):
        seen, draws = [], iter(uniforms)

        def choose(observation, mask):
            seen.append((observation.copy(), mask.copy()))
            if mode == "greedy":
                return int(np.flatnonzero(mask)[0])
            logits = np.where(mask, forward(observation), -np.inf)
            if mode == "argmax":
                return int(np.argmax(logits))
            cumulative = np.cumsum(np.exp(logits / 0.3 - (logits / 0.3).max()))
            return min(int(np.searchsorted(cumulative, next(draws) * cumulative[-1], side="right")),
                       int(np.flatnonzero(mask)[-1]))

        walk, complete, decisions = walk_choices(chooser, base, 0, covered, choose)
        trace = np.zeros((decisions + 5, chooser.observation_size + chooser.n_actions), dtype=np.float32)
        cells, compiled_complete = compiled.walk(base, 0, covered, 0.3 if mode == "sampled" else 0.0,
                                                 uniforms if mode == "sampled" else None, trace=trace,
                                                 first_allowed=mode == "greedy")
        assert cells == walk.cells and compiled_complete == complete
        observations = np.stack([o for o, _ in seen])
        masks = np.stack([m for _, m in seen])
        np.testing.assert_array_equal(trace[:decisions, : chooser.observation_size], observations)
        np.testing.assert_array_equal(trace[:decisions, chooser.observation_size:] > 0.5, masks)
        assert not trace[decisions:].any()
        hops += int(((observations[:, ON_CHARGER] == 1) & (observations[:, CANDIDATES] == 0) & masks[:, -1]).sum())
    return hops


@settings(max_examples=25, deadline=None)
@given(size=st.integers(8, 25), n_chargers=st.integers(1, 3), seed=st.integers(0, 10**6), slack=st.integers(0, 8))
def test_the_compiled_walk_is_the_reference_walk_on_generated_fields(size, n_chargers, seed, slack):
    grid_map, chooser = tight_chooser(size, n_chargers, seed, slack)
    compare_walks(grid_map, chooser, seed)


def test_the_charger_hop_is_compared_too():
    """20x20 fields with 3 chargers and a tight battery: some walks hop from charger to charger, and those
    decisions are compared like every other."""
    hops = [compare_walks(*tight_chooser(20, 3, 40_000 + i, 2), seed=i) for i in range(12)]
    assert sum(h > 0 for h in hops) >= 2, hops


def test_the_env_walks_the_reference_walk():
    """TargetChoice steps the coverage env along the same walk as walk_choices."""
    from sb3_ecpp.envs import EnergyCoverageEnv

    grid_map, _ = tight_chooser(14, 2, 7, 4)
    moves = int(2 * grid_map.return_distance.max()) + 4
    env = TargetChoice(EnergyCoverageEnv(map=grid_map, max_energy=10.0 + moves, min_energy=10.0), n_candidates=K)
    obs, _ = env.reset(seed=0)
    chooser = env.walk.chooser
    actions, done = [], False
    rng = np.random.default_rng(3)
    while not done:
        action = int(rng.choice(np.flatnonzero(env.action_masks())))
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    replay = iter(actions)
    walk, complete, decisions = walk_choices(chooser, env.walk.cells[0], 0, None, lambda o, m: next(replay))
    assert terminated and complete and decisions == len(actions)
    assert walk.cells == env.walk.cells
    assert env.unwrapped.position == divmod(walk.cells[-1], chooser.n_cols)
