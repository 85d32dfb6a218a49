"""The energy-aware coverage Gymnasium environment: a thin episode layer over :mod:`sb3_ecpp.envs.grid`."""

from __future__ import annotations

import math
import numbers
import warnings
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_ecpp.envs.generate import LAYOUTS, generate_map
from sb3_ecpp.envs.grid import MOVES, GridMap, MapError
from sb3_ecpp.envs.maps import MapLike, load_map
from sb3_ecpp.envs.world import CHARGERS, COVERAGE, ENERGY, FRONTIER, OBSTACLES, ROBOT, check_energy_parameters, finite
from sb3_ecpp.envs import render as rendering

OBSERVATION_MODES = {"paper": 4, "energy": 5, "frontier": 6}
ACTION_NAMES = ("up", "down", "left", "right")
RANDOM_MAP = "random"
#: The keys ``reset(options=...)`` reads.
RESET_OPTIONS = ("map", "max_energy")
#: Largest ``frontier_shaping`` weight: the env's other rewards are about 1 a step.
MAX_SHAPING = 100.0


def _finite_pair(name: str, values: Any, length: int, meaning: str) -> Tuple[float, ...]:
    """``values`` as ``length`` finite floats, or a ValueError naming the argument and what it holds."""
    try:
        items = list(values)
    except TypeError:
        raise ValueError(f"{name} must be {meaning}, got {values!r}") from None
    if len(items) != length:
        raise ValueError(f"{name} must be {meaning} ({length} numbers), got {values!r}")
    return tuple(finite(f"{name}[{i}]", v) for i, v in enumerate(items))


def _action_index(action: Any) -> int:
    """An action 0-3 from an int, a numpy integer or a one-element integer array; anything else is refused."""
    array = np.asarray(action)
    if array.size != 1 or not np.issubdtype(array.dtype, np.integer):  # 2.5, "1", True are not moves
        raise ValueError(f"action must be an integer 0 (up), 1 (down), 2 (left) or 3 (right), got {action!r}")
    value = int(array.reshape(-1)[0])
    if not 0 <= value < 4:
        raise ValueError(f"action must be 0 (up), 1 (down), 2 (left) or 3 (right), got {value}")
    return value


