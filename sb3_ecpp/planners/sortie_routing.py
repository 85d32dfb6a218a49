"""
The sorties as a vehicle-routing problem, for fields where the battery binds hard.

Cutting one covering walk into sorties (the tour planner's first method) is right when the battery barely binds;
when a charge allows only a few times the distance to the far cells, the sorties *are* the problem: petals from
the chargers. Here each sortie is a vehicle route of a multi-depot routing problem -- the chargers are depots, the
cells to cover are clients, distances are path distances, and every route is at most ``L`` moves from a charger to
a charger (such a route is always safe: at every cell the rest of the route, at least the way to a charger, still
fits in the charge). Most routes are closed sorties at one charger; one link route leads from each charger of the
walk's charger sequence to the next, so that moving on covers cells instead of driving over covered ground. PyVRP's
hybrid genetic search solves it. The routes are then chained into one covering order, and the tour planner's sortie
program re-cuts that order (so the charger visits and the transits between chargers are placed where they cost
least) and checks it like any other.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, List, Optional, Sequence, Tuple

import numpy as np

from sb3_ecpp.extras import require

if TYPE_CHECKING:  # pragma: no cover
    from sb3_ecpp.planners.tour import Problem


#: Distance standing for "never": keeps a vehicle off a client that is not its own.
_NEVER = 10**7


def charger_sequence(problem: "Problem") -> List[int]:
    """The chargers in the order the walk visits them: from the robot's, each time the nearest one not yet visited
    that one charge reaches."""
    chargers = [int(c) for c in problem.charger_nodes]
    order, left = [0], [c for c in chargers if c != 0]
    while left:
        here = order[-1]
        reachable = [c for c in left if problem.distance[here, c] <= problem.moves]
        if not reachable:
            break
        nxt = min(reachable, key=lambda c: problem.distance[here, c])
        order.append(nxt)
        left.remove(nxt)
    return order


def solve_sorties(problem: "Problem", time_limit: float, seed: int = 0,
                  links: bool = True) -> Optional[List[Tuple[int, int, List[int]]]]:
    """
    The sorties of ``problem`` as routes of at most ``L`` moves, found by PyVRP within ``time_limit`` seconds (or
    once the search stops improving): closed routes at every charger and, with ``links``, one route from each
    charger of :func:`charger_sequence` to the next, so that moving on to the next charger covers cells too (each
    link vehicle must serve a dummy client that is a copy of its start and that no other vehicle can reach, so the
    link is always driven).

    :return: ``(start charger node, end charger node, [target nodes in order])`` per route, or None where routing
        does not apply (the robot is not on a charger with a full battery) or PyVRP found no feasible solution
    """
    pyvrp = require("pyvrp", "tour", "routing the tour planner's sorties")
    from pyvrp.stop import MaxRuntime, MultipleCriteria, NoImprovement

    if not problem.is_charger[0] or problem.start_moves or problem.n_targets == 0:
        return None
    chargers = [int(c) for c in problem.charger_nodes]
    depot_of = {node: k for k, node in enumerate(chargers)}
    targets = list(range(1, problem.n_targets + 1))
    sequence = charger_sequence(problem) if links else [0]
    legs = list(zip(sequence[:-1], sequence[1:]))
    nodes = chargers + targets + [a for a, _ in legs]  # the dummies are copies of their link's start
    base = np.ascontiguousarray(problem.distance[np.ix_(nodes, nodes)], dtype=np.int64)
    n_depots, n_real = len(chargers), len(chargers) + len(targets)
    matrices = []
    for profile in range(len(legs) + 1):  # profile 0: the closed sorties; profile k: link k - 1 alone
        matrix = base.copy()
        for j in range(len(legs)):
            if j + 1 != profile:
                matrix[n_real + j, :] = _NEVER
                matrix[:, n_real + j] = _NEVER
                matrix[n_real + j, n_real + j] = 0
        matrices.append(matrix)
    vehicle_types = [pyvrp.VehicleType(num_available=len(targets), start_depot=k, end_depot=k,
                                       max_distance=int(problem.moves), profile=0) for k in range(n_depots)]
    vehicle_types += [pyvrp.VehicleType(num_available=1, start_depot=depot_of[a], end_depot=depot_of[b],
                                        max_distance=int(problem.moves), profile=j + 1)
                      for j, (a, b) in enumerate(legs)]
    data = pyvrp.ProblemData(
        locations=[pyvrp.Location(0, 0) for _ in nodes],
        clients=[pyvrp.Client(location=n_depots + i) for i in range(len(nodes) - n_depots)],
        depots=[pyvrp.Depot(location=k) for k in range(n_depots)],
        vehicle_types=vehicle_types,
        distance_matrices=matrices,
        duration_matrices=[np.zeros_like(base) for _ in matrices],
    )
    stop = MultipleCriteria([MaxRuntime(float(time_limit)), NoImprovement(200_000)])
    result = pyvrp.solve(data, stop=stop, seed=int(seed), display=False)
    if not result.is_feasible():
        return None
    routes = []
    for route in result.best.routes():
        visits = [targets[a.idx] for a in route.schedule() if a.is_client() and a.idx < len(targets)]
        routes.append((chargers[route.start_depot()], chargers[route.end_depot()], visits))
    return routes


def chain_routes(problem: "Problem", routes: Sequence[Tuple[int, int, List[int]]]) -> List[int]:
    """
    One covering order (node 0 first) through every route: at each charger of the sequence its closed routes (the
    nearest next, either way round), then the link to the next charger, and so on; the sortie program then puts the
    charger visits back.
    """
    distance = problem.distance
    closed = {}
    links = {}
    for start, end, visits in routes:
        if start == end:
            if visits:
                closed.setdefault(start, []).append(list(visits))
        else:
            links[start] = (end, list(visits))
    order, here, charger = [0], 0, 0
    visited = set()
    while charger is not None and charger not in visited:
        visited.add(charger)
        left = closed.pop(charger, [])
        while left:
            best, best_cost, reverse = 0, None, False
            for i, visits in enumerate(left):
                for flipped in (False, True):
                    cost = distance[here, visits[-1] if flipped else visits[0]]
                    if best_cost is None or cost < best_cost:
                        best, best_cost, reverse = i, cost, flipped
            visits = left.pop(best)
            order += visits[::-1] if reverse else visits
            here = order[-1]
        nxt = links.get(charger)
        if nxt is None:
            break
        order += nxt[1]
        here = order[-1] if nxt[1] else here
        charger = nxt[0]
    for visits_list in closed.values():  # chargers off the sequence (none when every charger is linked)
        for visits in visits_list:
            order += visits
    return order
