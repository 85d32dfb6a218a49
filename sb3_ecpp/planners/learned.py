"""A trained target-choice policy behind the planners' ``predict()``: it picks the next cell, the path takes it there."""

from __future__ import annotations

from typing import Any, List, Optional

import numpy as np

from sb3_ecpp.envs.targets import TargetChooser, action_between
from sb3_ecpp.planners.base import EnvPlan, Planner, View
from sb3_ecpp.planners.tour import moves_per_charge
from sb3_ecpp.pretrained import SHIPPED


class LearnedPlanner(Planner):
    """
    Act with a policy trained on :class:`~sb3_ecpp.envs.targets.TargetChoice` (see
    :mod:`sb3_ecpp.learned_planner`), from the same observations as every planner.

    At each decision it builds the target-choice observation from its view of the field, asks the model for a
    choice among the energy-safe candidates (masked), and walks the shortest path there, one move per
    ``predict``; once everything is covered it goes to the nearest charger. Every choice keeps the reserve, so the
    planner never breaks it, whatever the model does.

    :param model: the trained model (anything with SB3's ``predict(obs, action_masks=...)``), the path of a
        DiscreteSAC ``.zip``, or the name of a shipped policy (``"learned-planner-v1"``, :mod:`sb3_ecpp.pretrained`)
    :param env: the env it acts on (see :class:`~sb3_ecpp.planners.base.Planner`)
    :param n_candidates: ``K`` the model was trained with (default: read from its action space)
    :param deterministic: take the most probable choice (False: sample it)
    :param kwargs: the energy parameters, ``seed`` and ``observation_mode`` of the base class
    """

    def __init__(self, model: Any, env: Any = None, n_candidates: Optional[int] = None, deterministic: bool = True,
                 **kwargs: Any) -> None:
        super().__init__(env, **kwargs)
        if isinstance(model, str) and model in SHIPPED:
            from sb3_ecpp.pretrained import load

            model = load(model)
        elif isinstance(model, str) or hasattr(model, "__fspath__"):
            from sb3_ecpp.discrete_sac import DiscreteSAC

            model = DiscreteSAC.load(model, device="cpu")
        if not hasattr(model, "predict"):
            raise TypeError(f"model must have SB3's predict(), got {type(model).__name__}")
        n_actions = int(getattr(getattr(model, "action_space", None), "n", 0))
        self.n_candidates = int(n_candidates if n_candidates is not None else n_actions - 1)
        if self.n_candidates < 1 or (n_actions and n_actions != self.n_candidates + 1):
            raise ValueError(f"the model has {n_actions} actions: it was not trained on a TargetChoice env with "
                             f"{self.n_candidates} candidates")
        self.model = model
        self.deterministic = deterministic
        self.decisions = 0

    def __repr__(self) -> str:
        return f"LearnedPlanner(n_candidates={self.n_candidates}, deterministic={self.deterministic})"

    def start_plan(self, plan: EnvPlan, view: View) -> None:
        L = moves_per_charge(self.max_energy, self.energy_per_move, self.min_energy)
        plan.data["chooser"] = TargetChooser(view.free, view.chargers, view.return_distance, L, self.n_candidates)
        plan.data["path"] = []
        plan.data["heading"] = (0, 0)
        plan.data["from"] = None

    def on_recharged(self, plan: EnvPlan, view: View) -> None:
        plan.data["path"] = []

    def next_action(self, plan: EnvPlan, view: View) -> int:
        chooser: TargetChooser = plan.data["chooser"]
        n_cols = chooser.n_cols
        here = view.position[0] * n_cols + view.position[1]
        path: List[int] = plan.data["path"]
        if path and path[0] not in chooser.neighbours[here]:
            path.clear()  # off the planned path (a retreat, a collision): decide again
        if not path:
            covered = bytearray(view.covered.ravel().astype(np.uint8).tobytes())
            if not view.uncovered.any():
                path.extend(chooser.path_home(here, covered))
                if not path:
                    return self.finish_action(plan, view)
            else:
                path.extend(self._decide(plan, chooser, here, covered, view))
        nxt = path.pop(0)
        return action_between(here, nxt, n_cols)

    def _decide(self, plan: EnvPlan, chooser: TargetChooser, here: int, covered: bytearray, view: View) -> List[int]:
        L = chooser.moves
        if view.chargers[view.position]:
            moves_used = 0
        else:
            left = int(np.floor((view.energy - self.min_energy) / self.energy_per_move + 1e-9))
            moves_used = max(L - left, 0)
        start = plan.data["from"]
        if start is not None and start != here:
            r0, c0 = divmod(start, chooser.n_cols)
            r1, c1 = divmod(here, chooser.n_cols)
            plan.data["heading"] = (r1 - r0, c1 - c0)
        decision = chooser.decide(here, moves_used, covered, int(view.covered[view.free].sum()), plan.data["heading"])
        action, _ = self.model.predict(decision.observation[None], deterministic=self.deterministic,
                                       action_masks=decision.mask[None])
        self.decisions += 1
        plan.data["from"] = here
        path = chooser.path(decision, int(np.asarray(action).reshape(-1)[0]), here, covered)
        return path or chooser.path_home(here, covered)
