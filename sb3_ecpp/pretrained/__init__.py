"""Policies shipped inside the package: nothing is downloaded, ``load(name)`` reads them from here.

- ``"learned-planner-v1"``: the learned planner (DiscreteSAC on :class:`~sb3_ecpp.envs.targets.TargetChoice`, 8
  candidates), trained by ``benchmarks/train_learned_planner.py`` on random 15 x 15 fields with batteries of
  35-100; its training settings are in ``learned-planner-v1.yaml`` beside it, its results in
  ``benchmarks/results/beat_greedy.md``. Use it as ``LearnedPlanner("learned-planner-v1", env)``.
"""

from __future__ import annotations

from importlib import resources
from typing import Any, Dict, List

#: The shipped policies and their files in this folder.
SHIPPED = {"learned-planner-v1": "learned-planner-v1.zip"}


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
    """The shipped model ``name``, loaded on ``device``."""
    from sb3_ecpp.discrete_sac import DiscreteSAC

    with resources.as_file(path(name)) as file:
        return DiscreteSAC.load(file, device=device)
