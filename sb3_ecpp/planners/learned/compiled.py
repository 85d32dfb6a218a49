"""
The learned planner's walk compiled with numba: every decision of :class:`~sb3_ecpp.planners.learned.choice.TargetChooser`
and the actor's MLP in one machine-code loop.

:meth:`LearnedPlanner._rollout <sb3_ecpp.planners.learned.planner.LearnedPlanner>` makes a walk in Python, one
:meth:`TargetChooser.decide` and one network call per decision; most of a plan's time goes to the interpreter,
not to the arithmetic. :class:`CompiledRollout` makes the same walk -- the same candidates, features, mask, paths
and choices, in the same order -- from flat arrays, so a search can plan many walks in the time one took. The
Python code stays the reference (``LearnedPlanner(compiled=False)``); ``tests/test_learned_walks.py`` checks
that both give the same walks.

Only an actor of linear layers with ReLU or Tanh between them (SB3's MLP on flat observations) is compiled.
The first walk after an install (or a change of this file) compiles the functions; numba caches the machine
code on disk, so later processes load it instead.
"""

from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

import numpy as np
from numba import njit

from sb3_ecpp.planners.learned.choice import CANDIDATE_FEATURES, POCKET_LIMIT, STATE_FEATURES, TargetChooser

_N_CANDIDATE_FEATURES = len(CANDIDATE_FEATURES)
_N_STATE_FEATURES = len(STATE_FEATURES)
#: Activation codes of the compiled MLP, after each linear layer.
_ACTIVATIONS = {"none": 0, "ReLU": 1, "Tanh": 2}
#: An actor as ``(kind, weight (in, out), bias)``: ``("linear", W, b)``, ``("ReLU", None, None)``, ...
Layers = Sequence[Tuple[str, Optional[np.ndarray], Optional[np.ndarray]]]


class CompiledRollout:
    """
    Walks of the target-choice decision on one field, compiled.

    :param chooser: the field's :class:`~sb3_ecpp.planners.learned.choice.TargetChooser` (its tables are read, not copied)
    :param layers: the actor as ``(kind, weight (in, out), bias)`` triples, ``kind`` ``"linear"``, ``"ReLU"`` or
        ``"Tanh"`` (what :func:`~sb3_ecpp.planners.learned.planner.numpy_layers` returns)
    """

    def __init__(self, chooser: TargetChooser, layers: Layers) -> None:
        self.chooser = chooser
        self.neighbours, self.n_neighbours = chooser.neighbour_table, chooser.neighbour_count
        self.diagonals, self.n_diagonals = chooser.diagonal_table, chooser.diagonal_count
        self.around, self.n_around = chooser.around_table, chooser.around_count
        self.home = np.asarray(chooser.home, dtype=np.int64)
        self.is_charger = np.asarray(chooser.is_charger, dtype=np.uint8)
        self.params, self.shapes, self.activations = _flat_mlp(layers)
        self.decisions = 0  # decisions made by all walks so far
        if int(self.shapes[0, 0]) != chooser.observation_size or int(self.shapes[-1, 1]) != chooser.n_actions:
            raise ValueError(f"the network maps {int(self.shapes[0, 0])} inputs to {int(self.shapes[-1, 1])} "
                             f"outputs; the decision has {chooser.observation_size} and {chooser.n_actions}")

    def walk(self, position: int, moves_used: int, covered: np.ndarray, temperature: float = 0.0,
             uniforms: Optional[np.ndarray] = None, trace: Optional[np.ndarray] = None,
             first_allowed: bool = False) -> Tuple[List[int], bool]:
        """
        One walk from flat cell ``position`` (``moves_used`` since the last charge, ``covered`` the flat bool
        grid covered before it): the masked argmax of the logits at each decision (``temperature`` 0), or a draw
        from ``softmax(logits / temperature)`` by inverse CDF with the next of ``uniforms``. ``trace``, a float32
        array of ``(decisions, observation size + K + 1)``, receives each decision's observation and mask (tests).
        ``first_allowed``: take the first allowed action instead, without the network: the nearest candidate, else
        the charger -- the energy-aware greedy planner's walk.

        :return: the flat cells of the walk (``position`` first, ending on a charger) and whether it covers every
            free cell
        """
        chooser = self.chooser
        limit = 20 * chooser.n_free
        if temperature > 0 and (uniforms is None or len(uniforms) < limit):
            raise ValueError(f"sampling needs {limit} uniforms (one per possible decision)")
        draws = np.zeros(1) if uniforms is None else np.asarray(uniforms, dtype=np.float64)
        cells, length, complete, decisions = _walk(
            self.neighbours, self.n_neighbours, self.diagonals, self.n_diagonals, self.around, self.n_around,
            self.home, self.is_charger, chooser.n_cols, chooser.moves, chooser.n_candidates, chooser.n_free,
            np.ascontiguousarray(covered, dtype=np.uint8).ravel(), int(position), int(moves_used),
            self.params, self.shapes, self.activations, float(temperature), draws, limit,
            np.zeros((0, 0), dtype=np.float32) if trace is None else trace, bool(first_allowed))
        self.decisions += int(decisions)
        return cells[:length].tolist(), bool(complete)


