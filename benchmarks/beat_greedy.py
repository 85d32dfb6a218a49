"""Does the learned planner beat the greedy planner where the battery binds? Every method on the same unseen fields.

Methods: the learned planner (DiscreteSAC choosing the next cell, `sb3_ecpp.planners.learned.training`, its walk re-cut
into sorties by `sb3_ecpp.planners.sorties`), the greedy planner, the tour planner's fast and quality settings, and
the previous random-map DiscreteSAC recipe (egocentric window, moves; trained here with
`benchmarks/generalization.py`'s recipe unless --previous points at a run). Two rows of the ablation beside them:
`learned_own_sorties` (the policy's walk as it chose its charger detours) and `greedy_resplit` (greedy's walk re-cut
the same way: what the re-cut alone gives). `learned_search` plans 1 + 7 walks (the 7 sampling the policy at
temperature 0.3) and keeps the shortest; `learned_search_uniform` is the same search with uniform samples (the
control: what the policy adds to the search), on the 15x15 fields. `learned_budget` is the same search given 1/10 of
the fast tour's planning time on that field (`LearnedPlanner(time_limit=...)`, up to 1 + 255 walks: it samples while
another walk fits; the first walk is always planned): the learned planner at the time target. On 100x100 fields,
where the tour does not run, it gets greedy's planning time instead. `learned_budget_greedy` adds greedy's walk to
that search (`LearnedPlanner(greedy_walk=True)`): a classical fallback, not learning; `kept_greedy` counts the
fields where it was the walk kept. The learned planner's walks run compiled (`sb3_ecpp.planners.learned.compiled`); the
warm-up before the first field compiles them (or loads them from numba's cache), once per process.

Fields: 50 unseen 15x15 maps (generator seeds 10000+, never drawn in training) and Maps 1-3, at E_max 100 and 40;
10 unseen 30x30 fields with 3 chargers, and 50x50 / 100x100 fields, each with E_max = 2 * (largest return distance)
+ 10 + 8 so that the battery binds. One episode per field and method (every method is deterministic here).

`--ablation` asks instead which part of the learned planner does the work (`learned_planner_ablation.md`): the same
choice env driven by its first candidate (greedy), a random allowed one, each learned model and the tour guide.

Usage: python benchmarks/beat_greedy.py --model MODEL.zip [--maps 50] [--large 10] [--sizes 50 100] [--fields 2]
       python benchmarks/beat_greedy.py --model MODEL.zip --name beat_greedy_quick --maps 10 --large 2 --sizes
       python benchmarks/beat_greedy.py --ablation --maps 30 [--e-max 40 100] [--ablation-models NAME=PATH ...]
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import inspect
import time
from pathlib import Path
from typing import Dict, List

import numpy as np
from tqdm import tqdm

from _common import RESULTS, binding_battery, legend_below, write_results
from sb3_ecpp.envs import EnergyCoverageEnv, builtin_map, generate_map
from sb3_ecpp.evaluation import evaluate, record_episode
from sb3_ecpp.planners import PLANNERS, GreedyPlanner, LearnedPlanner, lower_bound
from sb3_ecpp.planners.base import WalkPlanner
from sb3_ecpp.planners.learned.choice import TargetChoice
from sb3_ecpp.planners.learned.training import TourGuide
from sb3_ecpp.planners.sorties import shorten_walk
from sb3_ecpp.planners.walks import moves_per_charge, simulate_walk

RUNS = Path(__file__).resolve().parent / "runs"
CHARGERS = {30: 3, 50: 6, 100: 12}
#: Walks the learned planner's search samples besides its first one (``LearnedPlanner(samples=...)``).
SEARCH_SAMPLES = 7
#: The share of the fast tour's planning time that ``learned_budget`` may spend (the issue's time target).
TIME_SHARE = 0.1
#: The most walks ``learned_budget`` samples besides its first; the time share ends it sooner.
BUDGET_SAMPLES = 255
#: Seconds of sortie routing per plan of the ablation's routing tour guide (as ``train_learned_planner.py
#: --teacher-routing``).
GUIDE_ROUTING = 0.5
#: The ablation's tour guides and the sortie routing of their plans.
GUIDES = {"tour guide": 0.0, "tour guide + routing": GUIDE_ROUTING}
#: Where the tour's all-pairs distances stop fitting this machine's time: no tour rows above this many cells.
TOUR_MAX_CELLS = 3_000


def field_sets(n_maps: int, n_large: int, sizes: List[int], n_fields: int) -> Dict[str, list]:
    """label -> [(grid_map, max_energy)]."""
    sets: Dict[str, list] = {}
    for max_energy in (40.0, 100.0):
        maps, seed = [], 10_000
        while len(maps) < n_maps:
            grid_map = generate_map(15, seed=seed)
            seed += 1
            if not grid_map.energy_infeasible_cells(max_energy, 1.0, 10.0):
                maps.append((grid_map, max_energy))
        sets[f"{n_maps} unseen 15x15, E_max {max_energy:g}"] = maps
        sets[f"Maps 1-3, E_max {max_energy:g}"] = [(builtin_map(m), max_energy) for m in ("map1", "map2", "map3")]
    if n_large:
        large = [generate_map(30, n_chargers=3, seed=20_000 + i) for i in range(n_large)]
        sets[f"{n_large} unseen 30x30, 3 chargers, E_max binding"] = [(g, binding_battery(g)) for g in large]
    for size in sizes:
        fields = [generate_map(size, n_chargers=CHARGERS.get(size, 6), seed=30_000 + 100 * size + i)
                  for i in range(n_fields)]
        sets[f"{n_fields} {size}x{size}, {CHARGERS.get(size, 6)} chargers, E_max binding"] = [
            (g, binding_battery(g)) for g in fields]
    return sets


def previous_recipe(path: Path, timesteps: int):
    """The random-map DiscreteSAC of benchmarks/generalization.py (trained once into ``path``)."""
    from sb3_ecpp.recipe import TrainConfig
    from sb3_ecpp.training import TrainedPolicy, train_model

    if not (path / "model.zip").exists():
        print(f"training the previous random-map recipe into {path} ({timesteps} steps) ...")
        train_model(TrainConfig.bare("discrete_sac", env=dict(map="random"), timesteps=timesteps, view="egocentric",
                                     extractor="mlp", eval_freq=5_000, eval_episodes=5), path)
    return TrainedPolicy.load(path, device="cpu")


class TimedPredict:
    """A method whose ``predict`` calls are timed: the planning time of an episode, without the env's own steps."""

    def __init__(self, method) -> None:
        self.method, self.seconds = method, 0.0
        if "action_masks" not in inspect.signature(method.predict).parameters:
            raise TypeError(f"{type(method).__name__}.predict takes no action_masks; time it some other way")

    def __getattr__(self, name: str):
        return getattr(self.method, name)

    def predict(self, observation, state=None, episode_start=None, deterministic=True, action_masks=None):
        # the same signature as the method's: evaluate() passes masks to methods whose predict() names them
        begin = time.perf_counter()
        kwargs = {} if action_masks is None else {"action_masks": action_masks}
        out = self.method.predict(observation, state=state, episode_start=episode_start,
                                  deterministic=deterministic, **kwargs)
        self.seconds += time.perf_counter() - begin
        return out


