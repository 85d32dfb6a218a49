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


def charger_sequence(charger_distance: np.ndarray, moves: int, first: int = 0) -> List[int]:
    """The chargers (indices into ``charger_distance``) in the order the walk visits them: from ``first``, each time
    the nearest one not yet visited that one charge of ``moves`` reaches."""
    order, left = [first], [c for c in range(len(charger_distance)) if c != first]
    while left:
        here = order[-1]
        reachable = [c for c in left if charger_distance[here, c] <= moves]
        if not reachable:
            break
        nxt = min(reachable, key=lambda c: charger_distance[here, c])
        order.append(nxt)
        left.remove(nxt)
    return order


#: One sortie of :func:`route_sorties`: (start charger, end charger, [clients in order]), all as indices.
Route = Tuple[int, int, List[int]]

#: The late-acceptance history of PyVRP's iterated local search for the tour planner's cell routing, per second of
#: its budget, and its bounds: a candidate is accepted when it is no worse than the current solution of this many
#: iterations ago. A short history converges sooner and then stalls; a long one (PyVRP's default, 300) accepts more
#: worse solutions and finds better routes only given the time (``benchmarks/results/sortie_routing_search.md``).
HISTORY_PER_SECOND = 10.0
HISTORY_BOUNDS = (30, 300)


def history_for(seconds: float) -> int:
    """The late-acceptance history for a routing search of ``seconds`` (see :data:`HISTORY_PER_SECOND`)."""
    low, high = HISTORY_BOUNDS
    return int(min(max(round(HISTORY_PER_SECOND * seconds), low), high))


