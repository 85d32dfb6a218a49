"""Classical coverage planners behind SB3's ``predict()``."""

from sb3_ecpp.baselines.aco import ACOPlanner
from sb3_ecpp.baselines.base import Planner, UnboundPlannerError, View
from sb3_ecpp.baselines.boustrophedon import BoustrophedonPlanner
from sb3_ecpp.baselines.greedy import GreedyPlanner
from sb3_ecpp.baselines.pso import PSOPlanner
from sb3_ecpp.baselines.random_safe import RandomSafePlanner
from sb3_ecpp.baselines.rrt import RRTPlanner

PLANNERS = {
    "rrt": RRTPlanner,
    "pso": PSOPlanner,
    "aco": ACOPlanner,
    "greedy": GreedyPlanner,
    "boustrophedon": BoustrophedonPlanner,
    "random_safe": RandomSafePlanner,
}

__all__ = ["PLANNERS", "ACOPlanner", "PSOPlanner", "RRTPlanner", "BoustrophedonPlanner", "GreedyPlanner", "Planner", "RandomSafePlanner", "UnboundPlannerError", "View"]
