"""The tour planner: optimal on small maps (against a brute-force search), safe, and clear about infeasible maps."""

from collections import deque
from functools import partial

import numpy as np
import pytest

from sb3_ecpp.envs import EnergyCoverageEnv, generate_map, parse_map
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.planners import PLANNERS, TourPlanner
from sb3_ecpp.planners.tour import lower_bound, plan_tour
from sb3_ecpp.planners.walks import InfeasibleMapError, moves_per_charge, simulate_walk

SMALL_MAPS = {
    "two chargers, tight battery": ("B...\n.#..\n..#.\n...C", 18.0),
    "one charger, a dead end": ("B..#\n.#..\n....\n#..#", 20.0),
    "the paper's example": (None, 28.0),
}


def shortest_covering_walk(grid_map, moves: int) -> int:
    """Breadth-first search over (cell, covered set, moves since the last charge): the exact optimum."""
    free = grid_map.free
    cells = [tuple(c) for c in np.argwhere(free)]
    index = {c: i for i, c in enumerate(cells)}
    home = grid_map.return_distance
    full = (1 << len(cells)) - 1
    start = (index[grid_map.base], 1 << index[grid_map.base], 0)
    seen = {start}
    queue = deque([(start, 0)])
    while queue:
        (i, mask, k), length = queue.popleft()
        if mask == full and grid_map.chargers[cells[i]]:
            return length
        r, c = cells[i]
        for nxt in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if nxt not in index:
                continue
            k_next = 0 if grid_map.chargers[nxt] else k + 1
            if k_next + home[nxt] > moves:  # an unsafe state
                continue
            state = (index[nxt], mask | (1 << index[nxt]), k_next)
            if state not in seen:
                seen.add(state)
                queue.append((state, length + 1))
    raise AssertionError("no safe covering walk")


@pytest.mark.parametrize("name", sorted(SMALL_MAPS))
def test_quality_walk_is_the_brute_force_optimum_and_the_bound_holds(name):
    text, max_energy = SMALL_MAPS[name]
    grid_map = parse_map(text) if text else EnergyCoverageEnv(map="paper_example").grid_map
    moves = moves_per_charge(max_energy, 1.0, 10.0)
    covered = np.zeros_like(grid_map.free)
    covered[grid_map.base] = True
    optimum = shortest_covering_walk(grid_map, moves)
    plan = plan_tour(grid_map.free, grid_map.chargers, grid_map.base, covered, moves, setting="quality",
                     time_limit=1.0)
    assert plan.length == optimum
    assert lower_bound(grid_map) <= lower_bound(grid_map, moves) <= optimum
    check = simulate_walk(plan.walk, grid_map.free, grid_map.chargers, covered, moves)
    assert check == {"length": optimum, "violations": 0, "complete": True, "ends_on_charger": True, "adjacent": True}


def test_dead_ends_raise_the_lower_bound():
    # dead ends off a corridor, each left through the way in: (1, 1) and (1, 3) one move each, and the pendant
    # path (1, 5), (0, 5), (0, 4) three moves; the base's own dead end does not count
    grid_map = parse_map("B.....\n#.#.#.\n######")
    assert grid_map.n_free - 1 == 8
    assert lower_bound(grid_map) == 8 + 1 + 1 + 3
    assert shortest_covering_walk(grid_map, 90) == 16  # and back to the base, the only charger


def test_the_battery_bound_is_exact_on_a_corridor_and_holds_where_the_battery_binds():
    # a corridor with its charger at one end: the tip is reached and left through the same cells, which only
    # the battery's bound sees (parity and cells - 1 allow a walk that never comes back)
    corridor = parse_map("B.......\n")
    assert lower_bound(corridor) == 8 and lower_bound(corridor, 14) == 14 == shortest_covering_walk(corridor, 14)
    grid_map = EnergyCoverageEnv(map="map1").grid_map
    moves = moves_per_charge(40.0, 1.0, 10.0)
    covered = np.zeros_like(grid_map.free)
    covered[grid_map.base] = True
    tour = plan_tour(grid_map.free, grid_map.chargers, grid_map.base, covered, moves)
    assert lower_bound(grid_map) < lower_bound(grid_map, moves) <= tour.length


