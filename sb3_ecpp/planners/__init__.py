"""Classical coverage planners behind SB3's ``predict()``, and the near-optimal tour planner that is their yardstick."""

from functools import partial
from typing import Callable, Dict

from sb3_ecpp.planners.aco import ACOPlanner
from sb3_ecpp.planners.base import Planner, UnboundPlannerError, View
from sb3_ecpp.planners.boustrophedon import BoustrophedonPlanner
from sb3_ecpp.planners.field import FieldPlanner
from sb3_ecpp.planners.greedy import GreedyPlanner
from sb3_ecpp.planners.learned import LearnedPlanner
from sb3_ecpp.planners.pso import PSOPlanner
from sb3_ecpp.planners.random_safe import RandomSafePlanner
from sb3_ecpp.planners.rrt import RRTPlanner
from sb3_ecpp.planners.tour import TourPlanner, lower_bound
from sb3_ecpp.planners.walks import InfeasibleMapError

PLANNERS: Dict[str, Callable[..., Planner]] = {
    "rrt": RRTPlanner,
    "pso": PSOPlanner,
    "aco": ACOPlanner,
    "greedy": GreedyPlanner,
    "boustrophedon": BoustrophedonPlanner,
    "random_safe": RandomSafePlanner,
    "tour": TourPlanner,
    "tour_quality": partial(TourPlanner, setting="quality", time_limit=20.0),
    "field": FieldPlanner,
}

__all__ = [
    "PLANNERS", "ACOPlanner", "PSOPlanner", "RRTPlanner", "BoustrophedonPlanner", "FieldPlanner", "GreedyPlanner",
    "InfeasibleMapError",
    "LearnedPlanner", "Planner", "RandomSafePlanner", "TourPlanner", "UnboundPlannerError", "View", "lower_bound",
]
