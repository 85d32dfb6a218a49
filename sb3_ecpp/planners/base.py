"""The shared machinery of the classical planners: SB3-style batched ``predict()``, observation decoding,
per-env plans reset on episode starts, and the energy-safe retreat-and-resume rule."""

from __future__ import annotations

import time

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple, Union

import gymnasium as gym
import numpy as np

from sb3_ecpp.envs.grid import MOVES, UNREACHABLE, Cell, bfs_distances
from sb3_ecpp.planners.grid_paths import shortest_path
from sb3_ecpp.planners.walks import check_cells_coverable, moves_per_charge
from sb3_ecpp.envs.world import CHARGERS, COVERAGE, ENERGY, ENERGY_PARAMETERS, OBSTACLES, ROBOT, check_energy_parameters



@dataclass
class View:
    """What a planner knows about one env at one step, decoded from the observation."""

    free: np.ndarray
    chargers: np.ndarray
    return_distance: np.ndarray
    position: Cell
    covered: np.ndarray
    energy: float

    @property
    def uncovered(self) -> np.ndarray:
        return self.free & ~self.covered


@dataclass
class EnvPlan:
    """Per-env memory of a planner: its own plan (``data``), the retreat flag, the tracked energy."""

    energy: float = 0.0
    retreating: bool = False
    data: Dict[str, Any] = field(default_factory=dict)
    #: the field as decoded at the episode start (free cells, chargers, distances home): an episode's field does
    #: not change, so later steps decode only the robot, the coverage and the energy
    field: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None


def neighbors(free: np.ndarray, cell: Cell) -> List[Tuple[int, Cell]]:
    """``(action, next cell)`` of every move from ``cell`` onto a free cell."""
    n_rows, n_cols = free.shape
    out = []
    for action, (dr, dc) in enumerate(MOVES):
        r, c = cell[0] + dr, cell[1] + dc
        if 0 <= r < n_rows and 0 <= c < n_cols and free[r, c]:
            out.append((action, (r, c)))
    return out


def action_between(cell: Cell, nxt: Cell) -> int:
    """The action that moves from ``cell`` to the adjacent ``nxt``."""
    return MOVES.index((nxt[0] - cell[0], nxt[1] - cell[1]))


def argmin_cell(values: np.ndarray) -> Cell:
    """The ``(row, col)`` of the smallest value (the first one on ties)."""
    return tuple(int(v) for v in np.unravel_index(int(values.argmin()), values.shape))  # type: ignore[return-value]


def nearest_target(free: np.ndarray, start: Cell, targets: np.ndarray) -> Optional[Cell]:
    """The ``targets`` cell closest to ``start`` by path, or None when none is reachable."""
    dist = bfs_distances(free, [start])
    reachable = targets & (dist != UNREACHABLE)
    if not reachable.any():
        return None
    return argmin_cell(np.where(reachable, dist, np.iinfo(np.int64).max))


class UnboundPlannerError(RuntimeError):
    """A planner was asked to act before it was told the battery of the env it acts on."""