def run_method(name: str, grid_map, max_energy: float, model, previous, time_limit=None) -> dict:
    factory = lambda: EnergyCoverageEnv(map=grid_map, max_energy=max_energy)  # noqa: E731
    deterministic = True
    if name == "learned":
        method = LearnedPlanner(model, factory())
    elif name == "learned_search":
        method = LearnedPlanner(model, factory(), samples=SEARCH_SAMPLES, seed=0)
    elif name == "learned_budget":
        method = LearnedPlanner(model, factory(), samples=BUDGET_SAMPLES, seed=0, time_limit=time_limit)
    elif name == "learned_budget_greedy":  # the fallback: greedy's walk among the budget's walks
        method = LearnedPlanner(model, factory(), samples=BUDGET_SAMPLES, seed=0, time_limit=time_limit,
                                greedy_walk=True)
    elif name == "learned_search_uniform":  # the control: the same search, its samples blind to the policy
        method = LearnedPlanner(model, factory(), samples=SEARCH_SAMPLES, temperature=1e6, seed=0)
    elif name == "learned_own_sorties":
        method = LearnedPlanner(model, factory(), shorten=False)
    elif name == "previous_recipe":
        method, factory, deterministic = previous.model, previous.env_factory(
            dict(map=grid_map, max_energy=max_energy)), previous.deterministic
    else:
        method = PLANNERS[name](factory())
    timed = TimedPredict(method)
    result = evaluate(timed, factory, n_episodes=1, deterministic=deterministic)
    walks = getattr(method, "last_plan_walks", "")
    # planning: plan_walk() of a planner that plans the walk and follows it; every predict() of one that decides
    # at each step (greedy, the previous recipe)
    plan_s = method.planning_seconds if isinstance(method, WalkPlanner) else timed.seconds
    return {**result.episodes[0], "plan_s": plan_s, "predict_s": timed.seconds, "episode_s": result.wall_time_s,
            "walks": walks, "kept": getattr(method, "last_plan_kept", "")}