def route_sorties(distance: np.ndarray, n_chargers: int, moves: int, time_limit: float, seed: int = 0,
                  links: bool = True, first: int = 0, groups: Optional[Sequence[Sequence[int]]] = None,
                  penalty: Optional[np.ndarray] = None,
                  initial: Optional[Sequence[Route]] = None,
                  max_iterations: Optional[int] = None,
                  history_length: Optional[int] = None,
                  neighbours: Optional[int] = None) -> Optional[List[Route]]:
    """
    Sorties as routes of at most ``moves`` from a charger to a charger, found by PyVRP within ``time_limit`` seconds
    (or once the search stops improving): closed routes at every charger and, with ``links``, one route from each
    charger of :func:`charger_sequence` (from charger ``first``, the robot's) to the next, so that moving on to the next
    charger covers cells too (each link vehicle must serve a dummy client that is a copy of its start and that no
    other vehicle can reach, so the link is always driven).

    :param distance: (n, n) moves from node to node, not necessarily symmetric; nodes ``0 .. n_chargers - 1`` are
        the chargers, the others the clients
    :param groups: lists of clients (indices counted from the first client) of which exactly one is served
        (e.g. one lane piece driven either way); every client not in a group is served
    :param penalty: (n, n) extra cost of going from node to node, counted in the objective but not in the
        ``moves`` limit (e.g. turns)
    :param initial: closed routes to start the search from (e.g. a walk the caller has, split into sorties); the
        search starts from random solutions as well
    :param max_iterations: stop after this many iterations too (a search that does not depend on the machine's
        speed, e.g. in tests)
    :param history_length: the late-acceptance history of the search (None: PyVRP's default; the tour planner
        takes :func:`history_for` its budget)
    :param neighbours: the granular neighbourhood of the search: the moves tried from a client go to its this many
        nearest clients (None: PyVRP's default, 50, which the tour planner keeps)
    :return: the routes, clients counted from the first client, or None where PyVRP found no feasible solution
    """
    pyvrp = require("pyvrp", "tour", "routing sorties")
    from pyvrp.stop import MaxIterations, MaxRuntime, MultipleCriteria, NoImprovement

    n_clients = len(distance) - n_chargers
    charger_distance = distance[:n_chargers, :n_chargers]
    sequence = charger_sequence(charger_distance, moves, first) if links else [first]
    legs = list(zip(sequence[:-1], sequence[1:]))
    nodes = list(range(len(distance))) + [a for a, _ in legs]  # the dummies are copies of their link's start
    base = np.ascontiguousarray(distance[np.ix_(nodes, nodes)], dtype=np.int64)
    n_real = len(distance)
    matrices = []
    for profile in range(len(legs) + 1):  # profile 0: the closed sorties; profile k: link k - 1 alone
        matrix = base.copy()
        for j in range(len(legs)):
            if j + 1 != profile:
                matrix[n_real + j, :] = _NEVER
                matrix[:, n_real + j] = _NEVER
                matrix[n_real + j, n_real + j] = 0
        matrices.append(matrix)
    extra = (np.zeros_like(base) if penalty is None
             else np.ascontiguousarray(penalty[np.ix_(nodes, nodes)], dtype=np.int64))
    vehicle_types = [pyvrp.VehicleType(num_available=max(n_clients, 1), start_depot=k, end_depot=k,
                                       max_distance=int(moves), unit_duration_cost=int(penalty is not None),
                                       profile=0) for k in range(n_chargers)]
    vehicle_types += [pyvrp.VehicleType(num_available=1, start_depot=a, end_depot=b, max_distance=int(moves),
                                        unit_duration_cost=int(penalty is not None), profile=j + 1)
                      for j, (a, b) in enumerate(legs)]
    group_of = {client: g for g, members in enumerate(groups or []) for client in members}
    clients = [pyvrp.Client(location=n_chargers + i, required=i not in group_of, group=group_of.get(i))
               for i in range(n_clients)]
    clients += [pyvrp.Client(location=n_real + j) for j in range(len(legs))]
    data = pyvrp.ProblemData(
        locations=[pyvrp.Location(0, 0) for _ in nodes],
        clients=clients,
        depots=[pyvrp.Depot(location=k) for k in range(n_chargers)],
        vehicle_types=vehicle_types,
        distance_matrices=matrices,
        duration_matrices=[extra for _ in matrices],
        groups=[pyvrp.ClientGroup(list(members)) for members in (groups or [])],
    )
    criteria = [MaxRuntime(float(time_limit)), NoImprovement(200_000)]
    stop = MultipleCriteria(criteria + ([MaxIterations(int(max_iterations))] if max_iterations else []))
    start = None
    if initial is not None:
        routes = [pyvrp.Route(data, list(visits), a) for a, b, visits in initial if visits]
        routes += [pyvrp.Route(data, [n_clients + j], n_chargers + j) for j in range(len(legs))]
        start = pyvrp.Solution(data, routes)
    settings = {}
    if history_length is not None:
        settings["ils"] = pyvrp.IteratedLocalSearchParams(history_length=int(history_length))
    if neighbours is not None:
        from pyvrp.search import NeighbourhoodParams

        settings["neighbourhood"] = NeighbourhoodParams(num_neighbours=int(neighbours))
    params = pyvrp.SolveParams(**settings)
    result = pyvrp.solve(data, stop=stop, seed=int(seed), display=False, initial_solution=start, params=params,
                         collect_stats=False)
    if not result.is_feasible():
        return None
    return [(route.start_depot(), route.end_depot(),
             [a.idx for a in route.schedule() if a.is_client() and a.idx < n_clients])
            for route in result.best.routes()]


