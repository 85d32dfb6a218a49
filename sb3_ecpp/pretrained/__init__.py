"""Policies shipped inside the package: nothing is downloaded, ``load(name)`` reads them from here.

- ``"learned-planner-v1"``: the learned planner (DiscreteSAC on :class:`~sb3_ecpp.planners.learned.choice.TargetChoice`, 8
  candidates), trained by ``benchmarks/train_learned_planner.py`` on random 15 x 15 fields with batteries of
  35-100; its training settings are in ``learned-planner-v1.yaml`` beside it, its results in
  ``benchmarks/results/beat_greedy.md``. Use it as ``LearnedPlanner("learned-planner-v1", env)``.

A shipped policy is data, not code: its weights are a ``torch`` state dict read with ``weights_only=True`` and its
settings (spaces, network) YAML, so loading it runs nothing from the file. (An SB3 ``.zip`` is a pickle: loading one
can run any code it carries.) :func:`export` writes a trained model in this form.
"""

from __future__ import annotations

from importlib import resources
from typing import Any, Dict, List

#: The shipped policies and their files in this folder.
SHIPPED = {"learned-planner-v1": "learned-planner-v1.pt"}


def names() -> List[str]:
    """The names :func:`load` knows."""
    return sorted(SHIPPED)


def path(name: str):
    """The file of a shipped policy (a ``Traversable``; ``str()`` of it is a path in a regular install)."""
    if name not in SHIPPED:
        raise ValueError(f"no shipped policy {name!r}; shipped: {', '.join(names())}")
    return resources.files(__name__).joinpath(SHIPPED[name])


def config(name: str) -> Dict[str, Any]:
    """The training settings recorded with a shipped policy."""
    import yaml

    return yaml.safe_load(path(name).with_suffix(".yaml").read_text())


def load(name: str = "learned-planner-v1", device: str = "cpu") -> Any:
    """The shipped model ``name`` (a DiscreteSAC for prediction), built from its settings and weights on ``device``."""
    import torch as th

    settings = config(name)
    model = _blank_model(settings["spaces"], settings["hyperparameters"].get("policy_kwargs") or {}, device)
    with resources.as_file(path(name)) as file:
        state = th.load(file, map_location=device, weights_only=True)
    model.policy.load_state_dict(state)
    model.policy.set_training_mode(False)
    return model


def export(model: Any, weights_file: Any, settings: Dict[str, Any]) -> Dict[str, Any]:
    """
    Write ``model``'s policy as a shipped policy: its state dict to ``weights_file`` (``.pt``) and, beside it, the
    ``.yaml`` of ``settings`` with the spaces added (what :func:`load` needs to rebuild the networks).

    :return: the settings written
    """
    from pathlib import Path

    import torch as th
    import yaml

    from sb3_ecpp.files import atomic_write, atomic_write_text

    box, actions = model.observation_space, model.action_space
    spaces = dict(observation_shape=list(box.shape), low=float(box.low.min()), high=float(box.high.max()),
                  n_actions=int(actions.n))
    if not (box.low == spaces["low"]).all() or not (box.high == spaces["high"]).all():
        raise ValueError("export() handles Box observations with one low and one high bound")
    settings = {**settings, "spaces": spaces}
    weights_file = Path(weights_file)
    atomic_write(weights_file, lambda p: th.save(model.policy.state_dict(), p))
    atomic_write_text(weights_file.with_suffix(".yaml"), yaml.safe_dump(settings, sort_keys=False))
    return settings


def _blank_model(spaces: Dict[str, Any], policy_kwargs: Dict[str, Any], device: str) -> Any:
    """An untrained DiscreteSAC with the given spaces and network (no env to act on: it predicts)."""
    import gymnasium as gym
    import numpy as np

    from sb3_ecpp.discrete_sac import DiscreteSAC

    class SpacesOnly(gym.Env):
        observation_space = gym.spaces.Box(float(spaces["low"]), float(spaces["high"]),
                                           tuple(spaces["observation_shape"]), np.float32)
        action_space = gym.spaces.Discrete(int(spaces["n_actions"]))

        def reset(self, *, seed=None, options=None):  # pragma: no cover - never stepped
            raise NotImplementedError("a shipped policy predicts; give it an env to learn")

        def step(self, action):  # pragma: no cover
            raise NotImplementedError("a shipped policy predicts; give it an env to learn")

    return DiscreteSAC("MlpPolicy", SpacesOnly(), policy_kwargs=policy_kwargs, buffer_size=1, device=device)
