"""A trained target-choice policy behind the planners' ``predict()``: it picks the next cells, the path takes it there."""

from __future__ import annotations

import time
from functools import partial
from typing import Any, Callable, List, Optional, Tuple

import numpy as np

from sb3_ecpp.envs.grid import Cell
from sb3_ecpp.planners.learned.choice import TargetChooser, walk_choices
from sb3_ecpp.planners.base import View, WalkPlanner
from sb3_ecpp.planners.sorties import Recut, charger_fields_of
from sb3_ecpp.planners.walks import moves_per_charge, simulate_walk
from sb3_ecpp.pretrained import SHIPPED


class LearnedPlanner(WalkPlanner):
    """
    Act with a policy trained on :class:`~sb3_ecpp.planners.learned.choice.TargetChoice` (see
    :mod:`sb3_ecpp.planners.learned.training`), from the same observations as every planner.

    At the episode start it plans the whole walk: from its view of the field it asks the model, decision
    after decision, for one of the energy-safe candidates (masked) and extends the walk by the shortest path
    there, as the :class:`~sb3_ecpp.planners.learned.choice.TargetChoice` env would; once everything is covered the walk
    goes to the nearest charger. With ``shorten=True`` the walk is then cut into sorties again
    (:func:`~sb3_ecpp.planners.sorties.shorten_walk`): the same cells in the same order, with the charger
    detours where they cost least. With ``samples > 0`` it also plans that many walks choosing at random from
    the policy's distribution sharpened by ``temperature`` (a search guided by the policy) and keeps the
    shortest walk of all; with ``time_limit`` it starts another sampled walk only while one as long as the
    longest so far would still fit in the limit (the first walk is always planned in full). With
    ``greedy_walk=True`` greedy's walk is among them (a fallback, see below). It then follows the walk one move per
    ``predict``. Every choice keeps the reserve, so the planner never breaks it, whatever the
    model does.

    :param model: the trained model (anything with SB3's ``predict(obs, action_masks=...)``), the path of a
        DiscreteSAC ``.zip``, or the name of a shipped policy (``"learned-planner-v1"``, :mod:`sb3_ecpp.pretrained`)
    :param env: the env it acts on (see :class:`~sb3_ecpp.planners.base.Planner`)
    :param n_candidates: ``K`` the model was trained with (default: read from its action space)
    :param deterministic: the first walk takes the most probable choice (False: samples it, with ``predict``)
    :param shorten: re-cut each walk into sorties (False: the policy's own charger detours)
    :param samples: walks sampled besides the first one (needs a DiscreteSAC model: its actor's logits)
    :param temperature: the sampled walks choose with probabilities ``softmax(logits / temperature)``
    :param time_limit: seconds of planning before it stops sampling (None: all ``samples`` walks); loading the
        compiled walk's machine code on a process's first plan is not counted
    :param compiled: make the walks with :mod:`sb3_ecpp.planners.learned.compiled` (numba) where the actor is an MLP on
        flat observations: the same decisions, several times faster (False: in Python, the reference)
    :param greedy_walk: also plan the energy-aware greedy planner's walk (the first candidate at every decision, no
        network) and keep it where it is the shortest: a classical fallback, so that the plan is never longer than
        greedy's walk re-cut; ``last_plan_kept`` says which walk a plan kept (``"first"``, ``"sample"``, ``"greedy"``)
    :param kwargs: the energy parameters, ``seed`` (of the sampled walks) and ``observation_mode`` of the base
        class
    """

    def __init__(self, model: Any, env: Any = None, n_candidates: Optional[int] = None, deterministic: bool = True,
                 shorten: bool = True, samples: int = 0, temperature: float = 0.3,
                 time_limit: Optional[float] = None, compiled: bool = True, greedy_walk: bool = False,
                 **kwargs: Any) -> None:
        super().__init__(env, **kwargs)
        if isinstance(model, str) and model in SHIPPED:
            from sb3_ecpp.pretrained import load

            model = load(model)
        elif isinstance(model, str) or hasattr(model, "__fspath__"):
            from sb3_ecpp.discrete_sac import DiscreteSAC
            from sb3_ecpp.trust import check_model_zip

            check_model_zip(model)  # an SB3 zip is a pickle: load only files you trust (sb3_ecpp.trust)
            model = DiscreteSAC.load(model, device="cpu")
        if not hasattr(model, "predict"):
            raise TypeError(f"model must have SB3's predict(), got {type(model).__name__}")
        n_actions = int(getattr(getattr(model, "action_space", None), "n", 0))
        self.n_candidates = int(n_candidates if n_candidates is not None else n_actions - 1)
        if self.n_candidates < 1 or (n_actions and n_actions != self.n_candidates + 1):
            raise ValueError(f"the model has {n_actions} actions: it was not trained on a TargetChoice env with "
                             f"{self.n_candidates} candidates")
        if int(samples) != samples or samples < 0:
            raise ValueError(f"samples must be a whole number >= 0, got {samples!r}")
        if not (np.isfinite(temperature) and temperature > 0):
            raise ValueError(f"temperature must be a finite number > 0, got {temperature!r}")
        if time_limit is not None and not (np.isfinite(time_limit) and time_limit > 0):
            raise ValueError(f"time_limit must be a finite number of seconds > 0, got {time_limit!r}")
        self.model = model
        self.deterministic = deterministic
        self.shorten = shorten
        self.samples = int(samples)
        self.temperature = float(temperature)
        self.time_limit = None if time_limit is None else float(time_limit)
        self.compiled = bool(compiled)
        self.greedy_walk = bool(greedy_walk)
        self.last_plan_kept = ""
        if self.samples and _logits_function(model) is None:
            raise ValueError(f"samples={samples} needs the actor's logits of a DiscreteSAC model; "
                             f"{type(model).__name__} has none")
        self.decisions = 0
        self.last_plan_time_s = 0.0
        self.last_plan_walks = 0

    def __repr__(self) -> str:
        return (f"LearnedPlanner(n_candidates={self.n_candidates}, deterministic={self.deterministic}, "
                f"shorten={self.shorten}, samples={self.samples}, temperature={self.temperature}, "
                f"time_limit={self.time_limit}, compiled={self.compiled}, greedy_walk={self.greedy_walk})")

    def plan_walk(self, view: View) -> List[Cell]:
        """The shortest of the policy's walks from ``view`` (see the class docstring); its time is
        ``last_plan_time_s``, the walks it planned ``last_plan_walks`` (the time counts planning only, not loading
        numba's machine code on a process's first plan)."""
        if self.compiled:
            from sb3_ecpp.planners.learned.compiled import warm_up

            warm_up()
        begin = time.perf_counter()
        L = moves_per_charge(self.max_energy, self.energy_per_move, self.min_energy)
        chooser = TargetChooser(view.free, view.chargers, view.return_distance, L, self.n_candidates)
        start_moves = self.moves_used(view, L)
        logits = _logits_function(self.model)  # this plan reads the model's weights as they are now
        layers = numpy_layers(self.model) if self.compiled else None
        if layers is not None:
            from sb3_ecpp.planners.learned.compiled import CompiledRollout

            compiled = CompiledRollout(chooser, layers)
            here = view.position[0] * chooser.n_cols + view.position[1]
            n_uniforms = 20 * chooser.n_free  # one per decision a walk may make

            def compiled_walk(temperature: float, first_allowed: bool = False) -> Callable[[], Tuple[List[Cell], bool]]:
                def walk() -> Tuple[List[Cell], bool]:
                    uniforms = self.rng.random(n_uniforms) if temperature > 0 else None
                    before = compiled.decisions
                    cells, complete = compiled.walk(here, start_moves, view.covered, temperature, uniforms,
                                                    first_allowed=first_allowed)
                    self.decisions += compiled.decisions - before
                    return [divmod(cell, chooser.n_cols) for cell in cells], complete
                return walk

            first = (compiled_walk(0.0) if self.deterministic
                     else partial(self._rollout, view, chooser, start_moves, self._first_choice(logits)))
            greedy = compiled_walk(0.0, first_allowed=True)
            sampled = [compiled_walk(self.temperature)] * self.samples
        else:
            first = partial(self._rollout, view, chooser, start_moves, self._first_choice(logits))
            greedy = partial(self._rollout, view, chooser, start_moves, lambda _, mask: int(np.flatnonzero(mask)[0]))
            sampled = [partial(self._rollout, view, chooser, start_moves, self._sampled_choice(logits))] * self.samples
        # the greedy walk right after the first: it is cheap, and a time limit must not leave it out
        rollouts = [("first", first)] + [("greedy", greedy)] * self.greedy_walk + [("sample", r) for r in sampled]
        fields = charger_fields_of(view.free, view.chargers) if self.shorten else None
        best: Optional[Tuple[bool, int, Any, str]] = None  # (complete, -moves, the walk or its Recut, its kind)
        walks, longest = 0, 0.0
        for kind, rollout in rollouts:
            started = time.perf_counter()
            if kind == "sample" and self.time_limit is not None and started - begin + longest > self.time_limit:
                break  # the next walk might take as long as the longest so far: it would not fit
            walk, complete = rollout()
            candidate: Any = walk
            moves = len(walk) - 1
            if self.shorten and complete:  # only the walk kept is laid out and checked, below
                candidate = Recut(walk, view.free, view.chargers, view.covered, L, start_moves, fields)
                moves = candidate.length
            # a complete walk before any incomplete one, then the shorter
            if best is None or (complete, -moves) > best[:2]:
                best = (complete, -moves, candidate, kind)
            walks, longest = walks + 1, max(longest, time.perf_counter() - started)
        assert best is not None
        chosen: List[Cell] = best[2].walk() if isinstance(best[2], Recut) else best[2]
        if isinstance(best[2], Recut):
            check = simulate_walk(chosen, view.free, view.chargers, view.covered, L, start_moves)
            if check["violations"] or not (check["complete"] and check["ends_on_charger"] and check["adjacent"]):
                raise RuntimeError(f"the re-cut walk failed its check {check}: a bug in sb3_ecpp.planners.sorties")
        self.last_plan_time_s = time.perf_counter() - begin
        self.last_plan_walks = walks
        self.last_plan_kept = best[3]
        return chosen

    def _rollout(self, view: View, chooser: TargetChooser, moves_used: int,
                 choose: Callable[[np.ndarray, np.ndarray], int]) -> Tuple[List[Cell], bool]:
        """One walk of choices, as the TargetChoice env makes it; and whether it covers every free cell."""
        here = view.position[0] * chooser.n_cols + view.position[1]
        walk, complete, decisions = walk_choices(chooser, here, moves_used, view.covered, choose)
        self.decisions += decisions
        return [divmod(cell, chooser.n_cols) for cell in walk.cells], complete

    def _first_choice(self, logits: Optional[Callable[[np.ndarray], np.ndarray]]) -> Callable[[np.ndarray, np.ndarray], int]:
        """The first walk's choice: the masked argmax of the actor's logits (the same choice as a deterministic
        ``predict``, without its per-call checks and mode switches, which cost more than the network on one
        observation), or the model's ``predict``."""
        if self.deterministic and logits is not None:
            return lambda observation, mask: int(np.argmax(np.where(mask, logits(observation), -np.inf)))

        def predict(observation: np.ndarray, mask: np.ndarray) -> int:
            action, _ = self.model.predict(observation[None], deterministic=self.deterministic,
                                           action_masks=mask[None])
            return int(np.asarray(action).reshape(-1)[0])

        return predict

    def _sampled_choice(self, logits: Optional[Callable[[np.ndarray], np.ndarray]]) -> Callable[[np.ndarray, np.ndarray], int]:
        assert logits is not None  # the constructor refused samples without logits
        return sampled_choice(logits, self.rng, self.temperature)