def test_an_infeasible_map_gets_a_clear_error_naming_the_cell():
    with pytest.warns(UserWarning, match="cannot be covered without a safety violation"):
        env = EnergyCoverageEnv(map="B.........\n", max_energy=24.0)  # the far end: 2 * 9 + 10 > 24
    with pytest.raises(InfeasibleMapError, match=r"cannot be covered safely with 14 moves per charge.*\(0, 9\)"):
        evaluate(TourPlanner(env), lambda: env, n_episodes=1)


@pytest.mark.parametrize("max_energy", [100.0, 40.0])
def test_tour_planner_covers_generated_maps_safely_and_no_longer_than_greedy(max_energy):
    for seed in range(5):
        grid_map = generate_map(15, seed=seed)
        factory = lambda: EnergyCoverageEnv(map=grid_map, max_energy=max_energy)  # noqa: E731
        tour = evaluate(TourPlanner(factory()), factory, n_episodes=1).episodes[0]
        greedy = evaluate(PLANNERS["greedy"](factory()), factory, n_episodes=1).episodes[0]
        assert tour["success"] == 1.0 and tour["violations"] == 0 and tour["stranded"] == 0
        moves = moves_per_charge(max_energy, 1.0, 10.0)
        assert lower_bound(grid_map, moves) <= tour["path_length"] <= greedy["path_length"]


def test_tour_planner_replans_from_a_state_it_did_not_start_from():
    env = EnergyCoverageEnv(map="map1", max_energy=40.0)
    env.reset(seed=0)
    for action in (1, 1, 3):  # a few moves by hand, then the planner takes over
        env.step(action)
    planner = TourPlanner(env)
    start = True
    while True:
        action, _ = planner.predict(env.planner_observation(), episode_start=np.array([start]))
        start = False
        _, _, terminated, truncated, info = env.step(int(action))
        if terminated or truncated:
            break
    assert info["success"] and info["violations"] == 0


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="setting must be one of"):
        TourPlanner(setting="best")
    with pytest.raises(ValueError, match="time_limit must be > 0"):
        TourPlanner(setting="quality", time_limit=0)


def test_routed_sorties_are_safe_covering_and_never_longer_than_the_tour():
    """With routing (PyVRP's sorties, chained and re-cut), the walk is simulated safe and covering, and never longer
    than the walk without it; on a tiny field it is the brute-force optimum."""
    pytest.importorskip("pyvrp")
    from sb3_ecpp.envs import generate_map

    for seed in (3, 8):
        grid_map = generate_map(14, n_chargers=2, seed=seed)
        moves = int(2 * grid_map.return_distance.max()) + 6
        covered = np.zeros(grid_map.shape, bool)
        covered[grid_map.base] = True
        plain = plan_tour(grid_map.free, grid_map.chargers, grid_map.base, covered, moves)
        routed = plan_tour(grid_map.free, grid_map.chargers, grid_map.base, covered, moves, routing_time=2.0)
        check = simulate_walk(routed.walk, grid_map.free, grid_map.chargers, covered, moves)
        assert check["violations"] == 0 and check["complete"] and check["ends_on_charger"] and check["adjacent"]
        assert routed.length <= plain.length
    # a 2 x 4 field, the base in a corner, 8 moves a charge: breadth-first over every walk
    free = np.ones((2, 4), bool)
    chargers = np.zeros_like(free)
    chargers[0, 0] = True
    covered = np.zeros_like(free)
    covered[0, 0] = True
    routed = plan_tour(free, chargers, (0, 0), covered, 8, routing_time=1.0)
    assert routed.length == _shortest_safe_cover(free, chargers, (0, 0), 8)