_warmed_up = False


def warm_up() -> None:
    """
    Load (or compile) the machine code once per process, on a two-cell field -- the walk's and the sortie
    program's: the first call of a numba function loads its cache from disk (about a second), which must not count
    against a plan's time limit.
    """
    global _warmed_up
    if _warmed_up:
        return
    chooser = TargetChooser(np.ones((1, 2), bool), np.array([[True, False]]), np.array([[0, 1]]), 10, 1)
    size = chooser.observation_size
    rollout = CompiledRollout(chooser, [("linear", np.zeros((size, 2), np.float32), np.zeros(2, np.float32)),
                                        ("ReLU", None, None),
                                        ("linear", np.zeros((2, chooser.n_actions), np.float32),
                                         np.zeros(chooser.n_actions, np.float32))])
    rollout.walk(0, 0, np.zeros(2, bool))
    rollout.walk(0, 0, np.zeros(2, bool), 0.3, np.full(40, 0.5))
    from sb3_ecpp.planners.sorties import Recut, charger_fields_of  # the re-cut every kept walk goes through

    free, chargers = np.ones((1, 2), bool), np.array([[True, False]])
    Recut([(0, 0), (0, 1), (0, 0)], free, chargers, np.zeros((1, 2), bool), 10, 0,
          charger_fields_of(free, chargers)).walk()
    _warmed_up = True