def sampled_choice(logits: Callable[[np.ndarray], np.ndarray], rng: np.random.Generator,
                   temperature: float) -> Callable[[np.ndarray, np.ndarray], int]:
    """``choose(observation, mask)``: an allowed action drawn from ``softmax(logits(observation) / temperature)``
    over the ``mask`` (a boolean array), with ``rng``: how the search's sampled walks choose."""

    def sample(observation: np.ndarray, mask: np.ndarray) -> int:
        scaled = np.where(mask, logits(observation) / temperature, -np.inf)
        cumulative = np.cumsum(np.exp(scaled - scaled.max()))
        # inverse-CDF draw: Generator.choice(p=...) checks p at a cost several times the network's
        return min(int(np.searchsorted(cumulative, rng.random() * cumulative[-1], side="right")),
                   int(np.flatnonzero(mask)[-1]))

    return sample


def numpy_layers(model: Any) -> Optional[List[Tuple[str, Optional[np.ndarray], Optional[np.ndarray]]]]:
    """
    A DiscreteSAC actor that is an MLP on flat observations (SB3's ``FlattenExtractor``, linear layers and ReLU /
    Tanh, on the CPU) as ``(kind, weight (in, out), bias)`` views of its weights, in evaluation mode; None for any
    other model.
    """
    policy = getattr(model, "policy", None)
    actor = getattr(policy, "actor", None)
    if actor is None or not hasattr(actor, "logits"):
        return None
    import torch as th
    from gymnasium import spaces
    from stable_baselines3.common.preprocessing import is_image_space
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy.set_training_mode(False)
    layers = list(getattr(actor, "logits_net", []))
    found: List[Tuple[str, Optional[np.ndarray], Optional[np.ndarray]]] = []
    for layer in layers:
        if isinstance(layer, th.nn.Linear) and layer.weight.device.type == "cpu":
            found.append(("linear", layer.weight.detach().numpy().T, layer.bias.detach().numpy()))
        elif isinstance(layer, (th.nn.ReLU, th.nn.Tanh)):
            found.append((type(layer).__name__, None, None))
        else:
            return None
    flat_floats = isinstance(policy.observation_space, spaces.Box) and not is_image_space(policy.observation_space)
    if not (flat_floats and isinstance(actor.features_extractor, FlattenExtractor) and found):
        return None
    return found


def _logits_function(model: Any) -> Optional[Callable[[np.ndarray], np.ndarray]]:
    """
    ``logits(observation)`` of a DiscreteSAC actor, in evaluation mode; None for another model. An MLP actor on
    flat observations (:func:`numpy_layers`) is computed with numpy on views of its weights: one observation at a
    time, torch's per-module calls cost several times the arithmetic.
    """
    policy = getattr(model, "policy", None)
    actor = getattr(policy, "actor", None)
    if actor is None or not hasattr(actor, "logits"):
        return None
    import torch as th

    policy.set_training_mode(False)
    found = numpy_layers(model)
    if found is not None:
        def numpy_logits(observation: np.ndarray) -> np.ndarray:
            x = np.asarray(observation, dtype=np.float32).reshape(-1)
            for kind, weight, bias in found:
                x = x @ weight + bias if kind == "linear" else (np.maximum(x, 0.0) if kind == "ReLU" else np.tanh(x))
            return x.astype(np.float64)

        return numpy_logits
    device = policy.device  # read once: the property walks the parameters

    def logits(observation: np.ndarray) -> np.ndarray:
        with th.no_grad():
            return actor.logits(th.as_tensor(observation[None], device=device))[0].cpu().numpy().astype(np.float64)

    return logits