def _shortest_safe_cover(free, chargers, start, moves, longest=14):
    """The fewest moves of a safe covering walk from ``start`` that ends on a charger (breadth-first over states)."""
    from sb3_ecpp.envs.grid import bfs_distances

    home = bfs_distances(free, [tuple(c) for c in np.argwhere(chargers)])
    cells = [tuple(c) for c in np.argwhere(free)]
    index = {c: i for i, c in enumerate(cells)}
    full = (1 << len(cells)) - 1
    start_state = (start, 0, 1 << index[start])
    frontier, seen = [start_state], {start_state}
    for length in range(1, longest + 1):
        nxt_frontier = []
        for (r, c), used, mask in frontier:
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                cell = (r + dr, c + dc)
                if not (0 <= cell[0] < free.shape[0] and 0 <= cell[1] < free.shape[1]) or not free[cell]:
                    continue
                k = 0 if chargers[cell] else used + 1
                if k + home[cell] > moves:
                    continue
                state = (cell, k, mask | (1 << index[cell]))
                if state[2] == full and chargers[cell]:
                    return length
                if state not in seen:
                    seen.add(state)
                    nxt_frontier.append(state)
        frontier = nxt_frontier
    raise AssertionError("no walk found")


def test_a_field_too_large_for_the_memory_is_refused_before_any_is_asked_for():
    from sb3_ecpp.planners.tour import FieldTooLargeError, check_memory, problem_memory

    assert problem_memory(9_811, 110 * 110) > 1e9  # the 1 ha field at 1 m: over a gigabyte of distances
    with pytest.raises(FieldTooLargeError, match=r"for 9810 cells to cover on a 110 x 110 grid .*\(--planner greedy"):
        check_memory(9_811, (110, 110), available=2 * 2**30)
    check_memory(226, (15, 15), available=2 * 2**30)  # a 15 x 15 map fits easily


def test_lkh_with_a_time_limit_finds_the_tour_of_lkh_without():
    import elkai

    from sb3_ecpp.planners.tour import _lkh_tour

    rng = np.random.default_rng(3)
    points = rng.integers(0, 50, size=(12, 2))
    matrix = np.abs(points[:, None, :] - points[None, :, :]).sum(axis=2)

    def length(tour):
        return sum(int(matrix[a, b]) for a, b in zip(tour, tour[1:] + tour[:1]))

    bounded, unbounded = _lkh_tour(elkai, matrix, 1, 2.0), _lkh_tour(elkai, matrix, 1, None)
    assert sorted(bounded) == list(range(12)) and sorted(unbounded) == list(range(12))
    assert length(bounded) == length(unbounded)  # 12 cities: both optimal


def test_savings_routes_serve_every_client_once_within_the_charge_at_its_nearest_charger():
    from sb3_ecpp.planners.sortie_routing import routes_length, savings_routes
    from sb3_ecpp.planners.tour import build_problem

    grid_map = generate_map(14, n_chargers=2, seed=3)
    moves = int(2 * grid_map.return_distance.max()) + 6
    covered = np.zeros(grid_map.shape, bool)
    covered[grid_map.base] = True
    problem = build_problem(grid_map.free, grid_map.chargers, grid_map.base, covered, moves, 0)
    chargers = [int(c) for c in problem.charger_nodes]
    nodes = chargers + list(range(1, problem.n_targets + 1))
    distance = problem.distance[np.ix_(nodes, nodes)]
    n = len(chargers)
    routes = savings_routes(distance, n, moves)
    served = sorted(c for _, _, visits in routes for c in visits)
    assert served == list(range(problem.n_targets))
    for start, end, visits in routes:
        assert start == end and routes_length([(start, end, visits)], distance, n) <= moves
        assert all(distance[start, n + c] == distance[:n, n + c].min() for c in visits)
    # joining pays: far fewer routes than clients, and shorter than a route per client
    assert len(routes) < problem.n_targets / 5
    assert routes_length(routes, distance, n) < sum(2 * distance[:n, n + c].min() for c in served)
    # a corridor from a charger at one end: every cell out and back in one route when the charge allows it
    line = np.abs(np.subtract.outer(np.arange(6), np.arange(6)))
    assert savings_routes(line, 1, 10) == [(0, 0, [0, 1, 2, 3, 4])] or savings_routes(line, 1, 10) == [
        (0, 0, [4, 3, 2, 1, 0])]
    # the charger in the middle of a corridor: nothing is saved by joining its two sides
    position = np.array([3, 0, 1, 2, 4, 5, 6])
    middle = np.abs(np.subtract.outer(position, position))
    assert sorted(sorted(v) for _, _, v in savings_routes(middle, 1, 12)) == [[0, 1, 2], [3, 4, 5]]


