"""The numbers Wu et al. (RACS '25) report, to print beside ours."""

from __future__ import annotations

from typing import Any, Dict, Tuple

#: Hyperparameters of the paper's Table 1 (Wu et al., RACS '25).
PAPER_HYPERPARAMETERS: Dict[str, Any] = dict(
    learning_rate=3e-4,
    critic_learning_rate=3e-3,
    ent_coef_learning_rate=1e-3,
    gamma=0.98,
    buffer_size=50_000,
    batch_size=64,
    tau=0.005,
)

#: Table 3: (coverage % mean, std, violations mean, std) over 20 runs, per map and method.
TABLE3: Dict[str, Dict[str, Tuple[float, float, float, float]]] = {
    "map1": {"rrt": (83.2, 4.1, 274, 23), "aco": (87.5, 3.6, 156, 17), "pso": (89.3, 3.2, 188, 19),
             "discrete_sac": (96.6, 2.1, 32, 8)},
    "map2": {"rrt": (72.9, 5.3, 328, 31), "aco": (69.8, 4.9, 243, 22), "pso": (84.4, 3.8, 187, 21),
             "discrete_sac": (92.4, 2.5, 126, 14)},
    "map3": {"rrt": (76.4, 4.7, 284, 26), "aco": (82.2, 4.0, 212, 22), "pso": (81.9, 4.2, 188, 18),
             "discrete_sac": (91.3, 2.8, 114, 12)},
}

#: Table 2: reward weights (psi1, psi2, psi3) -> per map (coverage %, violations), 10 trials each.
TABLE2: Dict[Tuple[float, float, float], Dict[str, Tuple[float, float]]] = {
    (0.5, 0.5, 0.7): {"map1": (92.1, 39), "map2": (88.3, 146), "map3": (87.5, 129)},
    (1.0, 0.3, 0.7): {"map1": (95.8, 58), "map2": (91.2, 168), "map3": (90.6, 175)},
    (1.0, 0.5, 0.5): {"map1": (94.9, 73), "map2": (90.5, 184), "map3": (89.2, 192)},
    (1.0, 0.5, 0.7): {"map1": (96.6, 32), "map2": (92.4, 126), "map3": (91.3, 114)},
    (1.0, 0.7, 0.7): {"map1": (93.2, 29), "map2": (89.1, 115), "map3": (87.8, 102)},
    (1.2, 0.5, 0.7): {"map1": (97.1, 42), "map2": (92.8, 151), "map3": (91.7, 138)},
}

#: Table 5: charger layout -> (coverage %, energy-constraint violation rate %, completion time in minutes).
TABLE5: Dict[str, Tuple[float, float, float]] = {
    "strategic": (94.6, 11.4, 18.5),
    "random": (85.2, 23.7, 22.3),
    "path_constrained": (88.7, 19.2, 20.8),
    "sparse": (82.5, 28.1, 25.4),
}

#: Table 4: hardware -> (training hours, memory GB, inference seconds).
TABLE4: Dict[str, Tuple[float, float, float]] = {
    "NVIDIA RTX 3090": (1.8, 2.5, 120),
    "NVIDIA RTX 3080": (2.5, 2.3, 150),
    "NVIDIA RTX 2080 Ti": (3.7, 2.1, 200),
    "NVIDIA GTX 1080 Ti": (5.3, 1.9, 280),
}


def paper_cell(map_name: str, method: str) -> str:
    """``"coverage ± std / violations ± std"`` as the paper reports it, or ``"—"``."""
    entry = TABLE3.get(map_name, {}).get(method)
    if entry is None:
        return "—"
    cov, cov_std, vio, vio_std = entry
    return f"{cov:.1f} ± {cov_std:.1f} / {vio:.0f} ± {vio_std:.0f}"
