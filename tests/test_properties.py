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


_ODD_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5), st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.tuples(st.integers(-5, 50), st.integers(-5, 50)),
)
_ENV_ARGUMENTS = ("max_energy", "energy_per_move", "min_energy", "charge_rate", "turn_cost", "reward_weights", "coverage_reward",
                  "safety_reward", "stranded_penalty", "frontier_shaping", "shaping_gamma", "max_steps",
                  "observation_mode", "map_size", "obstacle_density", "n_chargers", "layout", "require_return",
                  "render_mode")
_GENERATOR_ARGUMENTS = ("size", "obstacle_density", "n_chargers", "layout", "seed")


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from(_ENV_ARGUMENTS), value=_ODD_VALUES, random_map=st.booleans())
def test_any_env_argument_gives_a_working_env_or_an_error_naming_it(name, value, random_map):
    """Whatever one argument is, the env either works for a few steps or refuses it saying which argument."""
    import warnings

    from sb3_ecpp.envs.grid import MapError

    kwargs = {"map": "random" if random_map else "map1", name: value}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = EnergyCoverageEnv(**kwargs)
            obs, _ = env.reset(seed=0)
            for action in (0, 1, 2, 3):
                obs, reward, terminated, truncated, _ = env.step(action)
                assert np.isfinite(reward) and env.observation_space.contains(obs)
                if terminated or truncated:
                    break
    except (ValueError, TypeError, MapError) as error:
        message = str(error)
        named = name in message or (name == "map_size" and "size" in message) or "max_energy" in message
        assert named, f"{name}={value!r}: {message}"


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(_GENERATOR_ARGUMENTS), value=_ODD_VALUES)
def test_any_generator_argument_gives_a_map_or_an_error_naming_it(name, value):
    from sb3_ecpp.envs.grid import GridMap, MapError

    try:
        grid_map = generate_map(**{"size": 12, name: value})
    except (ValueError, TypeError, MapError) as error:
        assert name in str(error), f"{name}={value!r}: {error}"
    else:
        assert isinstance(grid_map, GridMap) and grid_map.n_free > 0


_CLI_VALUES = st.one_of(st.sampled_from(["0", "-1", "1", "3", "40", "1e308", "nan", "inf", "-inf", "abc", "", "map1",
                                         "paper_example", "random", "/etc", "2.5"]),
                        st.integers(-10**9, 10**9).map(str), st.text(max_size=6))


@settings(max_examples=60, deadline=None)
@given(flag=st.sampled_from(["--max-energy", "--min-energy", "--episodes", "--seed", "--map", "--method",
                             "--observation-mode", "--frontier-shaping", "--device"]), value=_CLI_VALUES)
def test_any_cli_value_runs_or_is_one_line_naming_it(flag, value):
    """Whatever one flag of ``evaluate`` is, the command runs or refuses it in one line, never a traceback."""
    import contextlib
    import io

    from sb3_ecpp.cli import main

    argv = ["evaluate", "--map", "paper_example", "--max-energy", "28", "--episodes", "1", flag, value]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as stop:
            code = stop.code
    text = err.getvalue().strip()
    assert "Traceback" not in text
    if code != 0:
        assert code == 2 and len(text.splitlines()) == 1, (argv, text)
