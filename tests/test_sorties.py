"""Safe sorties: any covering walk re-cut with its charger detours where they cost least."""

import numpy as np
import pytest

from sb3_ecpp.envs import EnergyCoverageEnv, builtin_map
from sb3_ecpp.planners import GreedyPlanner, TourPlanner
from sb3_ecpp.planners.sorties import INF, OrderCosts, charger_hops, first_visits, shorten_walk, split_order
from sb3_ecpp.planners.walks import moves_per_charge, simulate_walk


def planner_walk(planner, env):
    obs, _ = env.reset(seed=0)
    walk, done, start = [env.unwrapped.position], False, True
    while not done:
        action, _ = planner.predict(obs[None], episode_start=np.array([start]))
        start = False
        obs, _, terminated, truncated, _ = env.step(int(action[0]))
        done = terminated or truncated
        walk.append(env.unwrapped.position)
    return walk


def start_covered(grid_map):
    covered = np.zeros_like(grid_map.free)
    covered[grid_map.base] = True
    return covered


@pytest.mark.parametrize("map_name", ["map1", "map2", "map3"])
def test_greedys_walk_re_cut_is_safe_complete_and_never_longer(map_name):
    grid_map = builtin_map(map_name)
    env = EnergyCoverageEnv(map=grid_map, max_energy=40.0)
    L = moves_per_charge(40.0, 1.0, env.unwrapped.min_energy)
    walk = planner_walk(GreedyPlanner(env), env)
    covered = start_covered(grid_map)
    shorter = shorten_walk(walk, grid_map.free, grid_map.chargers, covered, L)
    check = simulate_walk(shorter, grid_map.free, grid_map.chargers, covered, L)
    assert check == {"length": len(shorter) - 1, "violations": 0, "complete": True, "ends_on_charger": True,
                     "adjacent": True}
    assert len(shorter) <= len(walk)
    # the walk's first visits are passed in the same order (a detour may cover some cells earlier)
    cells = iter(shorter)
    assert all(any(cell == walk[i] for cell in cells) for i in first_visits(walk, covered))
    if map_name == "map3":  # greedy recharges where its battery forces it; a detour earlier saves moves here
        assert len(shorter) < len(walk) - 5


def test_an_optimal_walk_comes_back_as_it_is():
    grid_map = builtin_map("map1")
    env = EnergyCoverageEnv(map=grid_map, max_energy=100.0)
    L = moves_per_charge(100.0, 1.0, env.unwrapped.min_energy)
    walk = planner_walk(TourPlanner(env), env)
    assert len(walk) - 1 == 201  # the lower bound: nothing can be shorter
    assert shorten_walk(walk, grid_map.free, grid_map.chargers, start_covered(grid_map), L) == walk


def test_the_program_puts_the_detour_where_it_costs_least():
    # a corridor 0 ... 6 with chargers at 0 and 3, visited 0 -> 6 and back to the charger at 3, L = 6 moves:
    # passing the charger at 3 on the way out refills, so 3 -> 6 -> 3 is one stretch of 6 moves: 9 in all
    cells = 7
    to_charger = np.array([[abs(i - 0), abs(i - 3)] for i in range(cells)])
    charger_distance = np.array([[0, 3], [3, 0]])
    costs = OrderCosts(np.ones(cells - 1, dtype=np.int64), to_charger, np.isin(np.arange(cells), [0, 3]),
                       charger_hops(charger_distance, 6), moves=6, start_moves=0)
    split = split_order(costs)
    assert split.length == 9 and all(d in (None, (1, 1)) for d in split.detours)
    # with L = 4 the stretch 3 -> 6 -> 3 (6 moves) is too long: no order-following walk exists
    costs.moves, costs.hop = 4, charger_hops(charger_distance, 4)
    assert split_order(costs) is None


def full_table_split_length(costs):
    """The sortie program written plainly, over every state k = 0 .. L: the reference for split_order."""
    L, home, hop, inf = costs.moves, costs.home, costs.hop, float("inf")
    cost = [inf] * (L + 1)
    k0 = 0 if costs.is_charger[0] else costs.start_moves
    if k0 + home[0] > L:
        return None
    cost[k0] = 0
    m = costs.to_charger.shape[1]
    for i, d in enumerate(costs.leg):
        new = [inf] * (L + 1)
        for k in range(L + 1):
            if cost[k] < inf and k + d <= L:
                new[k + d] = min(new[k + d], cost[k] + d)
            for c1 in range(m):
                for c2 in range(m):
                    a, b = costs.to_charger[i, c1], costs.to_charger[i + 1, c2]
                    if cost[k] < inf and k + a <= L and hop[c1, c2] < INF and b <= L:
                        new[b] = min(new[b], cost[k] + a + hop[c1, c2] + b)
        if costs.is_charger[i + 1]:
            new = [min(new)] + [inf] * L
        cost = [v if k + home[i + 1] <= L else inf for k, v in enumerate(new)]
    return None if min(cost) == inf else int(min(cost) + home[-1])


def test_the_program_matches_the_full_table_on_random_orders():
    rng = np.random.default_rng(0)
    feasible = 0
    for _ in range(300):
        cells, m, L = int(rng.integers(2, 25)), int(rng.integers(0, 4)), int(rng.integers(3, 20))
        to_charger = rng.integers(0, 12, (cells, m))
        is_charger = np.zeros(cells, dtype=bool)
        for j in np.flatnonzero(rng.random(cells) < 0.1 * (m > 0)):
            to_charger[j, rng.integers(m)], is_charger[j] = 0, True
        charger_distance = rng.integers(1, 15, (m, m))
        charger_distance = np.minimum(charger_distance, charger_distance.T)
        np.fill_diagonal(charger_distance, 0)
        costs = OrderCosts(rng.integers(1, 6, cells - 1), to_charger, is_charger, charger_hops(charger_distance, L),
                           L, int(rng.integers(0, L)))
        split, expected = split_order(costs), full_table_split_length(costs)
        assert (split.length if split else None) == expected
        feasible += expected is not None
    assert feasible > 50  # the orders are not all infeasible