def greedy_resplit(grid_map, max_energy: float, greedy: dict) -> dict:
    """The ablation's classical control: greedy's own walk, its charger detours re-cut by the sortie program."""
    factory = lambda: EnergyCoverageEnv(map=grid_map, max_energy=max_energy)  # noqa: E731
    env = factory()
    walk = record_episode(GreedyPlanner(env), factory).trajectory
    covered = np.zeros_like(grid_map.free)
    covered[grid_map.base] = True
    L = moves_per_charge(max_energy, env.energy_per_move, env.min_energy)
    begin = time.perf_counter()
    shorter = shorten_walk(walk, grid_map.free, grid_map.chargers, covered, L)
    seconds = time.perf_counter() - begin
    check = simulate_walk(shorter, grid_map.free, grid_map.chargers, covered, L)
    assert check["violations"] == 0 and check["complete"] and check["ends_on_charger"] and check["adjacent"], check
    return {**greedy, "path_length": float(len(shorter) - 1), "plan_s": greedy["plan_s"] + seconds,
            "episode_s": greedy["episode_s"] + seconds}


def ablation_fields(n_maps: int, max_energy: float, first_seed: int = 10_000) -> list:
    """Unseen 15x15 fields (generator seeds ``first_seed`` on) the battery can cover."""
    maps, seed = [], first_seed
    while len(maps) < n_maps:
        grid_map = generate_map(15, seed=seed)
        seed += 1
        if not grid_map.energy_infeasible_cells(max_energy, 1.0, 10.0):
            maps.append(grid_map)
    return maps


def ablation_episode(grid_map, max_energy: float, chooser: str, models: Dict, seed: int) -> Dict[str, float]:
    """One episode of the choice env driven by ``chooser``."""
    env = TargetChoice(EnergyCoverageEnv(map=grid_map, max_energy=max_energy))
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(seed)
    guide = TourGuide(env, routing_time=GUIDES[chooser]) if chooser in GUIDES else None
    model = models.get(chooser)
    begin = time.perf_counter()
    done, info = False, {}
    while not done:
        mask = env.action_masks()
        if chooser == "first candidate":
            action = int(np.flatnonzero(mask)[0])
        elif chooser == "random candidate":
            action = int(rng.choice(np.flatnonzero(mask)))
        elif guide is not None:
            action = guide.act()
        else:
            action = int(model.predict(obs[None], deterministic=True, action_masks=mask[None])[0][0])
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return dict(path=float(info["path_length"]), coverage=100 * float(info["coverage"]),
                success=float(info["success"]), stranded=float(info["stranded"]), seconds=time.perf_counter() - begin)