def _flat_mlp(layers: Layers) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The MLP as one float32 vector (each layer's weight as (out, in), then its bias), shapes and activations."""
    chunks, shapes, activations = [], [], []
    for kind, weight, bias in layers:
        if kind == "linear":
            assert weight is not None and bias is not None
            chunks += [np.ascontiguousarray(weight.T, dtype=np.float32).ravel(), bias.astype(np.float32).ravel()]
            shapes.append(weight.shape)
            activations.append(0)
        elif kind in _ACTIVATIONS and activations and activations[-1] == 0:
            activations[-1] = _ACTIVATIONS[kind]
        else:
            raise ValueError(f"cannot compile a layer {kind!r} here (linear layers, each followed by at most one "
                             f"ReLU or Tanh)")
    if not shapes:
        raise ValueError("the network has no linear layer")
    return (np.concatenate(chunks), np.asarray(shapes, dtype=np.int64), np.asarray(activations, dtype=np.int64))


@njit(cache=True, fastmath=True)
def _logits(params, shapes, activations, x):
    """The MLP on one observation (float32; sums reassociated, so the last bits may differ from BLAS's)."""
    offset = 0
    for layer in range(shapes.shape[0]):
        n_in, n_out = shapes[layer, 0], shapes[layer, 1]
        weight = params[offset : offset + n_in * n_out]
        bias = params[offset + n_in * n_out : offset + n_in * n_out + n_out]
        offset += n_in * n_out + n_out
        y = np.empty(n_out, dtype=np.float32)
        for j in range(n_out):
            row = weight[j * n_in : (j + 1) * n_in]
            acc = np.float32(0.0)
            for i in range(n_in):
                acc += row[i] * x[i]
            acc += bias[j]
            if activations[layer] == 1:
                acc = max(acc, np.float32(0.0))
            elif activations[layer] == 2:
                acc = np.float32(np.tanh(acc))
            y[j] = acc
        x = y
    return x


@njit(cache=True)
def _bfs_all(neighbours, n_neighbours, source, dist, queue):
    """``dist``: path distance of every cell from ``source`` (-1 where unreachable)."""
    dist[:] = -1
    dist[source] = 0
    head, tail = 0, 1
    queue[0] = source
    while head < tail:
        cell = queue[head]
        head += 1
        for k in range(n_neighbours[cell]):
            nxt = neighbours[cell, k]
            if dist[nxt] < 0:
                dist[nxt] = dist[cell] + 1
                queue[tail] = nxt
                tail += 1


@njit(cache=True)
def _walk(neighbours, n_neighbours, diagonals, n_diagonals, around, n_around, home, is_charger, n_cols, L, K,
          n_free, covered0, position, moves_used, params, shapes, activations, temperature, uniforms, limit,
          trace, first_allowed):
    """TargetChooser.decide / path and LearnedPlanner._rollout in one loop (see their Python for the rules).
    ``trace``: where to write each decision's observation and mask (rows; none if it has no rows)."""
    n_cells = home.shape[0]
    covered = covered0.copy()
    # per-decision scratch, reset by stamping instead of clearing: cell c is "seen" this decision iff stamp[c] == t
    stamp = np.zeros(n_cells, dtype=np.int64)
    dist = np.zeros(n_cells, dtype=np.int64)
    parent = np.zeros(n_cells, dtype=np.int64)
    queue = np.zeros(n_cells, dtype=np.int64)
    pocket_stamp = np.zeros(n_cells, dtype=np.int64)
    pocket_value = np.zeros(n_cells, dtype=np.int64)
    pocket_seen = np.zeros(n_cells, dtype=np.int64)
    pocket_mark = np.zeros(n_cells, dtype=np.int64)  # cells the current pocket search reached
    far_a = np.zeros(n_cells, dtype=np.int64)
    far_b = np.zeros(n_cells, dtype=np.int64)
    targets = np.zeros(n_cells, dtype=np.int64)
    keys = np.zeros(n_cells, dtype=np.int64)
    path = np.zeros(n_cells, dtype=np.int64)
    observation = np.zeros(K * 13 + 9, dtype=np.float32)
    values = np.zeros(K * 13 + 9, dtype=np.float64)
    mask = np.zeros(K + 1, dtype=np.bool_)
    walk = np.zeros(limit + 2 * n_cells + 2, dtype=np.int64)

    here = position
    covered[here] = 1
    n_covered = 0
    for c in range(n_cells):
        n_covered += covered[c]
    hr, hc = 0, 0
    walk[0] = here
    n_walk = 1
    t = 0
    searches = 0
    decision = 0
    while n_covered < n_free and n_walk < limit:
        t += 1
        # ---- candidates: breadth-first from here, the K nearest uncovered cells whose trip keeps the way home
        budget = L - moves_used
        stamp[here] = t
        dist[here] = 0
        head, tail = 0, 1
        queue[0] = here
        n_targets = 0
        nearest_uncovered = -1
        cutoff = 1 << 60
        while head < tail:
            cell = queue[head]
            head += 1
            d = dist[cell]
            if d > cutoff:
                break
            if covered[cell] == 0 and cell != here:
                if nearest_uncovered < 0:
                    nearest_uncovered = cell
                if d + home[cell] <= budget:
                    targets[n_targets] = cell
                    n_targets += 1
                    if n_targets == K:
                        cutoff = d
            if d + 1 > budget and nearest_uncovered >= 0:
                continue
            for k in range(n_neighbours[cell]):
                nxt = neighbours[cell, k]
                if stamp[nxt] != t:
                    stamp[nxt] = t
                    dist[nxt] = d + 1
                    parent[nxt] = cell
                    queue[tail] = nxt
                    tail += 1
        # nearest first, then by cell index: candidate 0 is greedy's choice
        for i in range(n_targets):
            keys[i] = dist[targets[i]] * n_cells + targets[i]
        order = np.argsort(keys[:n_targets])
        n_kept = min(n_targets, K)
        chosen = np.empty(n_kept, dtype=np.int64)
        for i in range(n_kept):
            chosen[i] = targets[order[i]]
        # ---- where the charger action leads: -1 home, -2 nowhere, else a charger cell
        on_charger = is_charger[here] == 1
        charger_goal = -2
        if not on_charger:
            charger_goal = -1
        elif n_kept == 0 and nearest_uncovered >= 0:
            _bfs_all(neighbours, n_neighbours, nearest_uncovered, far_a, queue)
            _bfs_all(neighbours, n_neighbours, here, far_b, queue)
            best_distance = -1
            for c in range(n_cells):
                if is_charger[c] == 1 and c != here and 0 < far_b[c] <= L and far_a[c] >= 0:
                    if best_distance < 0 or far_a[c] < best_distance:
                        charger_goal, best_distance = c, far_a[c]
        mask[:] = False
        mask[:n_kept] = True
        mask[K] = charger_goal != -2
        if n_kept == 0 and not mask[K]:
            mask[K] = True
            charger_goal = here
        # ---- features, as TargetChooser._features
        Lf = float(L)
        r0, c0 = here // n_cols, here % n_cols
        norm = (hr * hr + hc * hc) ** 0.5
        values[:] = 0.0
        for i in range(n_kept):
            cell = chosen[i]
            d = dist[cell]
            r, c = cell // n_cols, cell % n_cols
            dr, dc = r - r0, c - c0
            straight = 0.0
            if norm != 0.0 and (dr != 0 or dc != 0):
                straight = (dr * hr + dc * hc) / (norm * (dr * dr + dc * dc) ** 0.5)
            open_neighbours = 0
            for k in range(n_neighbours[cell]):
                open_neighbours += 1 - covered[neighbours[cell, k]]
            open_diagonals = 0
            for k in range(n_diagonals[cell]):
                open_diagonals += 1 - covered[diagonals[cell, k]]
            open_around = 0
            for k in range(n_around[cell]):
                open_around += 1 - covered[around[cell, k]]
            # pocket: min(size of the cell's uncovered region, POCKET_LIMIT), one search per region
            if pocket_stamp[cell] != t:
                searches += 1  # marks per search: an earlier one may have stopped inside this cell's region
                pocket_seen[0] = cell
                pocket_mark[cell] = searches
                n_seen, head = 1, 0
                while head < n_seen and n_seen < 32:
                    u = pocket_seen[head]
                    head += 1
                    for k in range(n_neighbours[u]):
                        nxt = neighbours[u, k]
                        if covered[nxt] == 0 and pocket_mark[nxt] != searches:
                            pocket_mark[nxt] = searches
                            pocket_seen[n_seen] = nxt
                            n_seen += 1
                count = min(n_seen, 32)
                for k in range(n_seen):
                    pocket_stamp[pocket_seen[k]] = t
                    pocket_value[pocket_seen[k]] = count
            base = i * 13
            values[base + 0] = d / Lf
            values[base + 1] = home[cell] / Lf
            values[base + 2] = (L - moves_used - d - home[cell]) / Lf
            values[base + 3] = open_neighbours / 4.0
            values[base + 4] = open_diagonals / 4.0
            values[base + 5] = open_around / 24.0
            values[base + 6] = n_neighbours[cell] / 4.0
            values[base + 7] = pocket_value[cell] / 32.0
            values[base + 8] = (home[cell] - home[here]) / Lf
            values[base + 9] = float(is_charger[cell])
            values[base + 10] = dr / Lf
            values[base + 11] = dc / Lf
            values[base + 12] = straight
        base = K * 13
        open_here = 0
        for k in range(n_neighbours[here]):
            open_here += 1 - covered[neighbours[here, k]]
        values[base + 0] = moves_used / Lf
        values[base + 1] = home[here] / Lf
        values[base + 2] = 1.0 - n_covered / n_free
        values[base + 3] = n_kept / K
        values[base + 4] = float(is_charger[here])
        values[base + 5] = min(Lf / 100.0, 1.0)
        values[base + 6] = open_here / 4.0
        values[base + 7] = hr / norm if norm != 0.0 else 0.0
        values[base + 8] = hc / norm if norm != 0.0 else 0.0
        for i in range(values.shape[0]):
            observation[i] = np.float32(values[i])
        if decision < trace.shape[0]:
            trace[decision, : observation.shape[0]] = observation
            for a in range(K + 1):
                trace[decision, observation.shape[0] + a] = np.float32(mask[a])
        # ---- the choice
        action = -1
        if first_allowed:
            for a in range(K + 1):
                if mask[a]:
                    action = a
                    break
        elif temperature <= 0.0:
            logits = _logits(params, shapes, activations, observation)
            best = -np.inf
            for a in range(K + 1):
                if mask[a] and (action < 0 or np.float64(logits[a]) > best):
                    action, best = a, np.float64(logits[a])
        else:
            logits = _logits(params, shapes, activations, observation)
            top, last = -np.inf, 0
            for a in range(K + 1):
                if mask[a]:
                    top = max(top, np.float64(logits[a]) / temperature)
                    last = a
            cumulative = np.zeros(K + 1, dtype=np.float64)
            running = 0.0
            for a in range(K + 1):
                if mask[a]:
                    running += np.exp(np.float64(logits[a]) / temperature - top)
                cumulative[a] = running
            threshold = uniforms[decision] * running
            action = K + 1
            for a in range(K + 1):  # searchsorted(..., side="right")
                if cumulative[a] > threshold:
                    action = a
                    break
            action = min(action, last)
        decision += 1
        # ---- the path there
        n_path = 0
        if action < K:
            cell = chosen[action]
            while cell != here:
                path[n_path] = cell
                n_path += 1
                cell = parent[cell]
            path[:n_path] = path[:n_path][::-1].copy()
        elif charger_goal == -1:
            n_path = _path_home(neighbours, n_neighbours, home, covered, here, path)
        elif charger_goal != here:
            _bfs_all(neighbours, n_neighbours, charger_goal, far_a, queue)
            cell = here
            while cell != charger_goal:
                for k in range(n_neighbours[cell]):
                    nxt = neighbours[cell, k]
                    if far_a[nxt] >= 0 and far_a[nxt] == far_a[cell] - 1:
                        cell = nxt
                        break
                path[n_path] = cell
                n_path += 1
        if n_path == 0:
            break  # on a charger with nothing left in reach
        for k in range(n_path):
            cell = path[k]
            n_covered += 1 - covered[cell]
            covered[cell] = 1
            moves_used = 0 if is_charger[cell] == 1 else moves_used + 1
            walk[n_walk] = cell
            n_walk += 1
        last_cell = path[n_path - 1]
        hr, hc = last_cell // n_cols - here // n_cols, last_cell % n_cols - here % n_cols
        here = last_cell
    n_path = _path_home(neighbours, n_neighbours, home, covered, here, path)
    for k in range(n_path):
        walk[n_walk] = path[k]
        n_walk += 1
    return walk, n_walk, n_covered == n_free, decision


@njit(cache=True)
def _path_home(neighbours, n_neighbours, home, covered, here, path):
    """TargetChooser.path_home: down the return distance, onto an uncovered cell where there is a choice."""
    n_path = 0
    cell = here
    while home[cell] > 0:
        first_down, uncovered_down = -1, -1
        for k in range(n_neighbours[cell]):
            nxt = neighbours[cell, k]
            if home[nxt] == home[cell] - 1:
                if first_down < 0:
                    first_down = nxt
                if uncovered_down < 0 and covered[nxt] == 0:
                    uncovered_down = nxt
        cell = uncovered_down if uncovered_down >= 0 else first_down
        path[n_path] = cell
        n_path += 1
    return n_path


# the compiled loop writes 13 features per candidate, 9 of the state and counts pockets to 32: keep them in step
assert POCKET_LIMIT == 32 and _N_CANDIDATE_FEATURES == 13 and _N_STATE_FEATURES == 9
