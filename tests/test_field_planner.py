"""The field planner: straight lanes, U-turns, sorties cut where the battery needs them."""

import numpy as np
import pytest

from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.planners import PLANNERS, BoustrophedonPlanner, FieldPlanner, GreedyPlanner
from sb3_ecpp.planners.field import lane_segments, lane_walk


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