class EnergyCoverageEnv(gym.Env):
    """
    Energy-aware coverage path planning on a grid field.

    ## Description

    A battery-powered field robot must visit every reachable free cell of an N x N grid with
    obstacles, without ever running out of energy, recharging at charging stations, and end the
    mission back on a charger. This is the world of Wu et al., *Reinforcement Learning-Based
    Energy-Aware Coverage Path Planning for Precision Agriculture* (RACS '25), with every number a
    constructor argument.

    ## Action Space

    ``Discrete(4)``: 0 Up (row - 1), 1 Down (row + 1), 2 Left (col - 1), 3 Right (col + 1).
    A move into an obstacle or off the grid leaves the robot where it is; the energy is still
    spent and a collision is counted. :meth:`action_masks` returns the moves that stay on the grid,
    avoid obstacles and keep the robot safe (one always exists from a safe state).

    ## Observation Space

    ``Box(0, 1, (C, N, N), float32)``, channels first:

    - ``observation_mode="paper"`` (C = 4): obstacles, chargers, robot position, coverage — the
      paper's state. It does not contain the battery level, so with it the problem is not Markov:
      two states with the same planes may need different actions.
    - ``observation_mode="energy"`` (default, C = 5): the same four planes plus a plane filled with
      ``energy / max_energy``.
    - ``observation_mode="frontier"`` (C = 6): the energy planes plus, for every free cell,
      ``1 / (1 + d)`` with ``d`` its path distance to the nearest uncovered cell (0 on obstacles; once
      everything is covered, and ``require_return`` holds, to the nearest charger) -- a feature computed from
      the coverage plane that makes "where is the work left" local for a convolution.

    ## Starting State

    The robot stands on the base charger with a full battery; the base cell counts as covered.
    With ``map="random"`` a new map is generated at every reset from the env's seeded generator.

    ## Rewards

    The paper's eq. (4): ``R = psi1 * C - psi2 * E + psi3 * S`` with ``C = +1`` for a newly covered
    cell and ``-1`` otherwise, ``E`` the energy spent this step, and ``S = -3`` when the new state is
    not safe, ``+0.5`` when it is. A state is safe when ``energy >= energy_per_move * D(p) + min_energy``,
    with ``D(p)`` the shortest-path distance to the nearest charger. Not in the paper: stranding costs
    a further ``stranded_penalty`` (otherwise ending the episode by stranding becomes a way to escape
    the revisit penalties); ``stranded_penalty=0`` gives the paper's reward exactly. Also not in the paper and
    off by default: ``frontier_shaping=c`` adds the potential-based term ``c * (gamma * phi(s') - phi(s))``
    (Ng et al., 1999) with ``phi = -(path distance from the robot to the nearest uncovered cell, then to a charger)``, which leaves
    the optimal policies unchanged and rewards heading for the work left.

    ## Episode End

    - Terminated, success: every reachable free cell is covered and (with ``require_return=True``)
      the robot stands on a charger.
    - Terminated, failure: the battery reaches 0 off a charger (stranded).
    - Truncated: after ``max_steps`` steps (default 3 x the number of reachable free cells).

    ## Information

    Every step's ``info`` holds ``coverage`` (fraction of reachable cells covered), ``cells_covered``,
    ``reachable_cells``, ``energy``, ``violations`` (steps that ended in an unsafe state so far),
    ``stranded``, ``success`` (and SB3's ``is_success``), ``collisions``, ``recharges``,
    ``path_length`` (moves made), ``energy_used``, ``mission_time`` (steps plus charging time,
    at ``charge_rate`` units per step) and ``safe`` (whether the current state is safe). A truncated step's
    ``info`` also holds ``action_masks``, the valid moves of the final state (a vectorised env resets before
    they can be asked for).

    ## Arguments

    ```python
    import gymnasium as gym
    import sb3_ecpp

    env = gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", max_energy=40, observation_mode="paper")
    env = gym.make("sb3_ecpp/EnergyCoverage-v0", map_size=30, n_chargers=3, layout="sparse")
    ```

    :param map: a :class:`GridMap`, a built-in name (``"map1"``, ``"map2"``, ``"map3"``,
        ``"paper_example"``), a map file path, map text, or ``"random"`` for a new generated map per reset.
    :param max_energy: Battery capacity ``E_max``.
    :param energy_per_move: Energy ``eta_m`` spent by every step, blocked or not.
    :param min_energy: Reserve ``e_min`` that must remain after the way back to a charger.
    :param charge_rate: Energy refilled per time step of mission time while charging.
    :param turn_cost: Energy spent per 90-degree change of heading between two moves (a reversal is two turns),
        on top of ``energy_per_move``; 0 (the default) is the paper's rules. ``info["turns"]`` counts the turns
        either way. The safety rule and :meth:`action_masks` count moves only: with a turn cost, keep a reserve
        ``min_energy`` that also pays for the turns of a way home.
    :param reward_weights: ``(psi1, psi2, psi3)``.
    :param coverage_reward: ``C`` for ``(new cell, revisit)``.
    :param safety_reward: ``S`` for ``(safe, unsafe)``.
    :param stranded_penalty: Subtracted from the reward of the step that strands the robot.
    :param frontier_shaping: Weight ``c`` of the potential-based shaping term (0: the paper's reward).
    :param shaping_gamma: The ``gamma`` of the shaping term (use the agent's discount).
    :param require_return: Success needs the robot back on a charger after full coverage.
    :param max_steps: Truncation horizon (default: 3 x the reachable free cells of the map).
    :param observation_mode: ``"energy"`` (5 planes) or ``"paper"`` (4 planes).
    :param map_size: Side of generated maps (``map="random"`` only).
    :param obstacle_density: Obstacle fraction or ``(low, high)`` range of generated maps.
    :param n_chargers: Number of chargers or inclusive ``(low, high)`` range of generated maps.
    :param layout: Charger layout of generated maps: one of ``strategic``, ``random``,
        ``path_constrained``, ``sparse``.
    :param render_mode: ``"rgb_array"``, ``"ansi"`` or ``"human"`` (matplotlib window).

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array", "ansi", "human"], "render_fps": 8}

    def __init__(
        self,
        map: Union[MapLike, None] = "map1",
        max_energy: float = 100.0,
        energy_per_move: float = 1.0,
        min_energy: float = 10.0,
        charge_rate: float = 5.0,
        turn_cost: float = 0.0,
        reward_weights: Sequence[float] = (1.0, 0.5, 0.7),
        coverage_reward: Sequence[float] = (1.0, -1.0),
        safety_reward: Sequence[float] = (0.5, -3.0),
        stranded_penalty: float = 100.0,
        frontier_shaping: float = 0.0,
        shaping_gamma: float = 0.98,
        require_return: bool = True,
        max_steps: Optional[int] = None,
        observation_mode: str = "energy",
        map_size: int = 15,
        obstacle_density: Union[float, Sequence[float]] = (0.10, 0.20),
        n_chargers: Union[int, Sequence[int]] = (4, 6),
        layout: str = "strategic",
        render_mode: Optional[str] = None,
    ) -> None:
        super().__init__()
        max_energy, energy_per_move, min_energy = check_energy_parameters(max_energy, energy_per_move, min_energy)
        charge_rate = finite("charge_rate", charge_rate)
        turn_cost = finite("turn_cost", turn_cost)
        if turn_cost < 0:
            raise ValueError(f"turn_cost must be >= 0, got {turn_cost}")
        stranded_penalty = finite("stranded_penalty", stranded_penalty)
        frontier_shaping = finite("frontier_shaping", frontier_shaping)
        shaping_gamma = finite("shaping_gamma", shaping_gamma)
        reward_weights = _finite_pair("reward_weights", reward_weights, 3, "(psi1, psi2, psi3)")
        coverage_reward = _finite_pair("coverage_reward", coverage_reward, 2, "(new cell, revisit)")
        safety_reward = _finite_pair("safety_reward", safety_reward, 2, "(safe, unsafe)")
        if max_steps is not None and (isinstance(max_steps, bool) or not isinstance(max_steps, numbers.Real)
                                      or not math.isfinite(max_steps) or not float(max_steps).is_integer()):
            raise ValueError(f"max_steps must be a positive integer or None, got {max_steps!r}")
        if not charge_rate > 0:
            raise ValueError(f"charge_rate must be > 0, got {charge_rate}")
        if not math.isfinite(max_energy / charge_rate):  # a denormal rate: a recharge would never end
            raise ValueError(f"charge_rate {charge_rate} is too small: a full recharge (max_energy / charge_rate "
                             f"steps) would take forever")
        if max_energy < 2 * energy_per_move + min_energy:
            raise ValueError(
                f"max_energy={max_energy} is too small to leave a charger safely: it must be at least "
                f"2 * energy_per_move + min_energy = {2 * energy_per_move + min_energy}"
            )
        if not isinstance(observation_mode, str) or observation_mode not in OBSERVATION_MODES:
            raise ValueError(f"observation_mode must be one of {list(OBSERVATION_MODES)}, got {observation_mode!r}")
        if render_mode is not None and (not isinstance(render_mode, str) or render_mode not in self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if max_steps is not None and max_steps < 1:
            raise ValueError(f"max_steps must be a positive integer, got {max_steps}")
        if layout not in LAYOUTS:
            raise ValueError(f"unknown charger layout {layout!r}; choose one of {', '.join(LAYOUTS)}")
        if stranded_penalty < 0:
            raise ValueError(f"stranded_penalty must be >= 0 (it is subtracted), got {stranded_penalty}")
        if not 0.0 <= frontier_shaping <= MAX_SHAPING:
            raise ValueError(f"frontier_shaping must lie in [0, {MAX_SHAPING:g}] (a weight beside rewards of about "
                             f"1 a step), got {frontier_shaping}")
        if not 0.0 < shaping_gamma <= 1.0:
            raise ValueError(f"shaping_gamma must lie in (0, 1] (a discount), got {shaping_gamma}")
        if not isinstance(require_return, (bool, np.bool_)):
            raise ValueError(f"require_return must be True or False, got {require_return!r}")

        self.max_energy = float(max_energy)
        self.energy_per_move = float(energy_per_move)
        self.min_energy = float(min_energy)
        self.charge_rate = float(charge_rate)
        self.reward_weights = tuple(float(w) for w in reward_weights)
        self.coverage_reward = tuple(float(v) for v in coverage_reward)
        self.safety_reward = tuple(float(v) for v in safety_reward)
        self.stranded_penalty = float(stranded_penalty)
        self.frontier_shaping = float(frontier_shaping)
        self.shaping_gamma = float(shaping_gamma)
        self.require_return = bool(require_return)
        self.turn_cost = turn_cost
        self.observation_mode = observation_mode
        self._energy_plane = observation_mode in ("energy", "frontier")
        self._frontier_plane = observation_mode == "frontier"
        self._needs_frontier = self._frontier_plane or self.frontier_shaping != 0.0
        self.render_mode = render_mode
        self._max_steps_arg = None if max_steps is None else int(max_steps)
        if isinstance(map_size, bool) or not isinstance(map_size, (int, np.integer)):
            raise ValueError(f"map_size must be an integer, got {map_size!r}")
        self._generator_kwargs = dict(
            size=int(map_size), obstacle_density=obstacle_density, n_chargers=n_chargers, layout=layout
        )

        self.random_map = map is None or (isinstance(map, str) and map.lower() == RANDOM_MAP)
        if self.random_map:
            # A placeholder that fixes the spaces; reset() draws the real maps from the seeded generator.
            self.grid_map: GridMap = generate_map(seed=0, **self._generator_kwargs)
        else:
            self.grid_map = load_map(map)  # type: ignore[arg-type]
            self._check_energy_feasible(self.grid_map)
        n_rows, n_cols = self.grid_map.shape
        self.observation_space = spaces.Box(
            0.0, 1.0, shape=(OBSERVATION_MODES[observation_mode], n_rows, n_cols), dtype=np.float32
        )
        self.action_space = spaces.Discrete(len(MOVES))
        self._set_map(self.grid_map)
        self._human_figure: Any = None

    # ------------------------------------------------------------------ map set-up
    def _check_energy_feasible(self, grid_map: GridMap) -> None:
        """Refuse maps whose cells cannot be visited and left again; warn where the reserve cannot be kept."""
        impossible = grid_map.energy_infeasible_cells(self.max_energy, self.energy_per_move, 0.0)
        if impossible:
            shown = ", ".join(str(c) for c in impossible[:10])
            raise MapError(
                f"{len(impossible)} free cells cannot be visited and left again with max_energy={self.max_energy}: "
                f"the round trip 2 * energy_per_move * D exceeds it (e.g. {shown}); raise max_energy or add chargers"
            )
        tight = grid_map.energy_infeasible_cells(self.max_energy, self.energy_per_move, self.min_energy)
        if tight:
            warnings.warn(
                f"{len(tight)} free cells cannot be covered without a safety violation with "
                f"max_energy={self.max_energy}, min_energy={self.min_energy} "
                f"(2 * energy_per_move * D + min_energy > max_energy, e.g. {tight[0]}); "
                "action_masks() never allows them",
                stacklevel=3,
            )

    def _set_map(self, grid_map: GridMap) -> None:
        """Precompute the flat tables the hot loop reads."""
        self.grid_map = grid_map
        n_rows, n_cols = grid_map.shape
        self._n_cols = n_cols
        free = self._free_flat = grid_map.free.ravel().tolist()
        self._next_cell: List[int] = []
        for idx in range(n_rows * n_cols):
            r, c = divmod(idx, n_cols)
            for dr, dc in MOVES:
                nr, nc = r + dr, c + dc
                inside = 0 <= nr < n_rows and 0 <= nc < n_cols
                self._next_cell.append(nr * n_cols + nc if inside and free[nr * n_cols + nc] else idx)
        self._distance: List[int] = grid_map.return_distance.ravel().tolist()
        self._is_charger: List[bool] = grid_map.chargers.ravel().tolist()
        self._base = grid_map.base[0] * n_cols + grid_map.base[1]
        self.reachable_cells = grid_map.n_free
        self.max_steps = self._max_steps_arg if self._max_steps_arg is not None else 3 * self.reachable_cells
        self._static_obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        self._static_obs[OBSTACLES] = grid_map.obstacles
        self._static_obs[CHARGERS] = grid_map.chargers

    def _generate_feasible_map(self) -> GridMap:
        for _ in range(100):
            candidate = generate_map(seed=self.np_random, **self._generator_kwargs)
            if not candidate.energy_infeasible_cells(self.max_energy, self.energy_per_move, self.min_energy):
                return candidate
        raise MapError(
            f"could not generate a map whose cells are all coverable with max_energy={self.max_energy} "
            f"in 100 tries; raise max_energy or n_chargers ({self._generator_kwargs})"
        )

    # ------------------------------------------------------------------ Gym API
    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[np.ndarray, Dict[str, Any]]:
        """
        Start a new mission on the base charger with a full battery.

        :param seed: Seeds the generator of random maps.
        :param options: ``{"map": ...}`` switches to another map of the same shape for this and
            later episodes; ``{"max_energy": E}`` to another battery capacity (checked like the constructor's).
        """
        super().reset(seed=seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict such as {{'map': 'map2'}} or None, got {options!r}")
        unknown = sorted(set(options or {}) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: {', '.join(RESET_OPTIONS)}")
        if options and "max_energy" in options:
            max_energy = float(options["max_energy"])
            if not (np.isfinite(max_energy) and max_energy >= 2 * self.energy_per_move + self.min_energy):
                raise ValueError(
                    f"options['max_energy'] must be finite and at least 2 * energy_per_move + min_energy = "
                    f"{2 * self.energy_per_move + self.min_energy}, got {options['max_energy']!r}"
                )
            self.max_energy = max_energy
            if not self.random_map and "map" not in options:
                self._check_energy_feasible(self.grid_map)
        if options and "map" in options:
            new_map = load_map(options["map"])
            if new_map.shape != self.grid_map.shape:
                raise MapError(f"options['map'] has shape {new_map.shape}, the env was built for {self.grid_map.shape}")
            self._check_energy_feasible(new_map)
            self._set_map(new_map)
        elif self.random_map:
            self._set_map(self._generate_feasible_map())
        self._pos = self._base
        self._energy = self.max_energy
        self._covered = bytearray(len(self._distance))
        self._covered[self._base] = 1
        self._n_covered = 1
        self._steps = 0
        self._violations = 0
        self._collisions = 0
        self._recharges = 0
        self._path_length = 0
        self._turns = 0
        self._heading = -1  # the last move's action (-1: none yet)
        self._energy_used = 0.0
        self._mission_time = 0
        self._stranded = False
        self._success = False
        self._safe = True
        self._episode_return = 0.0
        self.trajectory: List[Tuple[int, int]] = [self.grid_map.base]
        self.recharge_points: List[Tuple[int, int]] = []
        self._obs = self._static_obs.copy()
        self._obs[ROBOT].flat[self._base] = 1.0
        self._obs[COVERAGE].flat[self._base] = 1.0
        if self._energy_plane:
            self._obs[ENERGY].fill(1.0)
        self._frontier_distance = self._frontier_field() if self._needs_frontier else None
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), self._info()

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if not hasattr(self, "_pos"):
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._stranded or self._success:
            raise gym.error.ResetNeeded("the episode has ended (success or stranded): call reset() before step()")
        action = _action_index(action)
        pos = previous = self._pos
        nxt = self._next_cell[4 * pos + action]
        eta = self.energy_per_move
        self._energy -= eta
        self._energy_used += eta
        self._steps += 1
        self._mission_time += 1
        obs = self._obs
        if nxt == pos:
            self._collisions += 1
        else:
            self._path_length += 1
            if self._heading >= 0 and action != self._heading:
                turns = 2 if MOVES[action][0] == -MOVES[self._heading][0] and MOVES[action][1] == -MOVES[
                    self._heading][1] else 1
                self._turns += turns
                if self.turn_cost:  # a battery runs down to empty, not below
                    spent = min(self.turn_cost * turns, max(self._energy, 0.0))
                    self._energy -= spent
                    self._energy_used += spent
            self._heading = action
            obs[ROBOT].flat[pos] = 0.0
            obs[ROBOT].flat[nxt] = 1.0
            self._pos = pos = nxt
            self.trajectory.append(divmod(nxt, self._n_cols))
        new_cell = not self._covered[pos]
        if new_cell:
            self._covered[pos] = 1
            self._n_covered += 1
            obs[COVERAGE].flat[pos] = 1.0
        if self._is_charger[pos] and self._energy < self.max_energy:
            self._mission_time += math.ceil((self.max_energy - self._energy) / self.charge_rate)
            self._energy = self.max_energy
            self._recharges += 1
            self.recharge_points.append(divmod(pos, self._n_cols))
        self._safe = safe = self._energy >= eta * self._distance[pos] + self.min_energy
        if not safe:
            self._violations += 1
        psi1, psi2, psi3 = self.reward_weights
        reward = (
            psi1 * self.coverage_reward[0 if new_cell else 1]
            - psi2 * eta
            + psi3 * self.safety_reward[0 if safe else 1]
        )
        terminated = False
        if self._energy <= 0 and not self._is_charger[pos]:
            self._stranded = terminated = True
            reward -= self.stranded_penalty
        elif self._n_covered == self.reachable_cells and (not self.require_return or self._is_charger[pos]):
            self._success = terminated = True
        truncated = not terminated and self._steps >= self.max_steps
        if self._energy_plane:
            obs[ENERGY].fill(self._energy / self.max_energy)
        if self._needs_frontier:
            before = self._frontier_distance[previous]
            self._frontier_distance = self._frontier_field()
            if self.frontier_shaping:
                reward += self.frontier_shaping * (
                    -self.shaping_gamma * self._frontier_distance[pos] + before
                )
        self._episode_return += reward
        if self.render_mode == "human":
            self.render()
        info = self._info()
        if truncated:  # a VecEnv resets right away: keep the final state's valid moves for the bootstrap
            info["action_masks"] = self.action_masks()
        return obs.copy(), reward, terminated, truncated, info

    def _frontier_field(self) -> List[int]:
        """Path distance of every cell to the nearest uncovered cell (then to a charger); fills the FRONTIER plane."""
        covered = self._covered
        n_cells = len(covered)
        distance = [-1] * n_cells
        frontier = [i for i in range(n_cells) if not covered[i] and self._free_flat[i]]
        if not frontier and self.require_return:
            # Once every cell is covered the work left is the way home: the field then leads to the chargers.
            frontier = [i for i in range(n_cells) if self._is_charger[i]]
        for i in frontier:
            distance[i] = 0
        next_cell = self._next_cell
        d = 0
        while frontier:
            d += 1
            grown = []
            for cell in frontier:
                for nxt in next_cell[4 * cell : 4 * cell + 4]:
                    if distance[nxt] < 0:
                        distance[nxt] = d
                        grown.append(nxt)
            frontier = grown
        if self._frontier_plane:
            plane = self._obs[FRONTIER].reshape(-1)
            plane[:] = [1.0 / (1 + x) if x >= 0 and self._free_flat[i] else 0.0 for i, x in enumerate(distance)]
        return [max(x, 0) for x in distance]

    def _info(self) -> Dict[str, Any]:
        return {
            "coverage": self._n_covered / self.reachable_cells,
            "cells_covered": self._n_covered,
            "reachable_cells": self.reachable_cells,
            "energy": self._energy,
            "violations": self._violations,
            "stranded": self._stranded,
            "success": self._success,
            "is_success": self._success,
            "collisions": self._collisions,
            "recharges": self._recharges,
            "path_length": self._path_length,
            "turns": self._turns,
            "energy_used": self._energy_used,
            "mission_time": self._mission_time,
            "safe": self._safe,
        }

    def _check_reset(self, method: str) -> None:
        if not hasattr(self, "_pos"):
            raise gym.error.ResetNeeded(f"call reset() before {method}(): the episode has not started")

    def action_masks(self) -> np.ndarray:
        """
        The moves that stay on the grid, avoid obstacles and leave the robot safe.

        From a safe state the step toward the nearest charger is always among them. From an unsafe
        state where no move is safe, the moves that get closest to a charger are returned, so the
        mask is never empty.
        """
        self._check_reset("action_masks")
        pos = self._pos
        after = self._energy - self.energy_per_move
        eta, reserve = self.energy_per_move, self.min_energy
        mask = np.zeros(4, dtype=bool)
        best, best_distance = [], None
        for action in range(4):
            nxt = self._next_cell[4 * pos + action]
            if nxt == pos:
                continue
            distance = self._distance[nxt]
            if self._is_charger[nxt] or after >= eta * distance + reserve:
                mask[action] = True
            if best_distance is None or distance < best_distance:
                best, best_distance = [action], distance
            elif distance == best_distance:
                best.append(action)
        if not mask.any():
            mask[best] = True
        return mask

    # ------------------------------------------------------------------ introspection
    def next_position(self, action: int) -> Tuple[int, int]:
        """The ``(row, col)`` that ``action`` would move the robot to (its own cell when the move is blocked)."""
        if not 0 <= int(action) < 4:
            raise ValueError(f"action must be 0 (up), 1 (down), 2 (left) or 3 (right), got {action}")
        return divmod(self._next_cell[4 * self._pos + int(action)], self._n_cols)  # type: ignore[return-value]

    def is_covered(self, cell: Tuple[int, int]) -> bool:
        """Whether ``cell`` = ``(row, col)`` has been covered in this episode."""
        return bool(self._covered[cell[0] * self._n_cols + cell[1]])

    @property
    def position(self) -> Tuple[int, int]:
        """The robot's ``(row, col)``."""
        return divmod(self._pos, self._n_cols)  # type: ignore[return-value]

    @property
    def energy(self) -> float:
        return self._energy

    def planner_observation(self) -> np.ndarray:
        """
        The state as the planners read it, whatever ``observation_mode`` the policy sees: the five
        ``"energy"`` planes (obstacles, chargers, robot, coverage, ``energy / max_energy``), a copy.
        """
        planes = np.empty((ENERGY + 1, *self.grid_map.shape), dtype=np.float32)
        planes[:ENERGY] = self._obs[:ENERGY]
        planes[ENERGY].fill(self._energy / self.max_energy)
        return planes

    @property
    def covered(self) -> np.ndarray:
        """Boolean coverage map of the current episode."""
        return np.frombuffer(bytes(self._covered), dtype=np.uint8).astype(bool).reshape(self.grid_map.shape)

    # ------------------------------------------------------------------ rendering
    def render(self) -> Union[np.ndarray, str, None]:
        self._check_reset("render")
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array', 'ansi' or 'human'")
            return None
        if self.render_mode == "ansi":
            return rendering.render_ansi(self.grid_map, self.covered, self.position, self._energy, self.max_energy)
        frame = rendering.render_rgb(self.grid_map, self.covered, self.position, self._energy / self.max_energy)
        if self.render_mode == "rgb_array":
            return frame
        self._human_figure = rendering.show_frame(frame, self._human_figure, 1.0 / self.metadata["render_fps"])
        return None

    def close(self) -> None:
        if self._human_figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._human_figure)
            self._human_figure = None