def ablation(args: argparse.Namespace) -> None:
    """Which part of the learned planner does the work? The same ``TargetChoice`` env (the K = 8 nearest cells the
    battery can reach and return from, or a charger; every choice safe by construction) on the same unseen 15x15
    fields, driven by: the first candidate (this *is* the greedy planner), a uniformly random allowed choice (the
    choice space alone), each learned model of ``--ablation-models``, and the tour guide (the demonstrator, following
    the tour planner's walk and replanning where a choice leaves it: what imitation could reach), and where PyVRP
    is installed the guide whose plans route their sorties (``TourGuide(routing_time=GUIDE_ROUTING)``)."""
    import torch

    torch.set_num_threads(1)
    models = {}
    for item in args.ablation_models:
        name, _, path = item.partition("=")
        probe = EnergyCoverageEnv(map="map1")
        models[f"learned: {name}"] = LearnedPlanner(path, probe).model
    choosers = ["first candidate", "random candidate", *models, "tour guide"]
    if importlib.util.find_spec("pyvrp"):
        choosers.append("tour guide + routing")
    rows: List[Dict] = []
    for max_energy in args.e_max:
        maps = ablation_fields(args.maps, max_energy)
        results = {c: [ablation_episode(g, max_energy, c, models, i) for i, g in enumerate(tqdm(maps, desc=c))] for c in choosers}
        greedy = np.array([r["path"] for r in results["first candidate"]])
        for chooser in choosers:
            runs = results[chooser]
            path = np.array([r["path"] for r in runs])
            rows.append(dict(E_max=f"{max_energy:g}", chooser=chooser, fields=len(runs),
                             coverage_pct=f"{np.mean([r['coverage'] for r in runs]):.2f}",
                             success_pct=f"{100 * np.mean([r['success'] for r in runs]):.0f}",
                             stranded=f"{sum(r['stranded'] for r in runs):.0f}", path=f"{path.mean():.1f}",
                             vs_greedy=f"{np.mean(path / greedy):.3f}",
                             seconds=f"{np.mean([r['seconds'] for r in runs]):.3f}"))
            print(rows[-1], flush=True)
    notes = f"""
{args.maps} unseen 15x15 fields per battery (generator seeds 10000+, skipping fields the battery cannot cover), one
episode each in `TargetChoice` (K = 8). `vs_greedy`: mean over fields of the path divided by the first candidate's
(the greedy planner's walk); `seconds`: one episode on one core. Models: {args.ablation_models}. `tour guide +
routing`: the guide's plans route their sorties for {GUIDE_ROUTING:g} s (`TourGuide(routing_time=...)`).
"""
    write_results(args.name or "learned_planner_ablation", "Which part of the learned planner does the work", rows,
                  ["E_max", "chooser", "fields", "coverage_pct", "success_pct", "stranded", "path", "vs_greedy",
                   "seconds"], notes)



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", help="the learned planner's model.zip (required unless --plot-only)")
    parser.add_argument("--previous", default=str(RUNS / "generalization"),
                        help="run folder of the previous random-map recipe (trained there if missing)")
    parser.add_argument("--previous-timesteps", type=int, default=60_000,
                        help="training steps of the previous recipe where it is trained here (default 60000)")
    parser.add_argument("--no-previous", action="store_true", help="leave the previous recipe out")
    parser.add_argument("--maps", type=int, default=50, help="unseen 15x15 fields per battery (default 50)")
    parser.add_argument("--large", type=int, default=10, help="unseen 30x30 fields")
    parser.add_argument("--sizes", type=int, nargs="*", default=[50, 100],
                        help="sides of the larger square fields (default 50 100; none: leave them out)")
    parser.add_argument("--fields", type=int, default=2, help="fields per larger size")
    parser.add_argument("--quality-fields", type=int, default=10,
                        help="unseen 15x15 fields per battery that the tour's quality setting plans (default 10)")
    parser.add_argument("--name", help="results file name (default beat_greedy; with --ablation "
                        "learned_planner_ablation)")
    parser.add_argument("--plot-only", action="store_true", help="redraw the picture from NAME_runs.csv")
    parser.add_argument("--ablation", action="store_true",
                        help="instead: which part does the work (learned_planner_ablation.md): the choice env driven "
                             "by the first candidate, a random one, each --ablation-models, the tour guide, on "
                             "--maps unseen 15x15 fields at each --e-max")
    parser.add_argument("--ablation-models", nargs="*", default=["shipped=learned-planner-v1"],
                        help="NAME=PATH of learned planners for --ablation (a model.zip or a shipped name)")
    parser.add_argument("--e-max", type=float, nargs="+", default=[40.0, 100.0], help="--ablation's batteries")
    args = parser.parse_args()
    if args.ablation:
        ablation(args)
        return
    args.name = args.name or "beat_greedy"
    if args.plot_only:
        with open(RESULTS / f"{args.name}_runs.csv") as f:
            plot_frontier(list(csv.DictReader(f)), RESULTS / f"{args.name}.png")
        return

    import torch

    from sb3_ecpp.discrete_sac import DiscreteSAC

    torch.set_num_threads(1)  # one core, as every timing here; two threads spin when the other core is busy
    if not args.model:
        parser.error("--model is required: the learned planner's model.zip")
    model = DiscreteSAC.load(args.model, device="cpu")
    previous = None if args.no_previous else previous_recipe(Path(args.previous), args.previous_timesteps)
    sets = field_sets(args.maps, args.large, args.sizes, args.fields)
    # warm up: the first call of torch and of LKH in a process is slower, and the first walk compiles the learned
    # planner's loop (or loads it from numba's cache): once per process, not per field
    for name in ("learned", "learned_search", "tour"):
        run_method(name, builtin_map("map1"), 40.0, model, previous)
    raw: List[dict] = []
    jobs = [(label, i, g, e) for label, fields in sets.items() for i, (g, e) in enumerate(fields)]
    for label, index, grid_map, max_energy in tqdm(jobs, desc="fields"):
        methods = ["learned", "learned_search", "learned_own_sorties", "greedy"]
        if grid_map.n_free <= 400:
            methods.insert(2, "learned_search_uniform")
        if grid_map.n_free <= TOUR_MAX_CELLS:
            methods.append("tour")
        methods += ["learned_budget", "learned_budget_greedy"]  # after the tour (or greedy): their time is the base
        if label.startswith("Maps") or (grid_map.n_free <= 400 and index < args.quality_fields):
            methods.append("tour_quality")  # 20 s per plan: Maps 1-3 and the first unseen fields only
        if previous is not None:
            methods.append("previous_recipe")
        bound = lower_bound(grid_map, moves_per_charge(max_energy, 1.0, 10.0))
        base_s = {}
        for name in methods:
            time_limit = None
            if name.startswith("learned_budget"):  # 1/10 of the fast tour's planning; greedy's where no tour runs
                time_limit = TIME_SHARE * base_s["tour"] if "tour" in base_s else base_s["greedy"]
            episodes = {name: run_method(name, grid_map, max_energy, model, previous, time_limit)}
            if name in ("tour", "greedy"):
                base_s[name] = episodes[name]["plan_s"]
            if name == "greedy":
                episodes["greedy_resplit"] = greedy_resplit(grid_map, max_energy, episodes["greedy"])
            for method, episode in episodes.items():
                raw.append(dict(set=label, field=index, cells=grid_map.n_free, E_max=max_energy, method=method,
                                lower_bound=bound, **{k: episode[k] for k in (
                                    "coverage_pct", "violations", "stranded", "success", "path_length", "plan_s",
                                    "predict_s", "episode_s")}, walks=episode.get("walks", ""), kept=episode.get("kept", "")))
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"{args.name}_runs.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(raw[0]))
        writer.writeheader()
        writer.writerows(raw)
    rows = summarize(raw)
    columns = ["set", "method", "fields", "coverage_pct", "violations", "stranded", "success_pct", "path",
               "vs_greedy", "vs_tour", "vs_tour_quality", "gap_to_bound_pct", "plan_s", "time_vs_tour", "predict_s",
               "walks", "kept_greedy"]
    notes = """
One episode per field and method. `path`: mean moves; `vs_greedy`, `vs_tour`, `vs_tour_quality`: the mean over
fields of the path divided by that method's path on the same field (only where both ran; `tour` is the fast
setting, `tour_quality` 20 s of polishing, run on Maps 1-3 and the first unseen 15x15 fields only);
`gap_to_bound_pct`: mean of path / `lower_bound(grid_map, L)` - 1 (cells, parity, dead ends and the battery's
far-cell bound: the best walks lie above it where the battery binds). `plan_s`: planning seconds per field on one
core: for the tour and the learned planner, which plan the whole walk at the start and then follow it, the time in
`plan_walk()`; for greedy and the previous recipe, which decide at every step, all of their `predict()` calls;
`predict_s`: every `predict()` call of the episode (following a walk costs about 0.1 ms a move), the env's own steps
left out; `time_vs_tour`: the mean over fields of plan_s / the fast tour's (the `learned_budget` rows are given 1/10
of it; on 100x100 fields, where the tour does not run, greedy's plan_s); `walks`: the walks the learned planner
planned (its first, greedy's where named, and the samples);
`kept_greedy`: fields where the `_greedy` rows kept greedy's walk (the fallback), not one of the policy's.
Coverage, violations and stranded are means over fields; a violation is a step that ends in an unsafe state.
Per-field rows:
`""" + f"{args.name}_runs.csv`."
    path = write_results(args.name, "Learned planner against greedy and the tour planner", rows, columns, notes)
    plot_frontier(raw, RESULTS / f"{args.name}.png")
    print(path.read_text())


