"""The field planner: straight lanes, U-turns, sorties cut where the battery needs them."""

import numpy as np
import pytest

from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.planners import PLANNERS, BoustrophedonPlanner, FieldPlanner, GreedyPlanner
from sb3_ecpp.planners.field import lane_pieces, lane_segments, lane_walk, routed_lane_order, walk_turns
from sb3_ecpp.planners.sortie_routing import split_into_closed_routes
from sb3_ecpp.planners.sorties import Recut, charger_fields_of
from sb3_ecpp.planners.walks import simulate_walk


def test_lanes_are_the_runs_of_free_cells_of_each_row():
    free = np.array([[1, 1, 0, 1],
                     [0, 0, 0, 0],
                     [1, 1, 1, 1]], dtype=bool)
    assert lane_segments(free) == [(0, 0, 1), (0, 3, 3), (2, 0, 3)]
    assert lane_segments(free.T) == [(0, 0, 0), (0, 2, 2), (1, 0, 0), (1, 2, 2), (2, 2, 2), (3, 0, 0), (3, 2, 2)]


def test_the_lane_walk_drives_each_lane_end_to_end_with_u_turns():
    free = np.ones((3, 5), dtype=bool)
    walk = lane_walk(free, free, (0, 0))
    assert walk == [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (1, 4), (1, 3), (1, 2), (1, 1), (1, 0),
                    (2, 0), (2, 1), (2, 2), (2, 3), (2, 4)]
    columns = lane_walk(free, free, (0, 0), transpose=True)
    assert columns[:4] == [(0, 0), (1, 0), (2, 0), (2, 1)] and len(columns) == 15


@pytest.mark.parametrize("text, moves, turns", [
    ("B....\n", 8, 2),  # out along the corridor and back: the one reversal counts two turns
    ("B....\n.....\n", 10, 3),  # out along the first lane, a U onto the second (2 turns), up to the base (1)
])
def test_a_corridor_and_two_lanes_take_the_fewest_turns(text, moves, turns):
    env = EnergyCoverageEnv(map=text, max_energy=100.0)
    episode = evaluate(FieldPlanner(env), lambda: EnergyCoverageEnv(map=text, max_energy=100.0),
                       n_episodes=1).episodes[0]
    assert episode["coverage_pct"] == 100.0 and episode["violations"] == 0 and episode["success"] == 1.0
    assert episode["path_length"] == moves and episode["turns"] == turns


@pytest.mark.parametrize("map_name", ["map1", "map2", "map3"])
@pytest.mark.parametrize("max_energy", [40.0, 100.0])
def test_it_covers_safely_with_fewer_turns_and_a_shorter_path_than_boustrophedon(map_name, max_energy):
    def factory():
        return EnergyCoverageEnv(map=map_name, max_energy=max_energy)

    field, sweep = (evaluate(p(factory()), factory, n_episodes=1).episodes[0]
                    for p in (FieldPlanner, BoustrophedonPlanner))
    assert field["coverage_pct"] == 100.0 and field["success"] == 1.0
    assert field["violations"] == 0 and field["stranded"] == 0
    assert field["turns"] <= sweep["turns"] and field["path_length"] <= sweep["path_length"]
    greedy = evaluate(GreedyPlanner(factory()), factory, n_episodes=1).episodes[0]
    assert field["turns"] < greedy["turns"]


def test_it_is_a_named_planner_and_refuses_a_bad_direction():
    assert PLANNERS["field"] is FieldPlanner
    with pytest.raises(ValueError, match="direction must be 'auto', 'rows' or 'columns', got 'diagonal'"):
        FieldPlanner(EnergyCoverageEnv(map="map1"), direction="diagonal")


def test_the_walk_is_planned_once_and_followed_through_every_recharge(monkeypatch):
    env = EnergyCoverageEnv(map="map1", max_energy=40.0)
    planner = FieldPlanner(env)
    calls = []
    plan_walk = planner.plan_walk
    monkeypatch.setattr(planner, "plan_walk", lambda view: calls.append(1) or plan_walk(view))
    episode = evaluate(planner, lambda: EnergyCoverageEnv(map="map1", max_energy=40.0), n_episodes=1).episodes[0]
    assert episode["recharges"] >= 3 and episode["coverage_pct"] == 100.0
    assert len(calls) == 1


def test_lane_pieces_cut_each_segment_into_near_equal_pieces():
    pieces = lane_pieces(np.array([(0, 0, 9), (2, 3, 4)]), 4)
    assert pieces.tolist() == [[0, 0, 2], [0, 3, 5], [0, 6, 9], [2, 3, 4]]


@pytest.mark.parametrize("walk, turns", [
    ([(0, 0), (0, 1), (0, 2)], 0),
    ([(0, 0), (0, 1), (0, 0)], 2),  # a reversal
    ([(0, 0), (0, 1), (1, 1), (1, 0)], 2),  # a U-turn
    ([(0, 0), (0, 1), (1, 1), (2, 1)], 1),
])
def test_walk_turns_counts_as_the_env_does(walk, turns):
    assert walk_turns(walk) == turns


def _binding_field():
    free = np.ones((20, 30), dtype=bool)
    free[9:11, 10:13] = False
    chargers = np.zeros_like(free)
    chargers[0, 0] = chargers[19, 29] = chargers[0, 29] = True
    covered = np.zeros_like(free)
    covered[0, 0] = True
    return free, chargers, covered


