"""Shared helper of the RL benchmarks: one training run in a worker process, evaluated where asked.

Each run trains with :func:`sb3_ecpp.training.train_model` (the recipe of the command line), records its
training episodes (for the curves), its wall time, its peak memory and its ``predict`` latency, and evaluates the
chosen checkpoint on any number of env settings. Runs go to a process pool with one torch thread per worker,
one fresh process per run (so ``ru_maxrss`` is that run's peak).
"""

from __future__ import annotations

import concurrent.futures as futures
import multiprocessing
import os
import resource
import time
from typing import Any, Dict, List, Sequence

import numpy as np
from tqdm import tqdm

from sb3_ecpp.recipe import PRESETS

#: ``train_model`` settings of the command line (``sb3_ecpp.recipe.PRESETS["recipe"]``): its view, extractor and
#: checkpoint selection, without the greedy-planner demonstrations it adds for DiscreteSAC by default
CLI_RECIPE = {k: getattr(PRESETS["recipe"], k) for k in ("view", "extractor", "eval_freq", "eval_episodes")}


def _episode_logger():
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeLog(BaseCallback):
        """Every finished training episode: its index, the step it ended at, its return and coverage."""

        def __init__(self) -> None:
            super().__init__()
            self.rows: List[Dict[str, float]] = []

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done and "episode" in info:
                    self.rows.append(dict(episode=len(self.rows) + 1, timestep=self.num_timesteps,
                                          reward=float(info["episode"]["r"]), coverage_pct=100.0 * info["coverage"],
                                          violations=float(info["violations"]), stranded=float(info["stranded"])))
            return True

    return EpisodeLog()


def run(job: Dict[str, Any]) -> Dict[str, Any]:
    """
    Train and evaluate one run.

    ``job`` keys: ``algo``, ``env_kwargs``, ``timesteps``, ``seed``, optional ``train_kwargs`` (passed to
    ``train_model``) and ``evaluations``: ``[(label, env_kwargs, n_episodes), ...]``; anything else is copied to the
    result (labels for the tables). An evaluation may add a fourth item, ``deterministic``, to override how the
    trained policy acts (by default as recorded in its config).
    """
    import torch

    torch.set_num_threads(1)
    from sb3_ecpp.evaluation import evaluate
    from sb3_ecpp.recipe import TrainConfig
    from sb3_ecpp.training import TrainedPolicy, train_model

    log = _episode_logger()
    start = time.time()
    run = TrainConfig.bare(job["algo"], env=job["env_kwargs"], timesteps=job["timesteps"], seed=job["seed"],
                           **job.get("train_kwargs", {}))
    model, config = train_model(run, callbacks=[log])
    train_seconds = time.time() - start
    trained = TrainedPolicy(model, config)
    evaluations = {}
    for label, env_kwargs, n_episodes, *mode in job.get("evaluations", []):
        deterministic = mode[0] if mode else trained.deterministic
        model.set_random_seed(job["seed"])  # the sampled evaluation actions are reproducible
        result = evaluate(model, trained.env_factory(env_kwargs), n_episodes=n_episodes, seed=job["seed"] + 1_000,
                          deterministic=deterministic)
        evaluations[label] = result.episodes
    obs = trained.env_factory(job["env_kwargs"])().reset(seed=0)[0]
    latencies = []
    for _ in range(200):
        tick = time.perf_counter()
        model.predict(obs, deterministic=trained.deterministic)
        latencies.append(time.perf_counter() - tick)
    extra = {k: v for k, v in job.items() if k not in ("env_kwargs", "train_kwargs", "evaluations")}
    return dict(extra, config=config, train_seconds=train_seconds, curve=log.rows, evaluations=evaluations,
                peak_memory_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                predict_ms=1000.0 * float(np.median(latencies)), pid=os.getpid())


def run_all(jobs: Sequence[Dict[str, Any]], workers: int = 2, desc: str = "training runs") -> List[Dict[str, Any]]:
    """Run ``jobs`` in ``workers`` fresh processes (one per run), with a progress bar; results in job order."""
    context = multiprocessing.get_context("spawn")
    with futures.ProcessPoolExecutor(max_workers=workers, mp_context=context, max_tasks_per_child=1) as pool:
        pending = {pool.submit(run, job): i for i, job in enumerate(jobs)}
        results: List[Any] = [None] * len(jobs)
        with tqdm(total=len(jobs), desc=desc) as bar:
            for done in futures.as_completed(pending):
                results[pending[done]] = done.result()
                bar.update()
    return results


def seed_means(episodes_per_seed: Sequence[Sequence[Dict[str, float]]], key: str) -> List[float]:
    """The mean of ``key`` over each seed's evaluation episodes (the unit the seeds' CI is taken over)."""
    return [float(np.mean([e[key] for e in episodes])) for episodes in episodes_per_seed]
