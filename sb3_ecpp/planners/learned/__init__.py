"""
The learned planner, in one package:

- :mod:`~sb3_ecpp.planners.learned.choice`: the rules of the target-choice decision (candidates, features, paths),
  the Python walk that applies them, and the :class:`TargetChoice` env a policy learns them in;
- :mod:`~sb3_ecpp.planners.learned.planner`: :class:`LearnedPlanner`, a trained policy behind the planners'
  ``predict()``;
- :mod:`~sb3_ecpp.planners.learned.compiled`: the same walk compiled with numba (the search's fast path);
- :mod:`~sb3_ecpp.planners.learned.training`: cloning the tour planner and fine-tuning with DiscreteSAC (imports
  torch, so it is not imported here).
"""

from sb3_ecpp.planners.learned.choice import ChoiceWalk, TargetChoice, TargetChooser, walk_choices
from sb3_ecpp.planners.learned.planner import LearnedPlanner

__all__ = ["ChoiceWalk", "LearnedPlanner", "TargetChoice", "TargetChooser", "walk_choices"]
