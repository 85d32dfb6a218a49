"""Property tests over generated maps and random action sequences."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sb3_ecpp.envs import LAYOUTS, EnergyCoverageEnv, generate_map


@st.composite
def worlds(draw):
    size = draw(st.integers(5, 12))
    layout = draw(st.sampled_from(LAYOUTS))
    grid_map = generate_map(size, layout=layout, seed=draw(st.integers(0, 10_000)))
    min_energy = draw(st.sampled_from([0.0, 5.0, 10.0]))
    # from the tightest battery that still lets every cell be covered safely up to a roomy one
    tightest = 2 * int(grid_map.return_distance.max()) + min_energy + 2
    max_energy = draw(st.floats(tightest, tightest + 60))
    env = EnergyCoverageEnv(map=grid_map, max_energy=max_energy, min_energy=min_energy)
    return env, draw(st.integers(0, 2**31 - 1))


@settings(max_examples=40, deadline=None)
@given(worlds(), st.lists(st.integers(0, 3), min_size=1, max_size=400))
def test_invariants_under_random_actions(world, actions):
    env, seed = world
    env.reset(seed=seed)
    obstacles = env.grid_map.obstacles
    chargers = env.grid_map.chargers
    covered_before = env.covered
    energy_before = env.energy
    for step, action in enumerate(actions, start=1):
        mask = env.action_masks()
        if env._safe:
            assert mask.any(), "a safe state must allow at least one move"
        _, _, terminated, truncated, info = env.step(action)
        assert not obstacles[env.position], "the robot stands on an obstacle"
        covered = env.covered
        assert (covered >= covered_before).all(), "coverage decreased"
        assert covered.sum() == info["cells_covered"]
        if env.energy > energy_before:
            assert chargers[env.position], "energy rose off a charger"
        assert step <= env.max_steps
        covered_before, energy_before = covered, env.energy
        if terminated or truncated:
            assert terminated or step == env.max_steps
            break


@settings(max_examples=40, deadline=None)
@given(worlds())
def test_masked_policy_never_strands_or_violates_and_episodes_end(world):
    env, seed = world
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for step in range(1, env.max_steps + 1):
        mask = env.action_masks()
        assert mask.any()
        _, _, terminated, truncated, info = env.step(int(rng.choice(np.flatnonzero(mask))))
        assert info["violations"] == 0
        assert not info["stranded"]
        assert info["collisions"] == 0
        if terminated or truncated:
            break
    assert terminated or truncated, "the episode did not end by max_steps"
    assert step <= env.max_steps


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), size=st.integers(5, 20), budget=st.integers(0, 30), fraction=st.floats(0.0, 1.0))
def test_the_layered_nearest_search_finds_what_a_full_search_finds(seed, size, budget, fraction):
    from sb3_ecpp.envs.grid import UNREACHABLE, bfs_distances, nearest_by_path

    grid = generate_map(size, seed=seed)
    rng = np.random.default_rng(seed)
    free = grid.free
    cells = np.argwhere(free)
    start = tuple(int(v) for v in cells[rng.integers(len(cells))])
    uncovered = free & (rng.random(free.shape) < fraction)
    home = grid.return_distance
    full = bfs_distances(free, [start])
    targets = uncovered & (full != UNREACHABLE) & (full + home <= budget)
    flat_uncovered, flat_home = uncovered.ravel().tolist(), home.ravel().tolist()
    in_range = lambda idx, d: d + flat_home[idx] <= budget  # noqa: E731
    found = nearest_by_path(free, start, lambda idx, d: flat_uncovered[idx] and in_range(idx, d), in_range)
    if not targets.any():
        assert found is None
    else:
        expected = np.unravel_index(int(np.where(targets, full, np.iinfo(np.int64).max).argmin()), free.shape)
        assert found == ((int(expected[0]), int(expected[1])), int(full[expected]))
    limited = bfs_distances(free, [start], max_distance=3)
    assert np.array_equal(limited, np.where(full <= 3, full, UNREACHABLE))