def plot_frontier(raw: List[dict], filename: Path) -> None:
    """One panel per field size: mean path / lower bound against mean planning time, one point per method."""
    import matplotlib.pyplot as plt

    from matplotlib.ticker import NullFormatter

    labels = list(dict.fromkeys(r["set"] for r in raw))
    columns = min(4, len(labels))
    rows = (len(labels) + columns - 1) // columns
    figure, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.8 * rows), squeeze=False)
    for ax in axes.flat[len(labels):]:
        ax.set_visible(False)
    colours = {"learned": "tab:red", "learned_search": "darkred", "learned_budget": "orangered",
               "learned_budget_greedy": "gold",
               "learned_search_uniform": "orchid",
               "learned_own_sorties": "salmon", "greedy": "tab:blue",
               "greedy_resplit": "lightskyblue", "tour": "tab:green", "tour_quality": "darkgreen",
               "previous_recipe": "tab:gray"}
    markers = dict(zip(colours, "os^Dv<>pPX*"))
    drawn = []
    for ax, label in zip(axes.flat, labels):
        for method, colour in colours.items():
            mine = [r for r in raw if r["set"] == label and r["method"] == method]
            if not mine:
                continue
            ratio = np.mean([float(r["path_length"]) / float(r["lower_bound"]) for r in mine])
            seconds = np.mean([float(r["plan_s"]) for r in mine])
            ax.scatter(seconds, ratio, color=colour, marker=markers[method], s=45, edgecolors="black",
                       linewidths=0.4)
            if method not in drawn:
                drawn.append(method)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.margins(x=0.3, y=0.15)
        ax.set_title(label, fontsize=8)
        ax.set_xlabel("planning seconds per field (one core)")
        ax.set_ylabel("path / lower bound")
    # a legend rather than a label at each point: points of similar methods sit on top of each other
    handles = [plt.Line2D([], [], color=colours[m], marker=markers[m], linestyle="", markeredgecolor="black",
                          markeredgewidth=0.4, markersize=7) for m in drawn]
    legend_below(figure, handles, drawn, columns=min(6, len(drawn)), fontsize=8)
    figure.savefig(filename, dpi=110)
    plt.close(figure)


