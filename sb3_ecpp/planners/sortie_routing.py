"""
The sorties as a vehicle-routing problem, for fields where the battery binds hard.

Cutting one covering walk into sorties (the tour planner's first method) is right when the battery barely binds;
when a charge allows only a few times the distance to the far cells, the sorties *are* the problem: petals from
the chargers. Here each sortie is a vehicle route of a multi-depot routing problem -- the chargers are depots, the
cells to cover are clients, distances are path distances, and every route starts and ends at its depot within
``L`` moves (a closed route of at most ``L`` moves from a charger is always safe: at every cell the rest of the
route, at least the way home, still fits in the charge). PyVRP's hybrid genetic search solves it. The routes are
then chained into one covering order, and the tour planner's sortie program re-cuts that order (so the charger
visits and the transits between chargers are placed where they cost least) and checks it like any other.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, List, Optional, Sequence, Tuple

import numpy as np

from sb3_ecpp.extras import require

if TYPE_CHECKING:  # pragma: no cover
    from sb3_ecpp.planners.tour import Problem


def solve_sorties(problem: "Problem", time_limit: float, seed: int = 0) -> Optional[List[Tuple[int, List[int]]]]:
    """
    The sorties of ``problem`` as closed routes of at most ``L`` moves from its chargers, found by PyVRP within
    ``time_limit`` seconds (or once the search stops improving).

    :return: ``(charger node, [target nodes in order])`` per route, or None where routing does not apply (the robot
        is not on a charger with a full battery) or PyVRP found no feasible solution
    """
    pyvrp = require("pyvrp", "tour", "routing the tour planner's sorties")
    from pyvrp.stop import MaxRuntime, MultipleCriteria, NoImprovement

    if not problem.is_charger[0] or problem.start_moves or problem.n_targets == 0:
        return None
    chargers = [int(c) for c in problem.charger_nodes]
    targets = list(range(1, problem.n_targets + 1))
    nodes = chargers + targets
    distance = np.ascontiguousarray(problem.distance[np.ix_(nodes, nodes)], dtype=np.int64)
    n_depots = len(chargers)
    data = pyvrp.ProblemData(
        locations=[pyvrp.Location(0, 0) for _ in nodes],
        clients=[pyvrp.Client(location=n_depots + i) for i in range(len(targets))],
        depots=[pyvrp.Depot(location=k) for k in range(n_depots)],
        vehicle_types=[pyvrp.VehicleType(num_available=len(targets), start_depot=k, end_depot=k,
                                         max_distance=int(problem.moves)) for k in range(n_depots)],
        distance_matrices=[distance],
        duration_matrices=[np.zeros_like(distance)],
    )
    stop = MultipleCriteria([MaxRuntime(float(time_limit)), NoImprovement(200_000)])
    result = pyvrp.solve(data, stop=stop, seed=int(seed), display=False)
    if not result.is_feasible():
        return None
    routes = []
    for route in result.best.routes():
        visits = [targets[a.idx] for a in route.schedule() if a.is_client()]
        routes.append((chargers[route.start_depot()], visits))
    return routes


def chain_routes(problem: "Problem", routes: Sequence[Tuple[int, List[int]]]) -> List[int]:
    """
    One covering order (node 0 first) through every route: from where the robot is, the route (either way round)
    whose first cell is nearest, and so on. The sortie program then puts the charger visits back.
    """
    left = [list(visits) for _, visits in routes if visits]
    order, here = [0], 0
    distance = problem.distance
    while left:
        best, best_cost, reverse = 0, None, False
        for i, visits in enumerate(left):
            for flipped in (False, True):
                first = visits[-1] if flipped else visits[0]
                cost = distance[here, first]
                if best_cost is None or cost < best_cost:
                    best, best_cost, reverse = i, cost, flipped
        visits = left.pop(best)
        order += visits[::-1] if reverse else visits
        here = order[-1]
    return order
