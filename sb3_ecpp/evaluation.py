"""One evaluation for every method: SB3 models and classical planners alike, through ``predict()``."""

from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

#: Per-episode metrics, in report order.
METRICS = (
    "coverage_pct", "violations", "stranded", "success", "energy_used", "energy_efficiency_pct",
    "path_length", "path_ratio", "recharges", "collisions", "mission_time", "return", "length", "turns",
    "turns_per_100_moves",
)

# Two-sided 95 % Student-t quantiles for 1..30 degrees of freedom (normal beyond).
_T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
        2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045,
        2.042]


def t_quantile_95(dof: int) -> float:
    """Two-sided 95 % quantile of Student's t with ``dof`` degrees of freedom."""
    return _T95[dof - 1] if 1 <= dof <= len(_T95) else 1.96


@dataclass
class Stat:
    """Mean, standard deviation (ddof=1) and 95 % confidence half-width of the mean."""

    mean: float
    std: float
    ci95: float
    n: int

    def __str__(self) -> str:
        return f"{self.mean:.2f} ± {self.std:.2f}"


def summarize(values: Sequence[float]) -> Stat:
    """:class:`Stat` of a sample (t-interval for the mean)."""
    data = np.asarray(values, dtype=float)
    n = len(data)
    if n == 0:
        return Stat(float("nan"), float("nan"), float("nan"), 0)
    std = float(data.std(ddof=1)) if n > 1 else 0.0
    ci = t_quantile_95(n - 1) * std / math.sqrt(n) if n > 1 else float("nan")
    return Stat(float(data.mean()), std, ci, n)


@dataclass
class EvaluationResult:
    """Per-episode records and their summary."""

    episodes: List[Dict[str, float]]
    summary: Dict[str, Stat]
    wall_time_s: float

    def row(self, metrics: Sequence[str] = METRICS) -> Dict[str, str]:
        """One table row: ``mean ± std`` of each metric."""
        return {m: str(self.summary[m]) for m in metrics}

    def to_dict(self) -> Dict[str, Any]:
        """Plain data (JSON): the episodes and the wall time; :meth:`from_dict` recomputes the summary."""
        return {"episodes": self.episodes, "wall_time_s": self.wall_time_s}

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "EvaluationResult":
        episodes = [{k: float(v) for k, v in e.items()} for e in data["episodes"]]
        return cls(episodes, {m: summarize([e[m] for e in episodes]) for m in METRICS}, float(data["wall_time_s"]))


@dataclass
class RecordedEpisode:
    """One episode of a method, kept to draw its path: the map, the cells visited, what was covered, the recharges."""

    grid_map: Any
    trajectory: List[Any]
    covered: np.ndarray
    recharge_points: List[Any]
    info: Dict[str, Any]

    def to_dict(self) -> Dict[str, Any]:
        """Plain data (JSON), the map in the text format."""
        from sb3_ecpp.envs.maps import format_map

        info = {k: v.item() if isinstance(v, np.generic) else v for k, v in self.info.items()
                if isinstance(v, (bool, int, float, str, np.generic))}
        return {"map": format_map(self.grid_map), "trajectory": [list(map(int, c)) for c in self.trajectory],
                "covered": np.asarray(self.covered, dtype=int).tolist(),
                "recharge_points": [list(map(int, c)) for c in self.recharge_points], "info": info}

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "RecordedEpisode":
        from sb3_ecpp.envs.maps import parse_map

        return cls(parse_map(data["map"]), [tuple(c) for c in data["trajectory"]],
                   np.asarray(data["covered"], dtype=bool), [tuple(c) for c in data["recharge_points"]], data["info"])


def predict_action(method: Any, obs: Any, world: Any, episode_start: bool, deterministic: bool = True,
                   takes_masks: Optional[bool] = None) -> int:
    """
    ``method``'s action for one observation of one env, as an ``int``: with the env's action masks when the method
    takes them (:func:`takes_action_masks`), and ``episode_start`` when its ``predict`` takes that.

    :param world: the unwrapped env (its ``action_masks()``)
    :param takes_masks: whether to pass masks (default: :func:`takes_action_masks`; pass it to ask only once)
    """
    if takes_masks is None:
        takes_masks = takes_action_masks(method)
    kwargs = {"action_masks": world.action_masks()} if takes_masks else {}
    try:
        action, _ = method.predict(obs, deterministic=deterministic, episode_start=np.array([episode_start]), **kwargs)
    except TypeError:  # a predict without episode_start
        action, _ = method.predict(obs, deterministic=deterministic, **kwargs)
    return int(np.asarray(action).reshape(-1)[0])


def record_episode(method: Any, env_factory: Callable[[], gym.Env], seed: int = 0,
                   deterministic: bool = True) -> RecordedEpisode:
    """Run one episode of ``method`` (SB3's ``predict``) on ``env_factory()`` and keep what its picture needs."""
    env = env_factory()
    obs, _ = env.reset(seed=seed)
    world = env.unwrapped
    takes_masks = takes_action_masks(method)
    done, info, start = False, {}, True
    while not done:
        action = predict_action(method, obs, world, start, deterministic, takes_masks)
        start = False
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    episode = RecordedEpisode(world.grid_map, list(world.trajectory), np.array(world.covered, dtype=bool),
                              list(world.recharge_points), dict(info))
    env.close()
    return episode