def savings_routes(distance: np.ndarray, n_chargers: int, moves: int, neighbours: int = 40) -> List[Route]:
    """
    Closed routes of at most ``moves`` by Clarke and Wright's savings: every client starts as a route of its own at
    its nearest charger; then, in the order of the savings ``d(k, i) + d(j, k) - d(i, j)``, two routes of the same
    charger ``k`` that end in ``i`` and ``j`` are joined there when the joined route fits in ``moves``. A fast start
    for the routing search: on grid fields it is far shorter than a covering walk split into closed routes.

    :param distance: (n, n) symmetric moves between nodes, the chargers first (as for :func:`route_sorties`); every
        client within ``moves / 2`` of a charger
    :param neighbours: the savings of each client with its this many nearest clients are considered
    :return: ``(charger, charger, [clients])`` routes, clients counted from the first client
    """
    n = len(distance) - n_chargers
    if n == 0:
        return []
    out = distance[:n_chargers, n_chargers:]
    charger = out.argmin(axis=0)
    home = out[charger, np.arange(n)].astype(np.int64)
    between = distance[n_chargers:, n_chargers:].astype(np.int64)
    k = min(neighbours, n - 1)
    if k > 0:
        near = np.argpartition(between + np.eye(n, dtype=np.int64) * _NEVER, k - 1, axis=1)[:, :k]
        first, second = np.repeat(np.arange(n), k), near.ravel()
        keep = (first < second) & (charger[first] == charger[second])
        first, second = first[keep], second[keep]
    else:
        first = second = np.zeros(0, dtype=np.int64)
    saving = home[first] + home[second] - between[first, second]
    keep = saving > 0
    first, second, saving = first[keep], second[keep], saving[keep]
    route_of = list(range(n))
    routes = {r: [r] for r in range(n)}
    length = {r: 2 * int(home[r]) for r in range(n)}
    for t in np.argsort(-saving, kind="stable").tolist():
        i, j, gain = int(first[t]), int(second[t]), int(saving[t])
        a, b = route_of[i], route_of[j]
        if a == b or length[a] + length[b] - gain > moves:
            continue
        joined, other = routes[a], routes[b]
        if i not in (joined[0], joined[-1]) or j not in (other[0], other[-1]):
            continue  # only the ends of two routes can be joined
        if joined[-1] != i:
            joined.reverse()
        if other[0] != j:
            other.reverse()
        joined.extend(other)
        length[a] += length.pop(b) - gain
        for client in other:
            route_of[client] = a
        del routes[b]
    return [(int(charger[r[0]]), int(charger[r[0]]), r) for r in routes.values()]


def routes_length(routes: Sequence[Route], distance: np.ndarray, n_chargers: int) -> int:
    """Moves of all ``routes`` together (clients counted from the first client, as :func:`route_sorties` gives)."""
    total = 0
    for start, end, visits in routes:
        nodes = [start] + [n_chargers + c for c in visits] + [end]
        total += int(distance[nodes[:-1], nodes[1:]].sum())
    return total