def test_routed_lanes_are_driven_straight_and_cut_into_safe_sorties_shorter_than_the_plain_lanes():
    free, chargers, covered = _binding_field()
    moves = 60  # the far corner is 25 moves from the nearest charger: the battery binds
    fields = charger_fields_of(free, chargers)
    # an iteration budget, not seconds, so that a busy machine finds the same routes
    order = routed_lane_order(free, free, chargers, (0, 0), moves, time_limit=120.0, max_iterations=3000)
    assert order[0] == (0, 0) and sorted(set(order)) == sorted(map(tuple, np.argwhere(free)))
    rows_changes = sum(a[0] != b[0] for a, b in zip(order[1:], order[2:]))
    assert rows_changes < len(order) / 5  # pieces of a lane, not single cells
    routed = Recut(order, free, chargers, covered, moves, 0, fields, battery_free=True, adjacent=False).walk()
    check = simulate_walk(routed, free, chargers, covered, moves)
    assert check["violations"] == 0 and check["complete"] and check["adjacent"] and check["ends_on_charger"]
    lanes = Recut(lane_walk(free, free, (0, 0)), free, chargers, covered, moves, 0, fields, battery_free=True)
    assert len(routed) - 1 < 0.97 * lanes.length


def test_the_planner_keeps_the_routed_walk_only_where_moves_and_priced_turns_cost_less():
    free, chargers, _ = _binding_field()
    text = "\n".join("".join("B" if (r, c) == (0, 0) else "C" if chargers[r, c] else "." if free[r, c] else "#"
                             for c in range(free.shape[1])) for r in range(free.shape[0]))

    def factory():
        return EnergyCoverageEnv(map=text, max_energy=70.0)

    episodes = {seconds: evaluate(FieldPlanner(factory(), routing_time=seconds), factory, n_episodes=1).episodes[0]
                for seconds in (0.0, 3.0)}
    for episode in episodes.values():
        assert episode["coverage_pct"] == 100.0 and episode["violations"] == 0 and episode["success"] == 1.0
    cost = {s: e["path_length"] + e["turns"] for s, e in episodes.items()}
    assert cost[3.0] <= cost[0.0]  # never worse; how much better depends on the machine's speed


def test_it_refuses_a_bad_routing_time_or_turn_weight():
    env = EnergyCoverageEnv(map="map1")
    with pytest.raises(ValueError, match="routing_time must be >= 0 seconds, got -1"):
        FieldPlanner(env, routing_time=-1)
    with pytest.raises(ValueError, match="turn_weight must be a whole number of moves >= 0, got 0.5"):
        FieldPlanner(env, turn_weight=0.5)


def test_split_into_closed_routes_takes_the_fewest_moves_and_leaves_out_what_no_route_reaches():
    x = np.array([0, 1, 2, 3, 4])  # a charger at 0, four clients along a line
    distance = np.abs(x[:, None] - x[None, :])
    assert split_into_closed_routes([0, 1, 2, 3], distance, 1, 8) == [(0, 0, [0, 1, 2, 3])]
    assert split_into_closed_routes([0, 1, 2, 3], distance, 1, 6) == [(0, 0, [0, 1, 2])]
    assert split_into_closed_routes([0, 1, 2, 3], distance, 1, 4) == [(0, 0, [0, 1])]  # not [0] and [1]: 6 moves


def test_split_into_closed_routes_equals_the_best_of_every_cut_of_the_sequence():
    from itertools import product

    from sb3_ecpp.planners.sortie_routing import routes_length

    rng = np.random.default_rng(3)
    for _ in range(40):
        n_chargers, n = int(rng.integers(1, 4)), int(rng.integers(1, 8))
        points = rng.integers(0, 8, size=(n_chargers + n, 2))
        distance = np.abs(points[:, None, :] - points[None, :, :]).sum(-1)
        moves = int(2 * distance[:n_chargers, n_chargers:].min(axis=0).max()) + int(rng.integers(0, 12))
        sequence = [int(c) for c in rng.permutation(n)]
        best = None
        for cuts in product([False, True], repeat=n - 1):  # every way to cut the sequence into stretches
            stretches, current = [], [sequence[0]]
            for client, cut in zip(sequence[1:], cuts):
                if cut:
                    stretches.append(current)
                    current = []
                current.append(client)
            stretches.append(current)
            lengths = [min(routes_length([(k, k, s)], distance, n_chargers) for k in range(n_chargers))
                       for s in stretches]
            if max(lengths) <= moves:
                best = sum(lengths) if best is None else min(best, sum(lengths))
        routes = split_into_closed_routes(sequence, distance, n_chargers, moves)
        assert [c for _, _, visits in routes for c in visits] == sequence  # every client, in the sequence's order
        assert all(routes_length([r], distance, n_chargers) <= moves for r in routes)
        assert routes_length(routes, distance, n_chargers) == best


def test_routing_started_from_the_lane_walk_is_safe_and_covering():
    free, chargers, covered = _binding_field()
    walk = lane_walk(free, free, (0, 0))
    order = routed_lane_order(free, free, chargers, (0, 0), 60, time_limit=120.0, walk=walk, max_iterations=500)
    routed = Recut(order, free, chargers, covered, 60, 0, charger_fields_of(free, chargers), battery_free=True,
                   adjacent=False).walk()
    check = simulate_walk(routed, free, chargers, covered, 60)
    assert check["violations"] == 0 and check["complete"] and check["adjacent"]