def summarize(raw: List[dict]) -> List[dict]:
    by_field = {}
    for r in raw:
        by_field.setdefault((r["set"], r["field"]), {})[r["method"]] = r
    rows = []
    labels = list(dict.fromkeys(r["set"] for r in raw))
    methods = list(dict.fromkeys(r["method"] for r in raw))
    for label in labels:
        fields = [v for (s, _), v in by_field.items() if s == label]
        for method in methods:
            mine = [f[method] for f in fields if method in f]
            if not mine:
                continue

            def ratio(other: str, key: str = "path_length") -> str:
                pairs = [float(f[method][key]) / float(f[other][key]) for f in fields if method in f and other in f]
                return f"{np.mean(pairs):.3f}" if pairs else ""

            get = lambda key: np.array([m[key] for m in mine], dtype=float)  # noqa: E731
            rows.append(dict(
                set=label, method=method, fields=len(mine), coverage_pct=f"{get('coverage_pct').mean():.2f}",
                violations=f"{get('violations').mean():.2f}", stranded=f"{get('stranded').mean():.2f}",
                success_pct=f"{100 * get('success').mean():.0f}", path=f"{get('path_length').mean():.1f}",
                vs_greedy=ratio("greedy"), vs_tour=ratio("tour"), vs_tour_quality=ratio("tour_quality"),
                gap_to_bound_pct=f"{100 * np.mean(get('path_length') / get('lower_bound') - 1):.1f}",
                plan_s=f"{get('plan_s').mean():.3f}", time_vs_tour=ratio("tour", "plan_s"),
                predict_s=f"{get('predict_s').mean():.3f}",
                walks=f"{np.mean([float(m['walks']) for m in mine]):.1f}" if mine[0].get("walks") not in ("", None)
                else "",
                kept_greedy=(f"{sum(m.get('kept') == 'greedy' for m in mine)}/{len(mine)}"
                             if method.endswith("_greedy") else ""),
            ))
    return rows


if __name__ == "__main__":
    main()