def split_into_closed_routes(sequence: Sequence[int], distance: np.ndarray, n_chargers: int,
                             moves: int) -> List[Tuple[int, int, List[int]]]:
    """
    The fewest-moves split of a sequence of clients into closed routes of at most ``moves``, each at the charger
    that serves its stretch best (a dynamic program over where the routes end).

    :param distance: (n, n) moves between nodes, the chargers first (as for :func:`route_sorties`)
    :return: ``(charger, charger, [clients])`` routes, clients counted from the first client; a client no route
        reaches is left out (the search will place it)
    """
    nodes = np.asarray([n_chargers + t for t in sequence], dtype=np.int64)
    n = len(nodes)
    skip = 10 * moves  # leaving a client out costs more than any route
    best = np.full(n + 1, np.iinfo(np.int64).max // 4, dtype=np.int64)
    best[0] = 0
    came_from = np.full(n + 1, -1, dtype=np.int64)
    came_charger = np.full(n + 1, -1, dtype=np.int64)
    out = distance[:n_chargers][:, nodes].astype(np.int64)  # (chargers, clients): charger to client
    back = distance[nodes][:, :n_chargers].astype(np.int64)  # (clients, chargers): client to charger
    nearest_out = out.min(axis=0)
    # inner(i, j) = prefix[j] - prefix[i]: the moves from client i to client j along the sequence
    prefix = np.concatenate([[0], np.cumsum(distance[nodes[:-1], nodes[1:]].astype(np.int64))]) if n else np.zeros(1)
    for i in range(n):
        if best[i] + skip < best[i + 1]:
            best[i + 1], came_from[i + 1], came_charger[i + 1] = best[i] + skip, i, -1
        # the routes from client i end at a client j whose stretch still fits after the nearest charger's way out
        last = int(np.searchsorted(prefix, prefix[i] + moves - nearest_out[i], side="right"))
        ends = np.arange(i, min(last, n))
        if len(ends) == 0:
            continue
        total = out[:, i][:, None] + (prefix[ends] - prefix[i])[None, :] + back[ends].T  # (chargers, ends)
        charger = np.argmin(total, axis=0)
        length = total[charger, np.arange(len(ends))]
        candidate = best[i] + length
        better = (length <= moves) & (candidate < best[ends + 1])
        best[ends[better] + 1] = candidate[better]
        came_from[ends[better] + 1] = i
        came_charger[ends[better] + 1] = charger[better]
    routes = []
    j = n
    while j > 0:
        i, charger = int(came_from[j]), int(came_charger[j])
        if charger >= 0:
            routes.append((charger, charger, list(sequence[i:j])))
        j = i
    return routes[::-1]


#: Where :func:`solve_sorties` may start its search: chosen by :data:`SAVINGS_MARGIN`, the covering order's closed
#: split, or Clarke and Wright's savings routes.
STARTS = ("auto", "order", "savings")
#: ``start="auto"`` starts from the savings routes where they are at most this share of the covering order's split,
#: else from the split. Where the battery binds hard the savings are far shorter and the search from them ends
#: shorter too; where the two are close the split's fewer routes end shorter (``benchmarks/README.md``, "Sortie
#: routing").
SAVINGS_MARGIN = 0.9


def solve_sorties(problem: "Problem", time_limit: float, seed: int = 0, links: bool = True,
                  start_from: Optional[Sequence[int]] = None,
                  start: str = "auto") -> Optional[List[Tuple[int, int, List[int]]]]:
    """
    :func:`route_sorties` on the tour planner's problem: the chargers are depots, the cells to cover clients.

    :param start_from: a covering order (nodes) whose fewest-moves split into closed routes the search may start
        from
    :param start: one of :data:`STARTS`: ``"auto"`` starts from :func:`savings_routes` where they are at most
        :data:`SAVINGS_MARGIN` of that split's moves, else from the split; ``"order"`` from the split (the savings
        without ``start_from``); ``"savings"`` from the savings routes

    :return: ``(start charger node, end charger node, [target nodes in order])`` per route, or None where routing
        does not apply (the robot is not on a charger with a full battery) or PyVRP found no feasible solution
    """
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}, got {start!r}")
    if not problem.is_charger[0] or problem.start_moves or problem.n_targets == 0:
        return None
    chargers = [int(c) for c in problem.charger_nodes]
    targets = list(range(1, problem.n_targets + 1))
    nodes = chargers + targets
    distance = problem.distance[np.ix_(nodes, nodes)]
    initial = savings_routes(distance, len(chargers), int(problem.moves))
    if start_from is not None and start != "savings":
        client_of = {node: i for i, node in enumerate(targets)}
        sequence = [client_of[node] for node in start_from if node in client_of]
        split = split_into_closed_routes(sequence, distance, len(chargers), int(problem.moves))
        served = sum(len(visits) for _, _, visits in split)
        if served == len(targets) and (start == "order" or routes_length(initial, distance, len(chargers))
                                       > SAVINGS_MARGIN * routes_length(split, distance, len(chargers))):
            initial = split
    routes = route_sorties(distance, len(chargers), int(problem.moves), time_limit, seed, links,
                           first=chargers.index(0), initial=initial,
                           history_length=history_for(time_limit))
    if routes is None:
        return None
    return [(chargers[a], chargers[b], [targets[i] for i in visits]) for a, b, visits in routes]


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
