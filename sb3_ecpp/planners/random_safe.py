"""A random-but-safe policy: the floor every method should beat."""

from __future__ import annotations

from sb3_ecpp.planners.base import EnvPlan, Planner, View, neighbors


class RandomSafePlanner(Planner):
    """
    Pick a uniformly random move among those onto free cells that keep the return energy (the same moves
    as the env's ``action_masks()``); with ``energy_aware=False``, among all moves onto free cells.
    See :class:`~sb3_ecpp.planners.base.Planner` for the parameters.
    """

    def next_action(self, plan: EnvPlan, view: View) -> int:
        moves = neighbors(view.free, view.position)
        safe = [a for a, n in moves if self.is_safe_move(view, n)] if self.energy_aware else []
        choices = safe or [a for a, _ in moves]
        return int(self.rng.choice(choices))