class Planner:
    """
    Base class of the classical planners, with SB3's ``predict`` on batched observations.

    A planner decodes the grid, the robot's position, the coverage and the energy from each observation
    (channels: obstacles, chargers, robot, coverage and, in ``"energy"`` mode, ``e / E_max``; with stacked
    frames, the newest frame). In ``"paper"`` mode, where the battery is not observed, it tracks the energy
    itself from the episode start. It keeps one plan per env, started afresh on ``episode_start``.

    A planner is bound to the env it acts on, the way an SB3 model is: the observation holds the battery
    only as the fraction ``e / E_max``, and the safety rule needs ``E_max``, the cost of a move and the
    reserve. Build it with the env (``GreedyPlanner(env)``), bind it later (``planner.bind(env)``), or give
    all three of ``max_energy``, ``energy_per_move`` and ``min_energy``; an unbound planner's ``predict()``
    raises :class:`UnboundPlannerError` instead of guessing. Then SB3's own tools work as for a model::

        env = gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", max_energy=40.0)
        evaluate_policy(GreedyPlanner(env), env, n_eval_episodes=1)

    With ``energy_aware=True`` every proposed move goes through the shared rule: if the move would leave less
    energy than the way back plus ``min_energy``, the robot retreats along the shortest path to the nearest
    charger, recharges there, and resumes its plan. ``energy_aware=False`` turns the rule off: the behaviour
    the paper attributes to its heuristic baselines. An energy-aware planner refuses a field that no safe walk
    covers at the start of an episode (:class:`~sb3_ecpp.planners.InfeasibleMapError`, naming the cells).

    Subclasses implement :meth:`next_action` (and optionally :meth:`start_plan` and :meth:`on_recharged`).

    :param env: the env (id, ``gym.Env`` or ``VecEnv``) the planner acts on; its energy parameters are read
        from it. None: bind it later with :meth:`bind`, or give the three parameters below
    :param energy_aware: apply the retreat-and-resume rule
    :param seed: seed of the planner's random generator
    :param max_energy: battery capacity ``E_max`` (must agree with ``env`` when both are given)
    :param energy_per_move: energy per step (must agree with ``env`` when both are given)
    :param min_energy: reserve kept for the way back (must agree with ``env`` when both are given)
    :param observation_mode: ``"energy"`` or ``"paper"`` (default: from ``env``, else from the channel count)
    """

    def __init__(
        self,
        env: Union[gym.Env, Any, None] = None,
        energy_aware: bool = True,
        seed: Optional[int] = None,
        max_energy: Optional[float] = None,
        energy_per_move: Optional[float] = None,
        min_energy: Optional[float] = None,
        observation_mode: Optional[str] = None,
    ):
        if observation_mode not in (None, "energy", "paper"):
            raise ValueError(f"observation_mode must be 'energy' or 'paper', got {observation_mode!r}")
        self.observation_mode = observation_mode
        self._given = dict(max_energy=max_energy, energy_per_move=energy_per_move, min_energy=min_energy)
        self.max_energy: Optional[float] = None
        self.energy_per_move: Optional[float] = None
        self.min_energy: Optional[float] = None
        if env is not None:
            self.bind(env)
        elif any(v is not None for v in self._given.values()):
            missing = [name for name, value in self._given.items() if value is None]
            if missing:
                raise ValueError(
                    f"{type(self).__name__} was given {', '.join(n for n in ENERGY_PARAMETERS if n not in missing)} "
                    f"but not {', '.join(missing)}: give all three energy parameters, or the env "
                    f"({type(self).__name__}(env)), so that the planner never assumes a battery"
                )
            self._set_energy(self._given)
        self.energy_aware = energy_aware
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self._plans: List[Optional[EnvPlan]] = []
        self._distance_cache: Dict[bytes, np.ndarray] = {}

    # ------------------------------------------------------------------ binding to an env
    @property
    def is_bound(self) -> bool:
        """Whether the planner knows the energy parameters of the env it acts on."""
        return self.max_energy is not None

    def bind(self, env: Union[gym.Env, Any]) -> "Planner":
        """
        Read the energy parameters (and the observation mode) of the env the planner acts on.

        Parameters given to the constructor must agree with the env's. Binding forgets the current plans.

        :param env: an env id, a ``gym.Env`` (wrapped or not) or a ``VecEnv``
        :return: the planner itself, so that ``GreedyPlanner().bind(env)`` reads as one expression
        """
        world = _unwrap(env)
        found = {}
        for name in ENERGY_PARAMETERS:
            value = getattr(world, name, None)
            if value is None:
                raise TypeError(
                    f"cannot bind {type(self).__name__} to {type(env).__name__}: it has no {name!r}; "
                    "bind it to an EnergyCoverageEnv (wrapped or vectorised) or pass the energy parameters"
                )
            given = self._given[name]
            if given is not None and float(given) != float(value):
                raise ValueError(
                    f"{type(self).__name__} was given {name}={given}, but the env it acts on has {name}={value}"
                )
            found[name] = value
        mode = getattr(world, "observation_mode", None)
        if self.observation_mode is not None and mode in ("energy", "paper") and mode != self.observation_mode:
            raise ValueError(
                f"{type(self).__name__} was given observation_mode={self.observation_mode!r}, "
                f"but the env it acts on has {mode!r}"
            )
        if self.observation_mode is None and mode in ("energy", "paper"):
            self.observation_mode = mode
        self._set_energy(found)
        self._plans = []
        return self

    def _set_energy(self, values: Dict[str, Any]) -> None:
        max_energy, energy_per_move, min_energy = check_energy_parameters(*(values[n] for n in ENERGY_PARAMETERS))
        self.max_energy, self.energy_per_move, self.min_energy = max_energy, energy_per_move, min_energy

    def check_env(self, env: Union[gym.Env, Any]) -> None:
        """
        Raise unless the planner is bound to the energy parameters of ``env`` (the env it is about to act on).

        :raises UnboundPlannerError: the planner is not bound
        :raises ValueError: ``env`` has another battery, move cost or reserve than the planner was told
        """
        self._require_bound()
        world = _unwrap(env)
        for name in ENERGY_PARAMETERS:
            value = getattr(world, name, None)
            if value is not None and float(value) != getattr(self, name):
                raise ValueError(
                    f"{type(self).__name__} is bound to {name}={getattr(self, name)}, but the env it is asked to "
                    f"act on has {name}={value}; bind it to that env (planner.bind(env))"
                )

    def energy_parameters(self) -> Dict[str, float]:
        """``max_energy``, ``energy_per_move`` and ``min_energy`` the planner acts on (it must be bound)."""
        self._require_bound()
        return {name: getattr(self, name) for name in ENERGY_PARAMETERS}

    def _require_bound(self) -> None:
        if not self.is_bound:
            name = type(self).__name__
            raise UnboundPlannerError(
                f"{name} does not know the battery of the env it acts on: build it with the env "
                f"({name}(env)), call planner.bind(env), or pass max_energy, energy_per_move and min_energy"
            )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(energy_aware={self.energy_aware}, seed={self.seed})"

    # ------------------------------------------------------------------ SB3 interface
    def predict(
        self,
        observation: np.ndarray,
        state: Optional[Tuple[np.ndarray, ...]] = None,
        episode_start: Optional[np.ndarray] = None,
        deterministic: bool = True,
        action_masks: Optional[np.ndarray] = None,
    ) -> Tuple[np.ndarray, Optional[Tuple[np.ndarray, ...]]]:
        """
        The planners' actions for a batch of observations, as SB3's ``predict``.

        :param observation: (n_envs, C, H, W) or a single (C, H, W) observation
        :param state: unused (the plans live in the planner), returned unchanged
        :param episode_start: (n_envs,) booleans; True starts a new plan for that env
        :param deterministic: unused (randomised planners are seeded)
        :param action_masks: accepted for API compatibility and ignored: the planners keep themselves safe
            with their own rule (or, with ``energy_aware=False``, on purpose do not)
        :return: actions (n_envs,) (a scalar for a single observation) and ``state``
        """
        self._require_bound()
        obs = np.asarray(observation)
        single = obs.ndim == 3
        if single:
            obs = obs[None]
        if obs.ndim != 4:
            raise ValueError(f"expected observations of shape (n_envs, C, H, W) or (C, H, W), got {obs.shape}")
        n_envs = obs.shape[0]
        if len(self._plans) != n_envs:
            self._plans = [None] * n_envs
        starts = np.ones(n_envs, dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool)
        starts = np.broadcast_to(starts, (n_envs,))
        actions = np.array([self._act(i, obs[i], bool(starts[i])) for i in range(n_envs)], dtype=np.int64)
        return (actions[0] if single else actions), state

    def reset(self) -> None:
        """Forget every plan (the next ``predict`` starts afresh) and reseed the generator."""
        self._plans = []
        self.rng = np.random.default_rng(self.seed)

    # ------------------------------------------------------------------ decoding
    def _decode(self, obs: np.ndarray, plan: EnvPlan) -> View:
        frame = self._frame_channels(obs.shape[0])
        obs = obs[-frame:]  # the newest frame of a stack
        position = tuple(int(v) for v in np.unravel_index(int(np.argmax(obs[ROBOT])), obs[ROBOT].shape))
        # the plane holds e / E_max in float32: round the product so that whole energies decode exactly
        energy = round(float(obs[ENERGY, 0, 0]) * self.max_energy, 3) if frame == 5 else plan.energy
        if plan.field is None:
            free = obs[OBSTACLES] < 0.5
            chargers = obs[CHARGERS] > 0.5
            key = np.packbits(free).tobytes() + np.packbits(chargers).tobytes()
            distance = self._distance_cache.get(key)
            if distance is None:
                distance = bfs_distances(free, [tuple(c) for c in np.argwhere(chargers)])
                self._distance_cache[key] = distance
            plan.field = (free, chargers, distance)
        free, chargers, distance = plan.field
        return View(free, chargers, distance, position, obs[COVERAGE] > 0.5, energy)  # type: ignore[arg-type]

    def _frame_channels(self, channels: int) -> int:
        if self.observation_mode is not None:
            return 5 if self.observation_mode == "energy" else 4
        if channels in (4, 5):
            return channels
        raise ValueError(
            f"cannot tell the frame layout of a {channels}-channel observation; "
            "pass observation_mode='energy' or 'paper' (or the env) to the planner"
        )

    def _act(self, index: int, obs: np.ndarray, episode_start: bool) -> int:
        plan = self._plans[index]
        if plan is None or episode_start:
            plan = self._plans[index] = EnvPlan(energy=self.max_energy)
            view = self._decode(obs, plan)
            if self.energy_aware:  # a field the reserve makes infeasible is refused, not wandered until the step limit
                check_cells_coverable(view.free, view.return_distance,
                                      moves_per_charge(self.max_energy, self.energy_per_move, self.min_energy))
            self.start_plan(plan, view)
        else:
            # paper mode: the step just taken spent energy; a charger refills
            plan.energy -= self.energy_per_move
            view = self._decode(obs, plan)
        if view.chargers[view.position]:
            plan.energy = view.energy = self.max_energy
            if plan.retreating:
                plan.retreating = False
                self.on_recharged(plan, view)
        action = self._safe_action(plan, view) if self.energy_aware else self.next_action(plan, view)
        return int(action)

    # ------------------------------------------------------------------ the energy-safe rule
    def is_safe_move(self, view: View, nxt: Cell) -> bool:
        """Whether stepping onto ``nxt`` keeps the robot able to return with the reserve."""
        if view.chargers[nxt]:
            return True
        after = view.energy - self.energy_per_move
        return after >= self.energy_per_move * view.return_distance[nxt] + self.min_energy

    def retreat_action(self, view: View) -> int:
        """A step down the return-distance field, onto an uncovered cell when there is a choice."""
        here = view.return_distance[view.position]
        options = [(a, n) for a, n in neighbors(view.free, view.position) if view.return_distance[n] == here - 1]
        if not options:  # on a charger already: any free neighbour (the rule only calls this off a charger)
            options = neighbors(view.free, view.position)
        options.sort(key=lambda an: view.covered[an[1]])
        return options[0][0]

    def _safe_action(self, plan: EnvPlan, view: View) -> int:
        if not plan.retreating:
            action = self.next_action(plan, view)
            nxt = self._target_cell(view, action)
            if nxt == view.position or self.is_safe_move(view, nxt):
                return action
            plan.retreating = True
        return self.retreat_action(view)

    @staticmethod
    def _target_cell(view: View, action: int) -> Cell:
        dr, dc = MOVES[action]
        r, c = view.position[0] + dr, view.position[1] + dc
        if 0 <= r < view.free.shape[0] and 0 <= c < view.free.shape[1] and view.free[r, c]:
            return (r, c)
        return view.position

    # ------------------------------------------------------------------ helpers for subclasses
    def path_action(self, plan: EnvPlan, view: View, goal: Cell, distance: Optional[int] = None) -> Optional[int]:
        """
        First action of a shortest path to ``goal`` (the path is cached while the robot follows it).

        :param distance: the path length when known (a shorter search)
        """
        path: List[Cell] = plan.data.get("_path", [])
        if plan.data.get("_goal") != goal or plan.data.get("_at") != view.position or not path:
            # a goal next to the robot (a sweep's next cell, most steps) needs no search of the whole grid
            adjacent = abs(goal[0] - view.position[0]) + abs(goal[1] - view.position[1]) == 1 and view.free[goal]
            path = [goal] if adjacent else shortest_path(view.free, view.position, goal, distance)
            plan.data["_goal"] = goal
        if not path:
            return None
        plan.data["_path"], plan.data["_at"] = path[1:], path[0]
        return action_between(view.position, path[0])

    def nearest_uncovered(self, view: View) -> Optional[Cell]:
        """The uncovered free cell closest by path (ties: first in row-major order)."""
        return nearest_target(view.free, view.position, view.uncovered)

    def moves_used(self, view: View, moves: int) -> int:
        """
        Moves of charge already spent in ``view``, counted against ``moves`` (``L``, the moves one charge allows):
        0 on a charger, else ``L`` minus the moves the energy above the reserve still pays for, within [0, L].
        """
        if view.chargers[view.position]:
            return 0
        left = int(np.floor((view.energy - self.min_energy) / self.energy_per_move + 1e-9))
        return int(np.clip(moves - left, 0, moves))

    def hop_action(self, plan: EnvPlan, view: View) -> Optional[int]:
        """The next move toward the charger of a hop under way (``plan.data["hop"]``, from :meth:`hop_charger`);
        None, and the hop forgotten, when none is under way or it has arrived."""
        hop = plan.data.get("hop")
        if hop is not None and hop != view.position:
            action = self.path_action(plan, view, hop)
            if action is not None:
                return action
        plan.data["hop"] = None
        return None

    def hop_charger(self, view: View, targets: np.ndarray) -> Optional[Cell]:
        """
        From the charger the robot stands on, the next charger toward the nearest one (by the chargers' way there)
        from which a ``targets`` cell is in range on a full battery -- there and back to a charger with the reserve
        -- over chargers one battery apart; None when no other charger is nearer to one.
        """
        chargers: List[Cell] = [tuple(c) for c in np.argwhere(view.chargers)]  # type: ignore[misc]
        if len(chargers) < 2:
            return None
        hop_range = (self.max_energy - self.min_energy) / self.energy_per_move
        best_score, best_first = None, None
        # Breadth-first over chargers one battery apart, remembering the first hop of each route
        first_hop: Dict[Cell, Optional[Cell]] = {view.position: None}
        frontier = [view.position]
        travelled = {view.position: 0}
        while frontier:
            nxt_frontier = []
            for charger in frontier:
                dist = bfs_distances(view.free, [charger])
                slack = self.max_energy - self.energy_per_move * (dist + view.return_distance) - self.min_energy
                in_range = targets & (dist != UNREACHABLE) & (slack >= 0)
                if in_range.any() and charger != view.position:
                    score = travelled[charger] + int(dist[in_range].min())
                    if best_score is None or score < best_score:
                        best_score, best_first = score, first_hop[charger]
                for other in chargers:
                    if other not in first_hop and 0 < dist[other] <= hop_range:
                        first_hop[other] = first_hop[charger] or other
                        travelled[other] = travelled[charger] + int(dist[other])
                        nxt_frontier.append(other)
            frontier = nxt_frontier
        return best_first

    def finish_action(self, plan: EnvPlan, view: View) -> int:
        """Everything covered: go back to the nearest charger (success needs the return)."""
        return self.retreat_action(view)

    # ------------------------------------------------------------------ to implement
    def start_plan(self, plan: EnvPlan, view: View) -> None:
        """Called at an episode start with the first view (default: nothing)."""

    def on_recharged(self, plan: EnvPlan, view: View) -> None:
        """Called when a retreat ends on a charger (default: nothing, the plan resumes)."""

    def next_action(self, plan: EnvPlan, view: View) -> int:
        """The planner's own next move."""
        raise NotImplementedError


