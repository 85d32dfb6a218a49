"""
Macro-actions for coverage: choose which cell to cover next, and let the shortest path take the robot there.

The energy-aware greedy planner always takes the nearest uncovered cell whose trip keeps the reserve. Its
weakness is what it does not see: it leaves pockets behind that cost long trips later, and it recharges when
the battery forces it rather than when a charger is on the way. :class:`TargetChoice` turns the env into a
decision of that kind, so that a learned policy can do better: at each decision the policy picks one of the
``K`` nearest uncovered cells that the battery can still reach and return from, or a charger; the wrapper
walks the shortest path there (covering the cells it passes). Every candidate is energy-safe by construction,
so no policy acting through it can break the reserve or strand: the action mask holds only safe choices.

The observation describes each candidate by numbers that mean the same on any field size and battery: its
distance and its way home as fractions of the moves one charge allows, the slack its trip leaves, how many
uncovered cells lie around it, whether the trip heads away from the chargers, and its direction against the
last trip. :class:`TargetChooser` computes candidates, features and paths from plain arrays, so the same
decisions can be made inside the env (training) and from a planner's view (:mod:`sb3_ecpp.planners.learned.planner`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Callable, Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_ecpp.envs.grid import MOVES

#: Features of one candidate, in order.
CANDIDATE_FEATURES = (
    "distance", "way_home", "slack", "uncovered_neighbours", "uncovered_diagonals", "uncovered_around",
    "free_neighbours", "pocket", "outward", "is_charger", "row_offset", "col_offset", "straight_on",
)
#: Features of the robot's state, in order.
STATE_FEATURES = ("moves_used", "way_home", "uncovered_fraction", "candidates", "on_charger", "battery_scale",
                  "uncovered_neighbours", "heading_row", "heading_col")

#: Cells counted by the ``pocket`` feature at most: the size of a small uncovered region around a candidate.
POCKET_LIMIT = 32


@dataclass
class Decision:
    """What the robot can do next: the candidate cells (flat indices), the observation and the action mask."""

    targets: List[int]
    distances: List[int]
    parents: Dict[int, int]
    observation: np.ndarray
    mask: np.ndarray
    charger_goal: Optional[int]  # where the last action (a charger) leads, None when it is not allowed


class TargetChooser:
    """
    Candidates, features and paths of the target-choice decision on one field, from plain arrays.

    :param free: bool grid of free cells
    :param chargers: bool grid of chargers
    :param return_distance: path distance of each cell to the nearest charger
    :param moves: ``L``, the most moves between two charger visits
    :param n_candidates: ``K``, candidate cells per decision
    """

    def __init__(self, free: np.ndarray, chargers: np.ndarray, return_distance: np.ndarray, moves: int,
                 n_candidates: int = 8) -> None:
        if n_candidates < 1:
            raise ValueError(f"n_candidates must be >= 1, got {n_candidates}")
        self.shape = free.shape
        self.n_cols = free.shape[1]
        self.moves = int(moves)
        self.n_candidates = int(n_candidates)
        self.free = free.ravel().tolist()
        self.is_charger = (chargers & free).ravel().tolist()
        self.home = return_distance.ravel().tolist()
        self.n_free = int(free.sum())
        # (cells, k) tables of the free cells around each cell, in the order the lists below give them, -1 after
        self.neighbour_table, self.neighbour_count = _offset_table(free, MOVES)
        self.diagonal_table, self.diagonal_count = _offset_table(free, ((-1, -1), (-1, 1), (1, -1), (1, 1)))
        self.around_table, self.around_count = _offset_table(
            free, tuple((dr, dc) for dr in range(-2, 3) for dc in range(-2, 3) if (dr, dc) != (0, 0)))

    @cached_property
    def neighbours(self) -> List[List[int]]:
        """Free cells one move from each cell (flat indices, in the order of the moves)."""
        return _rows(self.neighbour_table, self.neighbour_count)

    @cached_property
    def diagonals(self) -> List[List[int]]:
        """Free cells diagonally next to each cell."""
        return _rows(self.diagonal_table, self.diagonal_count)

    @cached_property
    def around(self) -> List[List[int]]:
        """Free cells of the 5 x 5 square around each cell (itself left out), row by row."""
        return _rows(self.around_table, self.around_count)

    @property
    def n_actions(self) -> int:
        """``K`` candidates and one charger action."""
        return self.n_candidates + 1

    @property
    def observation_size(self) -> int:
        return self.n_candidates * len(CANDIDATE_FEATURES) + len(STATE_FEATURES)

    # ------------------------------------------------------------------ the decision
    def decide(self, position: int, moves_used: int, covered: bytearray, n_covered: int,
               heading: Tuple[int, int] = (0, 0)) -> Decision:
        """
        The ``K`` nearest uncovered cells whose trip keeps the way home within the charge (``moves_used + d +
        D(c) <= L``), their features, and where the charger action leads.
        """
        L, home = self.moves, self.home
        budget = L - moves_used
        dist = {position: 0}
        parents: Dict[int, int] = {}
        queue = deque([position])
        targets: List[int] = []
        nearest_uncovered = None
        cutoff = L_INF  # the distance of the K-th candidate: ties at that distance are all collected
        while queue:
            cell = queue.popleft()
            d = dist[cell]
            if d > cutoff:
                break
            if not covered[cell] and cell != position:
                if nearest_uncovered is None:
                    nearest_uncovered = cell
                if d + home[cell] <= budget:
                    targets.append(cell)
                    if len(targets) == self.n_candidates:
                        cutoff = d
            if d + 1 > budget and nearest_uncovered is not None:
                continue  # nothing beyond the charge can be a candidate
            for nxt in self.neighbours[cell]:
                if nxt not in dist:
                    dist[nxt] = d + 1
                    parents[nxt] = cell
                    queue.append(nxt)
        # nearest first, then row-major: candidate 0 is the energy-aware greedy planner's choice
        targets = sorted(targets, key=lambda t: (dist[t], t))[: self.n_candidates]
        on_charger = bool(self.is_charger[position])
        charger_goal = None
        if not on_charger:
            charger_goal = -1  # the nearest charger, down the return distance
        elif not targets:
            charger_goal = self._hop(position, nearest_uncovered)
        mask = np.zeros(self.n_actions, dtype=bool)
        mask[: len(targets)] = True
        mask[-1] = charger_goal is not None
        if not mask.any():  # on a charger, nothing reachable at all: only the charger action is left
            mask[-1] = True
            charger_goal = position
        observation = self._features(position, moves_used, covered, n_covered, targets, dist, heading)
        return Decision(targets, [dist[t] for t in targets], parents, observation, mask, charger_goal)

    def _features(self, position: int, moves_used: int, covered: bytearray, n_covered: int, targets: List[int],
                  dist: Dict[int, int], heading: Tuple[int, int]) -> np.ndarray:
        L, home = float(self.moves), self.home
        n_cols = self.n_cols
        is_covered = covered.__getitem__  # counts below: len(cells) - sum(map(is_covered, cells)), at C speed
        values: List[float] = []
        r0, c0 = divmod(position, n_cols)
        hr, hc = heading
        norm = (hr * hr + hc * hc) ** 0.5
        pockets: Dict[int, int] = {}
        for cell in targets:
            d = dist[cell]
            r, c = divmod(cell, n_cols)
            neighbours = self.neighbours[cell]
            diagonals = self.diagonals[cell]
            around = self.around[cell]
            dr, dc = r - r0, c - c0
            straight = (dr * hr + dc * hc) / (norm * (dr * dr + dc * dc) ** 0.5) if norm and (dr or dc) else 0.0
            values += (
                d / L,
                home[cell] / L,
                (L - moves_used - d - home[cell]) / L,
                (len(neighbours) - sum(map(is_covered, neighbours))) / 4.0,
                (len(diagonals) - sum(map(is_covered, diagonals))) / 4.0,
                (len(around) - sum(map(is_covered, around))) / 24.0,
                len(neighbours) / 4.0,
                self._pocket(cell, covered, pockets) / POCKET_LIMIT,
                (home[cell] - home[position]) / L,
                float(self.is_charger[cell]),
                dr / L,
                dc / L,
                straight,
            )
        values += [0.0] * ((self.n_candidates - len(targets)) * len(CANDIDATE_FEATURES))
        neighbours_here = self.neighbours[position]
        values += (
            moves_used / L,
            home[position] / L,
            1.0 - n_covered / self.n_free,
            len(targets) / self.n_candidates,
            float(self.is_charger[position]),
            min(L / 100.0, 1.0),
            (len(neighbours_here) - sum(map(is_covered, neighbours_here))) / 4.0,
            hr / norm if norm else 0.0,
            hc / norm if norm else 0.0,
        )
        return np.array(values, dtype=np.float32)

    def _pocket(self, cell: int, covered: bytearray, known: Dict[int, int]) -> int:
        """
        Uncovered cells connected to ``cell`` through uncovered cells, counted up to :data:`POCKET_LIMIT`.

        That count is ``min(size of cell's uncovered region, POCKET_LIMIT)``, the same for every cell the
        search reaches, so one search answers for all of them: ``known`` keeps those answers for the decision.
        """
        if cell in known:
            return known[cell]
        seen = {cell}
        queue = deque([cell])
        while queue and len(seen) < POCKET_LIMIT:
            for nxt in self.neighbours[queue.popleft()]:
                if not covered[nxt] and nxt not in seen:
                    seen.add(nxt)
                    queue.append(nxt)
        count = min(len(seen), POCKET_LIMIT)
        known.update(dict.fromkeys(seen, count))
        return count

    def _hop(self, position: int, nearest_uncovered: Optional[int]) -> Optional[int]:
        """On a charger with nothing in range: the charger one charge away that is nearest to the work left."""
        if nearest_uncovered is None:
            return None
        to_work = self.distances_from(nearest_uncovered)
        from_here = self.distances_from(position)
        best, best_distance = None, None
        for cell, is_charger in enumerate(self.is_charger):
            if is_charger and cell != position and 0 < from_here.get(cell, L_INF) <= self.moves:
                if best_distance is None or to_work[cell] < best_distance:
                    best, best_distance = cell, to_work[cell]
        return best

    def distances_from(self, source: int) -> Dict[int, int]:
        """Path distance of every reachable cell from ``source``."""
        dist = {source: 0}
        queue = deque([source])
        while queue:
            cell = queue.popleft()
            for nxt in self.neighbours[cell]:
                if nxt not in dist:
                    dist[nxt] = dist[cell] + 1
                    queue.append(nxt)
        return dist

    # ------------------------------------------------------------------ the walk
    def path(self, decision: Decision, action: int, position: int, covered: bytearray) -> List[int]:
        """The cells (flat) after ``position`` up to the chosen target or charger."""
        if not decision.mask[action]:
            raise ValueError(f"action {action} is not allowed here (mask {decision.mask.astype(int).tolist()})")
        if action < self.n_candidates:
            cell, path = decision.targets[action], []
            while cell != position:
                path.append(cell)
                cell = decision.parents[cell]
            return path[::-1]
        if decision.charger_goal == -1:
            return self.path_home(position, covered)
        return self.path_between(position, decision.charger_goal)

    def path_home(self, position: int, covered: bytearray) -> List[int]:
        """Down the return distance to the nearest charger, onto uncovered cells where there is a choice."""
        path, cell = [], position
        while self.home[cell] > 0:
            down = [n for n in self.neighbours[cell] if self.home[n] == self.home[cell] - 1]
            cell = next((n for n in down if not covered[n]), down[0])
            path.append(cell)
        return path

    def path_between(self, start: int, goal: int) -> List[int]:
        to_goal = self.distances_from(goal)
        path, cell = [], start
        while cell != goal:
            cell = next(n for n in self.neighbours[cell] if to_goal.get(n, L_INF) == to_goal[cell] - 1)
            path.append(cell)
        return path


L_INF = 1 << 60


def _offset_table(free: np.ndarray, offsets: Tuple[Tuple[int, int], ...]) -> Tuple[np.ndarray, np.ndarray]:
    """For each cell, the free cells at ``offsets`` (in that order, flat indices) as a row padded with -1, and
    how many there are."""
    n_rows, n_cols = free.shape
    rows, cols = np.divmod(np.arange(n_rows * n_cols), n_cols)
    table = np.full((n_rows * n_cols, len(offsets)), -1, dtype=np.int64)
    for k, (dr, dc) in enumerate(offsets):
        r, c = rows + dr, cols + dc
        inside = (r >= 0) & (r < n_rows) & (c >= 0) & (c < n_cols)
        inside[inside] = free[r[inside], c[inside]]
        table[inside, k] = r[inside] * n_cols + c[inside]
    order = np.argsort(table < 0, axis=1, kind="stable")  # the cells found first, in offset order
    table = np.take_along_axis(table, order, axis=1)
    return table, (table >= 0).sum(axis=1)


def _rows(table: np.ndarray, count: np.ndarray) -> List[List[int]]:
    return [row[:n] for row, n in zip(table.tolist(), count.tolist())]


class ChoiceWalk:
    """
    One walk of target choices on a field, in Python: where the robot is, the moves since its last charge, what
    is covered, its heading, and the cells walked. The one reference walk of the rules: :class:`TargetChoice`
    advances it as the env moves, :class:`~sb3_ecpp.planners.learned.planner.LearnedPlanner` plans with it, and
    :mod:`~sb3_ecpp.planners.learned.compiled` must make the same walks.

    :param chooser: the field's rules
    :param position: the flat start cell
    :param moves_used: moves since the last charge at the start
    :param covered: the cells covered before the walk (flat, any truthy values); the start cell is covered too
    """

    def __init__(self, chooser: TargetChooser, position: int, moves_used: int = 0,
                 covered: Optional[Any] = None) -> None:
        self.chooser = chooser
        self.position = int(position)
        self.moves_used = int(moves_used)
        n_cells = len(chooser.is_charger)
        self.covered = bytearray(n_cells) if covered is None else bytearray(
            np.asarray(covered, dtype=bool).ravel().astype(np.uint8).tobytes())
        self.covered[self.position] = 1
        self.n_covered = sum(self.covered)
        self.heading: Tuple[int, int] = (0, 0)
        self.cells: List[int] = [self.position]

    @property
    def complete(self) -> bool:
        """Every free cell is covered."""
        return self.n_covered == self.chooser.n_free

    def decide(self) -> Decision:
        """The decision at the robot's state now."""
        return self.chooser.decide(self.position, self.moves_used, self.covered, self.n_covered, self.heading)

    def path(self, decision: Decision, action: int) -> List[int]:
        """The cells the choice ``action`` of ``decision`` leads through (not walked yet)."""
        return self.chooser.path(decision, action, self.position, self.covered)

    def path_home(self) -> List[int]:
        """The way down to the nearest charger (not walked yet)."""
        return self.chooser.path_home(self.position, self.covered)

    def move(self, cell: int) -> bool:
        """One move onto the adjacent ``cell``; whether it covered a new cell."""
        new = not self.covered[cell]
        if new:
            self.covered[cell] = 1
            self.n_covered += 1
        self.moves_used = 0 if self.chooser.is_charger[cell] else self.moves_used + 1
        self.position = cell
        self.cells.append(cell)
        return new

    def end_trip(self, start: int) -> None:
        """A trip from ``start`` ended where the robot is: it now heads along that trip."""
        n_cols = self.chooser.n_cols
        (r0, c0), (r1, c1) = divmod(start, n_cols), divmod(self.position, n_cols)
        if (r1, c1) != (r0, c0):
            self.heading = (r1 - r0, c1 - c0)

    def follow(self, path: List[int]) -> None:
        """Walk ``path`` as one trip."""
        start = self.position
        for cell in path:
            self.move(cell)
        self.end_trip(start)


def walk_choices(chooser: TargetChooser, position: int, moves_used: int, covered: Optional[Any],
                 choose: Callable[[np.ndarray, np.ndarray], int]) -> Tuple[ChoiceWalk, bool, int]:
    """
    The reference walk of choices (what the :class:`TargetChoice` env makes, and what
    :mod:`~sb3_ecpp.planners.learned.compiled` must reproduce): decide, ``choose(observation, mask)``, follow the
    path, until every free cell is covered, then down to the nearest charger. A walk that reaches ``20 * cells``
    moves, or a charger with nothing left in reach, ends incomplete.

    :return: the walk, whether it covered every free cell, and the decisions it made
    """
    walk = ChoiceWalk(chooser, position, moves_used, covered)
    limit = 20 * chooser.n_free  # a policy that loops forever still ends (its walk is then incomplete)
    decisions = 0
    while not walk.complete and len(walk.cells) < limit:
        decision = walk.decide()
        decisions += 1
        path = walk.path(decision, choose(decision.observation, decision.mask))
        if not path:  # on a charger with nothing left in reach: the battery cannot cover the rest
            break
        walk.follow(path)
    complete = walk.complete
    walk.follow(walk.path_home())
    return walk, complete, decisions


def action_between(cell: int, nxt: int, n_cols: int) -> int:
    """The primitive move from flat cell ``cell`` to the adjacent ``nxt``."""
    r, c = divmod(cell, n_cols)
    nr, nc = divmod(nxt, n_cols)
    return MOVES.index((nr - r, nc - c))


class TargetChoice(gym.Wrapper):
    """
    The coverage env as a choice of the next cell to cover (see the module docstring).

    ## Action Space

    ``Discrete(K + 1)``: one of the ``K`` candidate cells (nearest first), or ``K`` = go to a charger (the
    nearest one; on a charger with nothing in range, the charger one charge away nearest to the work left).
    :meth:`action_masks` allows only the candidates that exist and the charger action where it leads somewhere.

    ## Observation Space

    ``Box(-1, 1, (K * 13 + 9,), float32)``: the :data:`CANDIDATE_FEATURES` of each candidate (zeros for
    missing ones), then the :data:`STATE_FEATURES`.

    ## Rewards

    Per decision, ``cells newly covered - moves made``: zero for a move onto a new cell, minus one for each move
    over covered ground. An episode's return is ``cells - 1 - path length``: maximising it is shortening the path.
    Once every cell is covered the wrapper drives to the nearest charger, and those moves count too.

    ## Episode End

    As the underlying env: success, or truncation at its ``max_steps``; it cannot strand.

    :param env: an :class:`~sb3_ecpp.envs.EnergyCoverageEnv` (unwrapped or under info-preserving wrappers)
    :param n_candidates: ``K``
    """

    def __init__(self, env: gym.Env, n_candidates: int = 8) -> None:
        super().__init__(env)
        if n_candidates < 1:
            raise ValueError(f"n_candidates must be >= 1, got {n_candidates}")
        self.n_candidates = int(n_candidates)
        size = n_candidates * len(CANDIDATE_FEATURES) + len(STATE_FEATURES)
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)
        self.action_space = spaces.Discrete(n_candidates + 1)
        self._decision: Optional[Decision] = None
        self._ended = False

    def reset(self, **kwargs: Any) -> Tuple[np.ndarray, Dict[str, Any]]:
        _, info = self.env.reset(**kwargs)
        world = self.env.unwrapped
        grid_map = world.grid_map
        moves = int(np.floor((world.max_energy - world.min_energy) / world.energy_per_move + 1e-9))
        self._chooser = TargetChooser(grid_map.free, grid_map.chargers, grid_map.return_distance, moves,
                                      self.n_candidates)
        self._walk = ChoiceWalk(self._chooser, grid_map.base[0] * grid_map.shape[1] + grid_map.base[1])
        self._decision = self._walk.decide()
        info["decisions"] = 0
        self._decisions = 0
        self._ended = False
        self._info = info
        return self._decision.observation.copy(), info

    @property
    def walk(self) -> ChoiceWalk:
        """The walk so far (read it, do not change it)."""
        if not hasattr(self, "_walk"):
            raise gym.error.ResetNeeded("call reset() first")
        return self._walk

    @property
    def decision(self) -> Decision:
        """The decision now: candidates, observation, mask."""
        if self._decision is None:
            raise gym.error.ResetNeeded("the episode has ended (or not begun): call reset() first")
        return self._decision

    def action_masks(self) -> np.ndarray:
        """The choices allowed now (all energy-safe)."""
        if self._decision is None:
            raise gym.error.ResetNeeded("call reset() before action_masks()")
        return self._decision.mask.copy()

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._decision is None or self._ended:
            raise gym.error.ResetNeeded("the episode has ended (or not begun): call reset() before step()")
        action = int(action)
        path = self._walk.path(self._decision, action)
        if not path:  # on a charger with nothing left in reach (a field the battery cannot cover): give up
            self._decision = None
            info = dict(self._info, decisions=self._decisions)
            return np.zeros(self.observation_space.shape, dtype=np.float32), 0.0, False, True, info
        reward, terminated, truncated, info = self._drive(path)
        if not (terminated or truncated) and self._walk.complete:
            more, terminated, truncated, info = self._drive(self._walk.path_home())
            reward += more
        self._decisions += 1
        self._ended = terminated or truncated
        info = dict(info, decisions=self._decisions)
        info.pop("action_masks", None)  # the inner env's moves, not this wrapper's choices
        if terminated:
            observation = np.zeros(self.observation_space.shape, dtype=np.float32)
            self._decision = None
        else:  # after a truncation too: the final state is bootstrapped from its real observation and mask
            self._decision = self._walk.decide()
            observation = self._decision.observation.copy()
            if truncated:
                info["action_masks"] = self._decision.mask.copy()
        return observation, reward, terminated, truncated, info

    def _drive(self, path: List[int]) -> Tuple[float, bool, bool, Dict[str, Any]]:
        """Step the env along ``path`` (one trip), the walk with it; stops where the env ends the episode."""
        walk, n_cols = self._walk, self._chooser.n_cols
        start = walk.position
        reward, terminated, truncated, info = 0.0, False, False, {}
        for cell in path:
            _, _, terminated, truncated, info = self.env.step(action_between(walk.position, cell, n_cols))
            reward += float(walk.move(cell)) - 1.0
            if terminated or truncated:
                break
        walk.end_trip(start)
        self._info = info
        return reward, terminated, truncated, info