def episode_record(info: Dict[str, Any], episode_return: float, length: int) -> Dict[str, float]:
    """The metrics of a finished episode from its last ``info``."""
    reachable = info["reachable_cells"]
    energy = info["energy_used"]
    return {
        "coverage_pct": 100.0 * info["coverage"],
        "violations": float(info["violations"]),
        "stranded": float(info["stranded"]),
        "success": float(info["success"]),
        "energy_used": float(energy),
        "energy_efficiency_pct": 100.0 * info["cells_covered"] / energy if energy > 0 else 0.0,
        "path_length": float(info["path_length"]),
        "path_ratio": info["path_length"] / max(reachable - 1, 1),
        "recharges": float(info["recharges"]),
        "collisions": float(info["collisions"]),
        "mission_time": float(info["mission_time"]),
        "return": float(episode_return),
        "length": float(length),
        # 90-degree heading changes (a reversal counts two): what a real machine slows down for
        "turns": float(info.get("turns", 0)),
        "turns_per_100_moves": 100.0 * info.get("turns", 0) / max(info["path_length"], 1),
    }


def takes_action_masks(method: Any) -> bool:
    """
    Whether ``method`` acts on ``action_masks`` (DiscreteSAC trained with masks, MaskablePPO, the planners).

    A DiscreteSAC model trained with ``use_masking=False`` (the paper's setting) is evaluated without masks too:
    masks at evaluation would give it a safety it did not learn.
    """
    if getattr(method, "use_masking", True) is False:
        return False
    try:
        return "action_masks" in inspect.signature(method.predict).parameters
    except (TypeError, ValueError):
        return False


def make_eval_env(env_or_id: Union[str, gym.Env, VecEnv, Callable[[], gym.Env]], n_envs: int = 1,
                  env_kwargs: Optional[Dict[str, Any]] = None) -> VecEnv:
    """A ``VecEnv`` from an id, an env, an env factory or a ``VecEnv``."""
    if isinstance(env_or_id, VecEnv):
        return env_or_id
    if isinstance(env_or_id, gym.Env):
        if n_envs != 1:
            raise ValueError("pass an env id or a factory to evaluate with several envs")
        return DummyVecEnv([lambda: env_or_id])
    if isinstance(env_or_id, str):
        return DummyVecEnv([lambda: gym.make(env_or_id, **(env_kwargs or {})) for _ in range(n_envs)])
    if callable(env_or_id):
        return DummyVecEnv([env_or_id for _ in range(n_envs)])  # type: ignore[list-item]
    raise TypeError(f"cannot make an evaluation env from {type(env_or_id).__name__}")


def evaluate(
    method: Any,
    env_or_id: Union[str, gym.Env, VecEnv, Callable[[], gym.Env]],
    n_episodes: int = 20,
    seed: Optional[int] = 0,
    deterministic: bool = True,
    n_envs: int = 1,
    env_kwargs: Optional[Dict[str, Any]] = None,
    use_masks: Optional[bool] = None,
    progress_bar: bool = False,
) -> EvaluationResult:
    """
    Evaluate any object with SB3's ``predict`` (an SB3 model, a planner) on the coverage metrics.

    Episodes are counted per env as in SB3's ``evaluate_policy`` (each env runs its share, so the result does
    not favour short episodes). Action masks are passed when ``predict`` takes them and the env has them.

    :param method: the model or planner
    :param env_or_id: env id, ``gym.Env``, factory or ``VecEnv``
    :param n_episodes: number of episodes
    :param seed: seeds the envs (episode ``k`` of env ``i`` then follows from ``seed + i``); None: unseeded
    :param deterministic: passed to ``predict``
    :param n_envs: parallel envs when ``env_or_id`` is an id or a factory
    :param env_kwargs: keyword arguments of ``gym.make`` when ``env_or_id`` is an id
    :param use_masks: pass action masks (default: when the method takes them)
    :param progress_bar: show a progress bar over episodes
    :return: the per-episode records and their summary
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be at least 1, got {n_episodes}")
    if not hasattr(method, "predict"):
        raise TypeError(f"{type(method).__name__} has no predict() method")
    env = make_eval_env(env_or_id, n_envs, env_kwargs)
    n_envs = env.num_envs
    check_env = getattr(method, "check_env", None)
    if callable(check_env):  # a planner: it must act on this env's battery, not another's
        check_env(env)
    if seed is not None:
        env.seed(seed)
    if use_masks is None:
        use_masks = takes_action_masks(method)
    if use_masks and not env.has_attr("action_masks"):
        use_masks = False
    targets = np.array([(n_episodes + i) // n_envs for i in range(n_envs)], dtype=int)
    counts = np.zeros(n_envs, dtype=int)
    returns = np.zeros(n_envs)
    lengths = np.zeros(n_envs, dtype=int)
    episodes: List[Dict[str, float]] = []
    bar = _progress(n_episodes) if progress_bar else None
    observations = env.reset()
    starts = np.ones(n_envs, dtype=bool)
    state = None
    begin = time.perf_counter()
    while (counts < targets).any():
        kwargs = {"action_masks": np.stack(env.env_method("action_masks"))} if use_masks else {}
        actions, state = method.predict(observations, state=state, episode_start=starts,
                                        deterministic=deterministic, **kwargs)
        observations, rewards, dones, infos = env.step(actions)
        returns += rewards
        lengths += 1
        for i in range(n_envs):
            if dones[i] and counts[i] < targets[i]:
                episodes.append(episode_record(infos[i], returns[i], int(lengths[i])))
                counts[i] += 1
                if bar is not None:
                    bar.update(1)
            if dones[i]:
                returns[i], lengths[i] = 0.0, 0
        starts = dones
    wall = time.perf_counter() - begin
    if bar is not None:
        bar.close()
    summary = {m: summarize([e[m] for e in episodes]) for m in METRICS}
    return EvaluationResult(episodes, summary, wall)


def _progress(total: int):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="episodes", unit="ep")