class WalkPlanner(Planner):
    """
    A planner that plans the whole walk at the episode start and follows it, one move per ``predict``.

    Subclasses implement :meth:`plan_walk`. Should the robot stand off the walk (a retreat, a collision, a
    state the plan did not start from), the planner plans again from there. ``planning_seconds`` adds up the
    seconds spent in :meth:`plan_walk` (following the walk, one ``predict`` per move, is not planning).
    """

    planning_seconds: float = 0.0

    def plan_walk(self, view: View) -> List[Cell]:
        """The walk from ``view.position`` (included) that covers every uncovered cell and ends on a charger."""
        raise NotImplementedError

    def start_plan(self, plan: EnvPlan, view: View) -> None:
        begin = time.perf_counter()
        plan.data["walk"] = self.plan_walk(view)
        plan.data["step"] = 1
        self.planning_seconds += time.perf_counter() - begin

    def on_recharged(self, plan: EnvPlan, view: View) -> None:
        self.start_plan(plan, view)

    def next_action(self, plan: EnvPlan, view: View) -> int:
        walk: List[Cell] = plan.data["walk"]
        step: int = plan.data["step"]
        if step > len(walk) - 1 or walk[step - 1] != view.position:
            if not view.uncovered.any() and view.chargers[view.position]:
                return self.finish_action(plan, view)
            self.start_plan(plan, view)  # off the walk: plan again from here
            walk, step = plan.data["walk"], 1
            if len(walk) < 2:
                return self.finish_action(plan, view)
        plan.data["step"] = step + 1
        return action_between(view.position, walk[step])


def _unwrap(env: Any) -> Any:
    if env is None:
        return None
    if isinstance(env, str):
        return gym.make(env).unwrapped
    if hasattr(env, "envs"):  # DummyVecEnv
        return env.envs[0].unwrapped
    if hasattr(env, "get_attr"):  # other VecEnvs
        class _Attrs:
            pass

        attrs = _Attrs()
        for name in (*ENERGY_PARAMETERS, "observation_mode"):
            setattr(attrs, name, env.get_attr(name, indices=[0])[0])
        return attrs
    return getattr(env, "unwrapped", env)
