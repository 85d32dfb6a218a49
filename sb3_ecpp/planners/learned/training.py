"""
The learned planner: DiscreteSAC choosing the next cell to cover (:class:`~sb3_ecpp.planners.learned.choice.TargetChoice`),
trained on random fields and batteries, started from the tour planner's walks.

- :func:`make_target_env` builds the training and evaluation env: the coverage env, a battery drawn per episode
  (:class:`RandomBattery`), the target-choice decision.
- :class:`TourGuide` acts in that env by following the tour planner's walk (planning again wherever a
  decision leaves it): the demonstrator. :func:`collect_tour_demonstrations` records its transitions.
- :func:`collect_search_demonstrations` records the model's own best of several sampled episodes (self-imitation).
- :func:`train_learned_planner` clones the demonstrations into the actor, keeps a cloning term in the actor
  loss, and goes on with Soft Actor-Critic on the shortening reward (``new cells - moves``) with masks.
- :class:`sb3_ecpp.planners.LearnedPlanner` puts a trained model behind the planners' ``predict()``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from sb3_ecpp.discrete_sac.demonstrations import DemonstrationRecorder, Demonstrations
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.planners.learned.choice import TargetChoice
from sb3_ecpp.planners.learned.planner import _logits_function, sampled_choice
from sb3_ecpp.planners.tour import plan_tour

#: Batteries of the training episodes (``max_energy``, drawn uniformly): from binding hard to barely binding.
TRAINING_BATTERIES = (35.0, 100.0)

#: DiscreteSAC's settings for the target-choice decision (also in each trained model's ``config.yaml``).
LEARNED_PLANNER_HYPERPARAMETERS: Dict[str, Any] = dict(
    learning_rate=3e-4,
    buffer_size=200_000,
    learning_starts=2_000,
    batch_size=256,
    gamma=0.99,
    tau=0.005,
    train_freq=1,
    gradient_steps=1,
    target_entropy_ratio=0.1,
    use_masking=True,
    bc_coef=1.0,
    policy_kwargs=dict(net_arch=[256, 256]),
)


class RandomBattery(gym.Wrapper):
    """Draw the battery capacity of each episode uniformly from ``[low, high]`` (seeded by ``reset(seed=...)``)."""

    def __init__(self, env: gym.Env, battery: Tuple[float, float] = TRAINING_BATTERIES) -> None:
        super().__init__(env)
        low, high = (float(v) for v in battery)
        if not (np.isfinite(low) and np.isfinite(high) and 0 < low <= high):
            raise ValueError(f"battery must be (low, high) with 0 < low <= high, got {battery!r}")
        self.battery = (low, high)
        self._rng = np.random.default_rng()

    def reset(self, **kwargs: Any) -> Tuple[Any, Dict[str, Any]]:
        options = dict(kwargs.pop("options", None) or {})
        if kwargs.get("seed") is not None:
            self._rng = np.random.default_rng(kwargs["seed"])
        options.setdefault("max_energy", float(self._rng.uniform(*self.battery)))
        return self.env.reset(options=options, **kwargs)


def make_target_env(env_kwargs: Optional[Dict[str, Any]] = None, n_candidates: int = 8,
                    battery: Optional[Tuple[float, float]] = None) -> gym.Env:
    """
    The target-choice env on ``EnergyCoverageEnv(**env_kwargs)`` (default: random 15 x 15 fields).

    :param env_kwargs: keyword arguments of :class:`~sb3_ecpp.envs.EnergyCoverageEnv`
    :param n_candidates: ``K`` of :class:`~sb3_ecpp.planners.learned.choice.TargetChoice`
    :param battery: draw ``max_energy`` per episode from this range (training); None keeps the env's
    """
    env: gym.Env = EnergyCoverageEnv(**{"map": "random", **(env_kwargs or {})})
    if battery is not None:
        env = RandomBattery(env, battery)
    return TargetChoice(env, n_candidates=n_candidates)


class TourGuide:
    """
    The demonstrator: in a :class:`TargetChoice` env, the choice that follows the tour planner's walk.

    At each decision it looks at the walk up to the next cell it covers: if the walk recharges on the way, the
    charger action; otherwise that cell (a candidate whenever the walk goes straight there). Where the wrapper's
    path leaves the walk (another shortest path, or the nearest charger instead of the walk's), it plans the
    tour again from the state reached. A guide that routes its sorties keeps a routed walk where the wrapper
    reaches the walk's cell (or charger) by another path of no more moves: the walk's cells in between are covered
    already and fewer moves since the last charge keep the rest of it safe, while a new plan made off a charger
    could not route (`benchmarks/results/teacher_routing.md` measures both).

    :param env: the :class:`TargetChoice` env (the guide reads its state)
    :param setting: the tour planner's setting
    :param routing_time: the tour planner's ``routing_time`` for each plan: seconds of sortie routing (PyVRP) where
        the guide plans from a charger with a full battery, a shorter walk where the battery binds; 0 (the
        default) does not route, None leaves it to the setting
    """

    def __init__(self, env: TargetChoice, setting: str = "fast", routing_time: Optional[float] = 0.0) -> None:
        if routing_time is not None and not routing_time >= 0:
            raise ValueError(f"routing_time must be >= 0 seconds or None, got {routing_time!r}")
        self.env = env
        self.setting = setting
        self.routing_time = routing_time
        # the plans route (the quality setting routes by default): keep a routed walk where the wrapper allows
        self.keeps_walk = bool(routing_time) or (routing_time is None and setting == "quality")
        self.walk: Optional[List[int]] = None
        self.index = 0
        self.plans = 0

    def reset(self) -> None:
        self.walk = None

    def _plan(self) -> None:
        env = self.env
        grid_map = env.unwrapped.grid_map
        n_cols = grid_map.shape[1]
        walk = env.walk
        covered = np.frombuffer(bytes(walk.covered), dtype=np.uint8).astype(bool).reshape(grid_map.shape)
        plan = plan_tour(grid_map.free, grid_map.chargers, divmod(walk.position, n_cols), covered,
                         walk.chooser.moves, walk.moves_used, setting=self.setting, routing_time=self.routing_time)
        self.walk = [r * n_cols + c for r, c in plan.walk]
        self.index = 0
        self.plans += 1

    def act(self) -> int:
        env = self.env
        decision, walk = env.decision, env.walk
        chooser, covered = walk.chooser, walk.covered
        charger = chooser.n_candidates
        if self.walk is None or self.index >= len(self.walk) or self.walk[self.index] != walk.position:
            self._plan()
        assert self.walk is not None
        nxt = self.index + 1
        while nxt < len(self.walk) and covered[self.walk[nxt]]:
            nxt += 1
        goal = None  # where in the walk the action should arrive
        if nxt >= len(self.walk):  # nothing left to cover (the wrapper then drives home)
            action = charger if decision.mask[charger] else int(np.flatnonzero(decision.mask)[0])
        elif decision.mask[charger] and any(chooser.is_charger[c] for c in self.walk[self.index + 1 : nxt]):
            action = charger
            goal = next(j for j in range(self.index + 1, nxt) if chooser.is_charger[self.walk[j]])
        elif self.walk[nxt] in decision.targets:
            action, goal = decision.targets.index(self.walk[nxt]), nxt
        else:
            action = charger if decision.mask[charger] else int(np.flatnonzero(decision.mask)[0])
        path = walk.path(decision, action)
        if path == self.walk[self.index + 1 : self.index + 1 + len(path)]:
            self.index += len(path)
        elif (self.keeps_walk and goal is not None and path and path[-1] == self.walk[goal]
              and len(path) <= goal - self.index):
            self.index = goal  # the same cell by another path of no more moves: the walk goes on from there
        else:
            self.walk = None  # left the walk: plan again at the next decision
        return action


def _target_choice(env: gym.Env, what: str) -> TargetChoice:
    """The :class:`TargetChoice` inside ``env``'s wrappers (``what`` needs it)."""
    target_env = env
    while not isinstance(target_env, TargetChoice):
        if not hasattr(target_env, "env"):
            raise TypeError(f"{what} need a TargetChoice env, got {type(env).__name__}")
        target_env = target_env.env
    return target_env


def _next_mask(target_env: TargetChoice, mask: np.ndarray, terminated: bool, truncated: bool,
               info: Dict[str, Any]) -> np.ndarray:
    """The choices allowed after a step: all after a termination, the final ones the wrapper reports in ``info``
    after a truncation, else the env's."""
    if terminated:
        return np.ones_like(mask)
    return info["action_masks"] if truncated else target_env.action_masks()


def _episode_summary(info: Dict[str, Any]) -> Dict[str, float]:
    """What a recorded episode keeps of its last step's ``info``."""
    return {key: float(info[key]) for key in ("coverage", "path_length", "violations", "stranded")}


def collect_tour_demonstrations(env_factory: Callable[[], gym.Env], n_episodes: int, seed: int = 0,
                                setting: str = "fast", progress_bar: bool = False,
                                learner: Any = None, routing_time: Optional[float] = 0.0) -> Demonstrations:
    """
    Let :class:`TourGuide` drive ``n_episodes`` episodes of a :class:`TargetChoice` env and record them.

    With a ``learner`` (a model with ``predict``) the learner drives and the guide only labels each decision
    with the choice it would make there (DAgger: Ross et al., 2011): the states are the learner's own, which
    behaviour cloning alone never shows it. Such transitions are for the cloning term only (their next state
    follows the learner's action, not the label).

    :param env_factory: makes the env as the model trains on it (:func:`make_target_env`)
    :param n_episodes: episodes to record (episode ``i`` resets with ``seed + i``)
    :param seed: seed of the first episode
    :param setting: the tour planner's setting
    :param progress_bar: show a progress bar over the episodes
    :param learner: who acts, if not the guide
    :param routing_time: the guide's sortie routing per plan (:class:`TourGuide`; 0: the covering walk cut into
        sorties)
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = env_factory()
    target_env = _target_choice(env, "tour demonstrations")
    guide = TourGuide(target_env, setting, routing_time)
    recorder = DemonstrationRecorder()
    for episode in tqdm(range(n_episodes), desc="tour demonstrations", disable=not progress_bar):
        obs, _ = env.reset(seed=seed + episode)
        guide.reset()
        done, info = False, {}
        mask = target_env.action_masks()
        while not done:
            action = label = guide.act()
            if learner is not None:
                action = int(learner.predict(obs[None], deterministic=True, action_masks=mask[None])[0][0])
            next_obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            next_mask = _next_mask(target_env, mask, terminated, truncated, info)
            recorder.add(obs, next_obs, label, reward, terminated, truncated, mask, next_mask)
            obs, mask = next_obs, next_mask
        recorder.end_episode(_episode_summary(info))
    env.close()
    return recorder.build()


def collect_search_demonstrations(env_factory: Callable[[], gym.Env], model: Any, n_episodes: int, seed: int = 0,
                                  samples: int = 7, temperature: float = 0.3,
                                  progress_bar: bool = False) -> Demonstrations:
    """
    The policy's own best episodes (self-imitation: Oh et al., 2018): on each of ``n_episodes`` episodes (episode
    ``i`` resets with ``seed + i``, so every try sees the same field and battery) the model drives once greedily and
    ``samples`` times sampling its masked policy at ``temperature``, as :class:`~sb3_ecpp.planners.LearnedPlanner`'s
    search does; the shortest try that covers the field without stranding is recorded. Cloned into the actor
    (:meth:`~sb3_ecpp.discrete_sac.DiscreteSAC.pretrain_actor`), it makes the search's gain part of the plain walk:
    a policy improvement step that needs no teacher.

    :param model: a DiscreteSAC (its actor's logits are sampled, as the search samples them: :func:`sampled_choice`)
    """
    if n_episodes < 1 or samples < 0 or not temperature > 0:
        raise ValueError(f"need n_episodes >= 1, samples >= 0 and temperature > 0, got {n_episodes}, {samples}, "
                         f"{temperature}")
    env = env_factory()
    target_env = _target_choice(env, "search demonstrations")
    logits = _logits_function(model)
    if logits is None:
        raise TypeError(f"search demonstrations sample a DiscreteSAC actor's logits; {type(model).__name__} has none")
    sample = sampled_choice(logits, np.random.default_rng(seed), temperature)
    recorder = DemonstrationRecorder()
    for episode in tqdm(range(n_episodes), desc="search demonstrations", disable=not progress_bar):
        best: Optional[Tuple[float, List[tuple], Dict[str, float]]] = None
        for attempt in range(1 + samples):
            obs, _ = env.reset(seed=seed + episode)
            mask = target_env.action_masks()
            done, info, steps = False, {}, []
            while not done:
                if attempt == 0:
                    action = int(model.predict(obs[None], deterministic=True, action_masks=mask[None])[0][0])
                else:
                    action = sample(obs, mask.astype(bool))
                next_obs, reward, terminated, truncated, info = env.step(action)
                done = terminated or truncated
                next_mask = _next_mask(target_env, mask, terminated, truncated, info)
                steps.append((obs, next_obs, action, reward, terminated, truncated, mask, next_mask))
                obs, mask = next_obs, next_mask
            summary = _episode_summary(info)
            if summary["coverage"] >= 1.0 and not summary["stranded"] and (
                    best is None or summary["path_length"] < best[0]):
                best = (summary["path_length"], steps, summary)
        if best is not None:
            for step in best[1]:
                recorder.add(*step)
            recorder.end_episode(best[2])
    env.close()
    return recorder.build()


def concatenate_demonstrations(parts: Sequence[Demonstrations]) -> Demonstrations:
    """One set of demonstrations from several, in order."""
    join = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    return Demonstrations(join("observations"), join("next_observations"), join("actions"), join("rewards"),
                          join("dones"), join("timeouts"), join("action_masks"), join("next_action_masks"),
                          [e for p in parts for e in p.episodes])


def train_learned_planner(
    timesteps: int,
    out: Optional[Union[str, Path]] = None,
    demonstrations: Union[int, Demonstrations] = 400,
    pretrain_steps: int = 20_000,
    dagger_rounds: int = 0,
    dagger_episodes: int = 40,
    n_candidates: int = 8,
    env_kwargs: Optional[Dict[str, Any]] = None,
    battery: Tuple[float, float] = TRAINING_BATTERIES,
    seed: int = 0,
    hyperparameters: Optional[Dict[str, Any]] = None,
    progress_bar: bool = False,
    verbose: int = 0,
    teacher_routing_time: float = 0.0,
):
    """
    Train the learned planner: clone the tour guide's choices, then Soft Actor-Critic with a cloning term.

    :param timesteps: decisions of RL after the cloning (0: the cloned policy alone)
    :param out: folder for ``model.zip`` and ``config.yaml`` (None: nothing written)
    :param demonstrations: tour-guide episodes to record (seeds ``10**6 + i``, never an evaluation seed), or
        recorded ones
    :param pretrain_steps: behaviour-cloning steps of the actor before RL (and after each DAgger round)
    :param dagger_rounds: rounds of DAgger after the cloning: the model drives ``dagger_episodes`` episodes, the
        tour guide labels its decisions, and the actor is cloned again on everything labelled so far
    :param n_candidates: ``K``
    :param env_kwargs: the training fields (default: random 15 x 15)
    :param battery: ``max_energy`` range of the training episodes
    :param seed: seed of the model and of the training env
    :param hyperparameters: overrides of :data:`LEARNED_PLANNER_HYPERPARAMETERS`
    :param teacher_routing_time: the tour guide's sortie routing per plan, for the episodes recorded here and the
        DAgger labels (:class:`TourGuide`; 0: no routing)
    :return: the model
    """
    from sb3_ecpp.discrete_sac import DiscreteSAC

    if timesteps < 0:
        raise ValueError(f"timesteps must be >= 0, got {timesteps}")
    settings = {**LEARNED_PLANNER_HYPERPARAMETERS, **(hyperparameters or {})}
    factory = lambda: make_target_env(env_kwargs, n_candidates, battery)  # noqa: E731
    begin = time.perf_counter()
    recorded_here = isinstance(demonstrations, int)
    if recorded_here:
        demonstrations = collect_tour_demonstrations(factory, demonstrations, seed=10**6 + 1000 * seed,
                                                     progress_bar=progress_bar,
                                                     routing_time=teacher_routing_time) if demonstrations else None
    demo_seconds = time.perf_counter() - begin
    env = factory()
    env.reset(seed=seed)
    model = DiscreteSAC("MlpPolicy", env, seed=seed, verbose=verbose, **settings)
    if demonstrations is not None:
        model.add_demonstrations(demonstrations)
        if pretrain_steps:
            model.pretrain_actor(pretrain_steps)
        for round_ in range(dagger_rounds):
            labelled = collect_tour_demonstrations(factory, dagger_episodes, seed=2 * 10**6 + 1000 * round_ + seed,
                                                   progress_bar=progress_bar, learner=model,
                                                   routing_time=teacher_routing_time)
            demonstrations = concatenate_demonstrations([demonstrations, labelled])
            model.add_demonstrations(demonstrations, to_replay_buffer=False)
            model.pretrain_actor(pretrain_steps)
    train_begin = time.perf_counter()
    if timesteps:
        model.learn(timesteps, progress_bar=progress_bar)
    config = dict(
        kind="learned_planner", n_candidates=n_candidates, env_kwargs=env_kwargs or {}, battery=list(battery),
        timesteps=timesteps, seed=seed, pretrain_steps=pretrain_steps, dagger_rounds=dagger_rounds,
        dagger_episodes=dagger_episodes, teacher_routing_time=float(teacher_routing_time),
        demonstrations=len(demonstrations.episodes) if demonstrations is not None else 0,
        demonstration_seconds=round(demo_seconds, 1) if recorded_here else None,  # None: recorded by the caller
        train_seconds=round(time.perf_counter() - train_begin, 1),
        hyperparameters={k: v for k, v in settings.items()},
    )
    if out is not None:
        import yaml

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        from sb3_ecpp.files import atomic_write_text
        from sb3_ecpp.trust import write_signed

        write_signed(out / "model.zip", model.save)
        atomic_write_text(out / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    model.learned_planner_config = config
    return model