def test_the_quality_setting_routes_its_sorties_by_default_and_the_fast_one_does_not(monkeypatch):
    """Where the battery binds hard, the quality setting routes its sorties by default and keeps a walk no longer
    than the routed one; the fast setting routes only when asked to. (How much shorter the routed walks are is a
    time-bounded search's result, measured by ``benchmarks/tour_planner.py``, not here.)"""
    pytest.importorskip("pyvrp")
    from sb3_ecpp.planners import sortie_routing
    from sb3_ecpp.planners.tour import split_into_sorties

    assert TourPlanner(setting="quality").routing_time is None
    grid_map = generate_map(18, n_chargers=2, seed=3)
    moves = int(2 * grid_map.return_distance.max()) + 6
    covered = np.zeros(grid_map.shape, bool)
    covered[grid_map.base] = True
    plan = partial(plan_tour, grid_map.free, grid_map.chargers, grid_map.base, covered, moves)
    searches = []
    real_solve = sortie_routing.solve_sorties

    def solve(problem, time_limit, *args, **kwargs):
        routes = real_solve(problem, time_limit, *args, **kwargs)
        routed = None if routes is None else split_into_sorties(problem, sortie_routing.chain_routes(problem, routes))
        searches.append((time_limit, None if routed is None else routed.length))
        return routes

    monkeypatch.setattr(sortie_routing, "solve_sorties", solve)
    # the routing gets what is left of the time limit after the covering walk (about 2 s here on a machine busy
    # with two other processes) less a second for the layout, so the limit leaves room for both
    walk = plan(setting="quality", time_limit=6.0)
    assert len(searches) == 1 and searches[0][0] > 0  # routed by default, with a share of the time limit
    check = simulate_walk(walk.walk, grid_map.free, grid_map.chargers, covered, moves)
    assert check["violations"] == 0 and check["complete"] and check["ends_on_charger"]
    if searches[0][1] is not None:  # the search found routes: the walk kept is no longer than theirs
        assert walk.length <= searches[0][1]
    plan(setting="quality", time_limit=1.0, routing_time=0)
    plan()
    assert len(searches) == 1  # neither routing_time=0 nor the fast setting's default routes
    plan(routing_time=1.0)
    assert len(searches) == 2 and searches[1][0] > 0


def test_solve_sorties_serves_every_cell_from_each_start_and_refuses_an_unknown_one():
    pytest.importorskip("pyvrp")
    from sb3_ecpp.planners.sortie_routing import solve_sorties
    from sb3_ecpp.planners.tour import build_problem, covering_order

    grid_map = generate_map(10, n_chargers=2, seed=4)
    moves = int(2 * grid_map.return_distance.max()) + 4
    covered = np.zeros(grid_map.shape, bool)
    covered[grid_map.base] = True
    problem = build_problem(grid_map.free, grid_map.chargers, grid_map.base, covered, moves, 0)
    order = covering_order(problem, seconds=0.5)
    for start in ("auto", "order", "savings"):
        routes = solve_sorties(problem, 0.5, start_from=order, start=start)
        assert sorted(node for _, _, visits in routes for node in visits) == list(range(1, problem.n_targets + 1))
    with pytest.raises(ValueError, match="start must be one of"):
        solve_sorties(problem, 0.5, start_from=order, start="random")
