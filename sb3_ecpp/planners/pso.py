"""Particle swarm optimisation of the visit order, adapted to coverage."""

from __future__ import annotations

from typing import List

import numpy as np

from sb3_ecpp.planners.base import View
from sb3_ecpp.planners.visit_order import OrderPlanner, nearest_neighbour_order
from sb3_ecpp.envs.grid import Cell


class PSOPlanner(OrderPlanner):
    """
    Particle swarm optimisation over the order in which the uncovered cells are visited.

    Adaptation to coverage: each particle is a vector of random keys, one per uncovered cell; sorting the
    keys gives a visit order (the random-key encoding of Bean, *Genetic algorithms and random keys for
    sequencing and optimization*, ORSA J. Computing 1994, used for PSO by Tasgetiren et al., 2004). The
    fitness is the length of the walk that visits the cells in that order by shortest paths, plus, when
    ``energy_aware``, the recharge detours needed to keep the reserve (an energy-infeasible order pays for
    its extra trips). The swarm follows the standard velocity update (Kennedy & Eberhart, *Particle swarm
    optimization*, ICNN 1995) with inertia ``inertia`` and coefficients ``cognitive``, ``social``. One
    particle starts from the nearest-neighbour order, the others at random, so the swarm cannot end worse
    than that heuristic. The robot then follows the best order found.

    :param n_particles: swarm size
    :param n_iterations: iterations of the swarm
    :param inertia: inertia weight w
    :param cognitive: pull toward the particle's own best (c1)
    :param social: pull toward the swarm's best (c2)
    See :class:`~sb3_ecpp.planners.base.Planner` for the other parameters.
    """

    def __init__(self, *args, n_particles: int = 20, n_iterations: int = 40, inertia: float = 0.7,
                 cognitive: float = 1.5, social: float = 1.5, **kwargs):
        super().__init__(*args, **kwargs)
        self.n_particles = n_particles
        self.n_iterations = n_iterations
        self.inertia = inertia
        self.cognitive = cognitive
        self.social = social

    def plan_order(self, view: View, cells: List[Cell]) -> List[Cell]:
        tables = self.leg_tables(view, cells)
        n = len(cells)
        keys = self.rng.random((self.n_particles, n))
        seed_order = nearest_neighbour_order(tables[0], tables[1])
        keys[0, seed_order] = np.linspace(0.0, 1.0, n)  # keys whose sort is the nearest-neighbour order
        velocity = np.zeros_like(keys)
        fitness = np.array([self.cost(np.argsort(k), tables, view) for k in keys])
        best_keys, best_fitness = keys.copy(), fitness.copy()
        leader = int(np.argmin(best_fitness))
        for _ in range(self.n_iterations):
            r1, r2 = self.rng.random(keys.shape), self.rng.random(keys.shape)
            velocity = (self.inertia * velocity + self.cognitive * r1 * (best_keys - keys)
                        + self.social * r2 * (best_keys[leader] - keys))
            keys = keys + velocity
            fitness = np.array([self.cost(np.argsort(k), tables, view) for k in keys])
            improved = fitness < best_fitness
            best_keys[improved], best_fitness[improved] = keys[improved], fitness[improved]
            leader = int(np.argmin(best_fitness))
        return [cells[i] for i in np.argsort(best_keys[leader])]
