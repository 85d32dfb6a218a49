"""The ``sb3-ecpp`` command line: compare, plan, train, evaluate, tune, demo."""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

from sb3_ecpp.recipe import PRESETS, RANDOM_MAP_DEMONSTRATIONS, demonstration_kwargs, hyperparameters

RECIPE = PRESETS["recipe"]

#: Default DiscreteSAC budget of ``compare``: three checkpoint evaluations (every 2 000 steps). Started from one
#: greedy episode, the recipe's best checkpoint is found by then on Maps 1-3 (the ``best_step`` column of
#: benchmarks/results/paper_comparison_demonstrations_runs.csv), so a longer run changes nothing in the table.
COMPARE_TIMESTEPS = 6_000
#: ``sb3-ecpp train``'s default ``--timesteps``.
TRAIN_TIMESTEPS = 30_000


def _number(kind: type, low: Optional[float] = None, strict: bool = False, name: str = "",
            high: Optional[float] = None, why: str = ""):
    """An argparse type: a finite ``kind`` (int or float) at least ``low`` (above it when ``strict``) and at most
    ``high`` (``why`` says why there is a limit)."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, got {text!r}")
        if not np.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
        if low is not None and (value <= low if strict else value < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '>='} {low:g}, got {text!r}")
        if high is not None and value > high:
            raise argparse.ArgumentTypeError(f"must be at most {high:g}{why}, got {text!r}")
        return value

    parse.__name__ = name or kind.__name__
    return parse


COUNT = _number(int, 0, name="non-negative integer")
POSITIVE = _number(float, 0, strict=True, name="positive number")
NON_NEGATIVE = _number(float, 0, name="non-negative number")
FINITE = _number(float, name="number")
DEGREES = _number(float, -360.0, name="angle", high=360.0, why=" degrees")
#: Most demonstration episodes a run records (each is a planner's whole episode, recorded before training starts).
MAX_DEMONSTRATIONS = 2_000
#: ``--threads``: torch CPU threads, at most one per core of this machine.
THREADS = _number(int, 0, strict=True, name="thread count", high=os.cpu_count() or 1,
                  why=" (the cores of this machine)")
DEMONSTRATIONS = _number(int, 0, name="episode count", high=MAX_DEMONSTRATIONS,
                         why=" (each is a whole planner episode recorded before training)")
#: Limits of the other counts: far above what a run needs, low enough that a typo is refused rather than run for days.
MAX_TIMESTEPS, MAX_EPISODES, MAX_TRIALS, MAX_HISTORY, MAX_SAMPLES = 10**8, 10_000, 10_000, 64, 10_000
TIMESTEPS = _number(int, 0, strict=True, name="step count", high=MAX_TIMESTEPS)
EPISODES = _number(int, 0, strict=True, name="episode count", high=MAX_EPISODES)
STEPS = _number(int, 0, name="step count", high=MAX_TIMESTEPS)
TRIALS = _number(int, 0, strict=True, name="trial count", high=MAX_TRIALS)
HISTORY = _number(int, 0, strict=True, name="frame count", high=MAX_HISTORY)
SAMPLES = _number(int, 0, name="walk count", high=MAX_SAMPLES)


def _angle(text: str):
    """An argparse type: 'auto' or a number of degrees from -360 to 360."""
    return text if text == "auto" else DEGREES(text)


_angle.__name__ = "angle"


class _Parser(argparse.ArgumentParser):
    """argparse with errors on one line, pointing at ``--help`` instead of printing the usage."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _add_env_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--map", default="map1",
                        help="built-in map (map1, map2, map3, paper_example), a map file, or 'random' (default: map1)")
    parser.add_argument("--max-energy", type=POSITIVE, default=100.0, help="battery capacity E_max (default: 100)")
    parser.add_argument("--min-energy", type=NON_NEGATIVE, default=10.0,
                        help="reserve e_min kept for the way back (default: 10)")
    parser.add_argument("--observation-mode", choices=["energy", "paper", "frontier"], default=None,
                        help="'paper': the paper's 4 planes; 'energy' adds the battery plane; 'frontier' adds a plane "
                             "of distances to the nearest uncovered cell too (default: the view's choice -- frontier "
                             "for the egocentric view, energy otherwise)")
    parser.add_argument("--frontier-shaping", type=FINITE, default=0.0,
                        help="weight of the potential-based shaping toward uncovered cells; 0 is the paper's reward "
                             "(default: 0)")
    parser.add_argument("--seed", type=COUNT, default=0, help="random seed (default: 0)")


def _add_training_arguments(parser: argparse.ArgumentParser, timesteps: int, resumable: bool = False) -> None:
    # a resumable command leaves the default to the command, so that --resume can tell a given --timesteps
    parser.add_argument("--timesteps", type=TIMESTEPS, default=None if resumable else timesteps,
                        help=f"training env steps (default: {timesteps}"
                             + ("; with --resume, the run's new total" if resumable else "") + ")")
    parser.add_argument("--view", choices=["egocentric", "global"], default=None,
                        help="what the policy sees: 'egocentric' a 9x9 window centred on the robot, 'global' the "
                             "whole field as in the paper (default: egocentric; global with --paper-settings)")
    parser.add_argument("--extractor", choices=["mlp", "fast", "paper"], default=None,
                        help="features extractor: 'paper' (conv + attention over every cell + conv + LSTM), 'fast' "
                             "(attention over the pooled map, about 5x faster on a CPU) or 'mlp' (none) "
                             "(default: mlp; paper with --paper-settings)")
    parser.add_argument("--eval-freq", type=STEPS, default=RECIPE.eval_freq,
                        help="steps between checkpoint evaluations; the best checkpoint is kept (0: the final "
                             "weights) (default: 2000)")
    parser.add_argument("--deterministic", action="store_true",
                        help="evaluate DiscreteSAC with its most likely action instead of sampling its policy")
    parser.add_argument("--demonstrations", type=DEMONSTRATIONS, default=None,
                        help="DiscreteSAC: episodes of the energy-aware greedy planner on the training map to start "
                             "from -- put in the replay buffer, cloned by the actor before training and kept in its "
                             "loss (see --bc-coef); 0 learns from the agent's own experience only (default: "
                             f"{RECIPE.demonstrations}, {RANDOM_MAP_DEMONSTRATIONS} with --map random, "
                             "one map each; 0 with --paper-settings or another --algo)")
    parser.add_argument("--pretrain-steps", type=STEPS, default=RECIPE.pretrain_steps,
                        help="behaviour-cloning steps of the actor on the demonstrations before training "
                             f"(default: {RECIPE.pretrain_steps})")
    parser.add_argument("--bc-coef", type=NON_NEGATIVE, default=RECIPE.bc_coef,
                        help="weight of the behaviour-cloning term in DiscreteSAC's actor loss while it trains "
                             f"(default: {RECIPE.bc_coef:g})")
    parser.add_argument("--history", type=HISTORY, default=1, help="frames the extractor's LSTM sees (default: 1)")
    parser.add_argument("--paper-settings", action="store_true",
                        help="the paper's system: DiscreteSAC with its Table 1 settings (no masks, one-step "
                             "returns), the whole field in its 4 planes, its extractor")
    parser.add_argument("--tensorboard-log", default=None, help="TensorBoard log folder (default: none)")
    parser.add_argument("--device", default="auto", help="torch device: auto, cpu, cuda (default: auto)")
    parser.add_argument("--threads", type=THREADS, default=1,
                        help="torch CPU threads (default: 1; the recipe's small networks gain nothing from more, and "
                             "more threads spin when other jobs share the cores: benchmarks/results/compare_time.md)")


def _env_kwargs(args: argparse.Namespace) -> Dict[str, Any]:
    """The env settings given on the command line (an unset observation mode is left to the training view)."""
    kwargs = dict(map=args.map, max_energy=args.max_energy, min_energy=args.min_energy,
                  observation_mode=args.observation_mode, frontier_shaping=args.frontier_shaping)
    return {k: v for k, v in kwargs.items() if v is not None}


def _resolve_paper_settings(args: argparse.Namespace) -> None:
    """Fill the view, extractor and observation mode left unset (the paper's with --paper-settings, else ours), and
    the demonstrations (none for the paper's system and the other algorithms)."""
    if not hasattr(args, "view"):
        return
    preset = PRESETS["paper" if args.paper_settings else "recipe"]
    args.view = args.view or preset.view
    args.extractor = args.extractor or preset.extractor
    args.observation_mode = args.observation_mode or preset.observation_mode
    if args.demonstrations is None:
        learns_from_demos = getattr(args, "algo", "discrete_sac") == "discrete_sac" and preset.demonstrations > 0
        per_map = RANDOM_MAP_DEMONSTRATIONS if args.map == "random" else preset.demonstrations
        args.demonstrations = per_map if learns_from_demos else 0


def _training_kwargs(args: argparse.Namespace) -> Dict[str, Any]:
    """The run's choices (:class:`~sb3_ecpp.recipe.TrainConfig` fields) and how to carry it out
    (:data:`~sb3_ecpp.training.RUN_OPTIONS`), as ``compare.yaml`` keeps them."""
    demos = demonstration_kwargs(args.demonstrations, args.pretrain_steps, args.bc_coef) if args.demonstrations else {}
    return dict(demos, seed=args.seed, extractor=args.extractor, history=args.history, paper=args.paper_settings,
                view=args.view, eval_freq=args.eval_freq, deterministic_eval=True if args.deterministic else None,
                tensorboard_log=args.tensorboard_log, device=args.device,
                progress_bar=True)


def _map_label(args: argparse.Namespace) -> str:
    return Path(args.map).stem if args.map not in ("random",) else "random"


def _provenance(argv: List[str]) -> str:
    import torch

    now = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    return (f"Command: `sb3-ecpp {' '.join(argv)}`  \nMachine: {platform.processor() or platform.machine()}, "
            f"Python {platform.python_version()}, torch {torch.__version__}  \nDate: {now}")


def _tensorboard_hint(folder: Optional[str]) -> None:
    if folder:
        print(f"Watch training with: tensorboard --logdir {folder}")


def demo(args: argparse.Namespace) -> int:
    """Run one episode of a random-but-safe policy, print its metrics and save a picture of its path."""
    from sb3_ecpp.envs import EnergyCoverageEnv, plot_episode

    env = EnergyCoverageEnv(**_env_kwargs(args))
    rng = np.random.default_rng(args.seed)
    env.reset(seed=args.seed)
    total_reward, done = 0.0, False
    while not done:
        action = int(rng.choice(np.flatnonzero(env.action_masks())))
        _, reward, terminated, truncated, info = env.step(action)
        total_reward += reward
        done = terminated or truncated
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    picture = out / f"demo_{env.grid_map.name or 'map'}.png"
    plot_episode(env.grid_map, env.trajectory, str(picture), covered=env.covered, recharge_points=env.recharge_points,
                 title=f"random safe policy on {env.grid_map.name}: {100 * info['coverage']:.1f}% covered")
    print(f"Random-but-safe policy on {env.grid_map.name} ({env.grid_map.shape[0]}x{env.grid_map.shape[1]}, "
          f"E_max={env.max_energy:g}), seed {args.seed}:")
    rows = [
        ("coverage", f"{100 * info['coverage']:.1f} % ({info['cells_covered']}/{info['reachable_cells']} cells)"),
        ("success", info["success"]), ("stranded", info["stranded"]), ("violations", info["violations"]),
        ("collisions", info["collisions"]), ("recharges", info["recharges"]), ("path length", info["path_length"]),
        ("energy used", f"{info['energy_used']:g}"),
        ("energy efficiency", f"{100 * info['cells_covered'] / max(info['energy_used'], 1e-9):.1f} %"),
        ("mission time", info["mission_time"]), ("return", f"{total_reward:.2f}"),
    ]
    for key, value in rows:
        print(f"  {key:18s} {value}")
    print(f"Path picture: {picture}")
    return 0


def train(args: argparse.Namespace) -> int:
    """Train an agent on a map; save the model, its config, an evaluation and a picture of its path."""
    from sb3_ecpp.envs import plot_episode
    from sb3_ecpp.evaluation import evaluate
    from sb3_ecpp.evaluation import record_episode
    from sb3_ecpp.training import TrainedPolicy, bare_run, train_model

    out = Path(args.out)
    _tensorboard_hint(args.tensorboard_log)
    if args.timesteps is None and not args.resume:
        args.timesteps = TRAIN_TIMESTEPS
    if args.resume:
        from sb3_ecpp.training import resume_training

        model, config = resume_training(out, device=args.device, progress_bar=True,
                                        tensorboard_log=args.tensorboard_log, trusted=args.trust_model,
                                        timesteps=args.timesteps)
        args.algo, args.timesteps = config["algo"], config["timesteps"]
        env_kwargs = config["arguments"]["env_kwargs"]
    else:
        starts = int(hyperparameters(args.algo, args.extractor, args.history, args.paper_settings,
                                     args.view).get("learning_starts", 0))
        # (with demonstrations the actor is cloned before training: a short run still learns)
        if not args.demonstrations and args.algo not in ("ppo", "maskable_ppo") and args.timesteps <= starts:
            raise ValueError(f"--timesteps {args.timesteps} trains nothing: {args.algo} learns only after "
                             f"learning_starts={starts} steps")
        run, options = bare_run(args.algo, _env_kwargs(args), args.timesteps, _training_kwargs(args))
        model, config = train_model(run, out, **options)
        env_kwargs = _env_kwargs(args)
    trained = TrainedPolicy(model, config)
    factory = trained.env_factory(env_kwargs)
    episode = record_episode(model, factory, seed=args.seed, deterministic=trained.deterministic)
    plot_episode(episode.grid_map, episode.trajectory, str(out / "path.png"), covered=episode.covered,
                 recharge_points=episode.recharge_points,
                 title=f"{args.algo} on {episode.grid_map.name}: {100 * episode.info['coverage']:.1f}% covered")
    result = evaluate(model, factory, n_episodes=args.eval_episodes, seed=args.seed + 1000,
                      deterministic=trained.deterministic)
    print(f"Trained {args.algo} for {args.timesteps} steps in {config['train_seconds']:.0f} s; saved to {out}/model.zip")
    for metric in ("coverage_pct", "violations", "stranded", "success", "path_length", "return"):
        print(f"  {metric:16s} {result.summary[metric]}")
    print(f"Path picture: {out / 'path.png'}")
    return 0


def _method(name: str, env_kwargs: Dict[str, Any], seed: int, device: str, trusted: bool = False):
    """A planner by name, or a trained model from a .zip file or a run folder; with its env factory and whether
    it is evaluated with greedy actions."""
    from sb3_ecpp.planners import PLANNERS
    from sb3_ecpp.envs import EnergyCoverageEnv
    from sb3_ecpp.training import TrainedPolicy
    from sb3_ecpp.recipe import make_env_factory

    if name in PLANNERS:
        return PLANNERS[name](EnergyCoverageEnv(**env_kwargs), seed=seed), make_env_factory(env_kwargs), True
    path = Path(name)
    if not path.exists():
        raise ValueError(f"--method {name!r} is neither a planner ({', '.join(PLANNERS)}) nor a model file or run folder")
    trained = TrainedPolicy.load(path, device=device, trusted=trusted)
    return trained.model, trained.env_factory(env_kwargs), trained.deterministic


def evaluate_command(args: argparse.Namespace) -> int:
    """Evaluate a planner or a trained model on a map with the shared metrics."""
    from sb3_ecpp.evaluation import METRICS, evaluate

    method, factory, deterministic = _method(args.method, _env_kwargs(args), args.seed, args.device,
                                             trusted=args.trust_model)
    result = evaluate(method, factory, n_episodes=args.episodes, seed=args.seed, progress_bar=True,
                      deterministic=deterministic)
    print(f"{args.method} on {_map_label(args)}, {args.episodes} episodes (mean ± std, 95 % CI half-width):")
    for metric in METRICS:
        stat = result.summary[metric]
        print(f"  {metric:22s} {stat.mean:9.2f} ± {stat.std:7.2f}   (± {stat.ci95:.2f})")
    return 0


def _is_geojson(field: str) -> bool:
    return Path(field).suffix.lower() in (".geojson", ".json")


def _battery(args: argparse.Namespace) -> Any:
    """The battery of ``plan``'s flags: --battery / --battery-wh in a user's units, or --max-energy in moves."""
    from sb3_ecpp.units import Battery, battery_from

    in_units = any(v is not None for v in (args.battery, args.battery_wh, args.reserve, args.reserve_wh))
    if in_units and (args.max_energy is not None or args.min_energy is not None):
        raise ValueError("give the battery once: --battery / --battery-wh (a user's units) or --max-energy / "
                         "--min-energy (moves of one cell), not both")
    if args.wh_per_m is not None and args.battery_wh is None and args.battery is None and args.max_energy is None:
        raise ValueError("--wh-per-m converts --battery-wh; give the battery too")
    if in_units:
        return battery_from(args.cell_size, args.battery, args.reserve, args.battery_wh, args.reserve_wh,
                            args.wh_per_m)
    moves_full = 100.0 if args.max_energy is None else args.max_energy
    moves_reserve = 10.0 if args.min_energy is None else args.min_energy
    return Battery(moves_full * args.cell_size, moves_reserve * args.cell_size, args.wh_per_m,
                   moves=(moves_full, moves_reserve))


def train_planner(args: argparse.Namespace) -> int:
    """
    Train a learned planner the way the shipped one was made: the tour planner's walks on random 15x15 fields with a
    battery drawn from [35, 100] per episode, recorded as choices of the next cell (TargetChoice) and cloned into
    DiscreteSAC's actor, DAgger rounds (the model drives, the tour planner labels), then optionally Soft
    Actor-Critic on the shortening reward. Writes OUT/model.zip (signed) and OUT/config.yaml; plan with it by
    `sb3-ecpp plan --planner OUT/model.zip`.
    """
    from sb3_ecpp.planners.learned.training import train_learned_planner

    begin = time.perf_counter()
    train_learned_planner(args.timesteps, out=args.out, demonstrations=args.demonstrations,
                          pretrain_steps=args.pretrain_steps, dagger_rounds=args.dagger_rounds,
                          dagger_episodes=args.dagger_episodes, seed=args.seed, progress_bar=True)
    print(f"Trained in {time.perf_counter() - begin:.0f} s: {Path(args.out) / 'model.zip'}")
    print(f"Plan with it: sb3-ecpp plan --planner {Path(args.out) / 'model.zip'}")
    return 0


def plan(args: argparse.Namespace) -> int:
    """
    Plan one mission on a field with no training: a GeoJSON field (boundary, obstacles, chargers, base; see
    sb3_ecpp.fields), a map text file or a built-in map. Writes waypoints.csv, route.png and summary.txt, and for
    GeoJSON fields route.geojson (lon/lat) and route_local.geojson (metres in the field's UTM or projected CRS).
    With no FIELD it plans the example field shipped with the package.
    """
    from sb3_ecpp.envs import EnergyCoverageEnv
    from sb3_ecpp.files import replace_folder
    from sb3_ecpp.planners import PLANNERS, LearnedPlanner
    from sb3_ecpp.planners.walks import check_coverable, moves_per_charge
    from sb3_ecpp.route_picture import plot_route
    from sb3_ecpp.routes import plan_route, write_route_geojson, write_waypoints
    from sb3_ecpp.units import charge_rate_for, minutes, step_seconds

    georeference, field = None, None
    if args.field is None or _is_geojson(args.field):
        from sb3_ecpp.fields import example_field_path, read_field

        path = example_field_path() if args.field is None else Path(args.field)
        field = read_field(path, cell_size=args.cell_size, angle=args.angle, crs=args.crs,
                           drop_unreachable=args.drop_unreachable)
        grid_map, georeference, label = field.grid_map, field.georeference, path.name
        lon, lat = georeference.to_lonlat(*georeference.cell_centres(grid_map.shape[0] / 2, grid_map.shape[1] / 2))
        # said out loud, so that a field with its latitude and longitude swapped is noticed before it is driven
        location = (f"{abs(float(lat)):.5f} {'N' if lat >= 0 else 'S'}, {abs(float(lon)):.5f} "
                    f"{'E' if lon >= 0 else 'W'} ({georeference.crs})")
        print(f"Field {path.name}: centre {location}")
    else:
        grid_map, label = args.field, args.field
    battery = _battery(args)
    max_energy, min_energy = battery.env_energy(args.cell_size)
    seconds_per_step = step_seconds(args.cell_size, args.speed)
    charging = {} if args.charge_minutes is None else dict(
        charge_rate=charge_rate_for(max_energy, args.charge_minutes, seconds_per_step))
    env = EnergyCoverageEnv(map=grid_map, max_energy=max_energy, min_energy=min_energy, **charging)
    # every planner: a field the reserve makes infeasible is refused before planning, naming the cells
    check_coverable(env.grid_map, moves_per_charge(env.max_energy, env.energy_per_move, env.min_energy))
    learned = args.planner == "learned" or (args.planner not in PLANNERS and Path(args.planner).is_file())
    for flag, value in (("--samples", args.samples), ("--time-limit", args.time_limit)):
        if value and not learned:
            raise ValueError(f"{flag} is for the learned planner (--planner learned or a model .zip), "
                             f"not --planner {args.planner}")
    search = dict(samples=args.samples, seed=args.seed, time_limit=args.time_limit)
    if args.planner == "learned":
        planner = LearnedPlanner("learned-planner-v1", env, **search)
    elif args.planner in PLANNERS:
        planner = PLANNERS[args.planner](env, seed=args.seed)
    elif Path(args.planner).is_file():
        from sb3_ecpp.trust import check_model_zip, check_trusted

        check_model_zip(args.planner)
        check_trusted(args.planner, args.trust_model)
        planner = LearnedPlanner(args.planner, env, **search)
    else:
        raise ValueError(f"--planner {args.planner!r} is neither learned, a planner ({', '.join(PLANNERS)}) nor a "
                         "model file")
    n_rows, n_cols = env.grid_map.shape
    print(f"Planning {label} ({n_rows} x {n_cols} cells of {args.cell_size:g} m, {env.grid_map.n_free} to cover, "
          f"{len(env.grid_map.charger_cells)} chargers) with {args.planner}...")
    route = plan_route(planner, env, seed=args.seed, progress_bar=True)
    info = route.info
    names = ["waypoints.csv"] + (["route.geojson", "route_local.geojson"] if georeference is not None else [])
    names += ["route.png", "summary.txt"]
    rows = [
        ("coverage", f"{100 * info['coverage']:.1f} % ({info['cells_covered']}/{info['reachable_cells']} cells)"),
        ("success", info["success"]), ("violations", info["violations"]), ("stranded", info["stranded"]),
        ("length", f"{route.moves * args.cell_size:g} m ({route.moves} moves, {info['turns']} turns)"),
        ("battery", f"{battery.range_m:g} m of driving, {battery.reserve_m:g} m reserve"
                    + (f" ({battery.wh(battery.range_m):g} Wh, {battery.wh(battery.reserve_m):g} Wh)"
                       if battery.wh_per_m else "")),
        ("energy used", f"{info['energy_used'] * args.cell_size:g} m of driving"
                        + (f", {battery.wh(info['energy_used'] * args.cell_size):g} Wh" if battery.wh_per_m else "")),
        ("recharges", info["recharges"]),
        ("mission time", f"{minutes(info['mission_time'], seconds_per_step):.1f} min at {args.speed:g} m/s "
                         f"({info['mission_time']} steps, moves and charging)"),
        ("planning time", f"{route.planning_seconds:.2f} s"),
    ]
    if georeference is not None:
        rows.append(("location", location))
        rows.append(("CRS", f"{georeference.crs} (grid turned {georeference.angle:.1f} degrees from east)"))
    summary = [f"{args.planner} on {label} (E_max {env.max_energy:g} moves, cells of {args.cell_size:g} m):"]
    summary += [f"  {key:14s} {value}" for key, value in rows]

    def write(folder: Path) -> None:  # the route's files as one set: --out holds the old set or this one
        write_waypoints(route, folder / "waypoints.csv", args.cell_size, georeference)
        if georeference is not None:
            write_route_geojson(route, folder / "route.geojson", georeference, lonlat=True)
            write_route_geojson(route, folder / "route_local.geojson", georeference, lonlat=False)
        plot_route(route, env.grid_map, str(folder / "route.png"), args.cell_size, field,
                   title=f"{args.planner} on {env.grid_map.name or label}: {route.moves * args.cell_size:g} m, "
                         f"{info['recharges']} recharges, {info['turns']} turns",
                   legend=[f"battery {battery.range_m:g} m of driving ({battery.reserve_m:g} m reserve), cells of "
                           f"{args.cell_size:g} m, {100 * info['coverage']:.1f} % covered"])
        (folder / "summary.txt").write_text("\n".join(summary) + "\n")

    out = replace_folder(args.out, write)
    written = [out / name for name in names]
    print("\n".join(summary))
    print(f"Written: {', '.join(str(path) for path in written)}")
    return 0 if info["success"] else 1


def compare(args: argparse.Namespace) -> int:
    """
    Train DiscreteSAC on a map, evaluate it and every planner with the same code, compare with the paper.
    Each method's results are written as it finishes; --resume DIR picks an interrupted comparison up there.
    """
    import yaml

    from sb3_ecpp.comparison import compare_methods

    out = Path(args.out)
    settings_file = out / "compare.yaml"
    if args.resume:
        if not settings_file.exists():
            raise FileNotFoundError(f"--resume {out}: no compare.yaml there; is it the --out of a compare run?")
        settings = yaml.safe_load(settings_file.read_text())
        if not isinstance(settings, dict) or "env_kwargs" not in settings:
            raise ValueError(f"--resume {out}: compare.yaml holds no comparison settings")
        print(f"Resuming the comparison in {out}")
    else:
        settings = dict(env_kwargs=_env_kwargs(args), timesteps=args.timesteps, training_kwargs=_training_kwargs(args),
                        episodes=args.episodes, sac_episodes=args.sac_episodes, seed=args.seed,
                        map_label=_map_label(args), argv=sys.argv[1:])
        out.mkdir(parents=True, exist_ok=True)
        settings_file.write_text(yaml.safe_dump(settings, sort_keys=False))
        _tensorboard_hint(args.tensorboard_log)
        demos = args.demonstrations
        print(f"Training DiscreteSAC on {_map_label(args)} for {args.timesteps} steps"
              + (f", starting from {demos} greedy-planner episode{'s' if demos > 1 else ''}" if demos else "") + " ...")
    from sb3_ecpp.training import TrainingInterrupted

    try:
        rows, _ = compare_methods(settings["env_kwargs"], out, settings["timesteps"], settings["training_kwargs"],
                                  episodes=settings["episodes"], sac_episodes=settings["sac_episodes"],
                                  seed=settings["seed"], map_label=settings["map_label"],
                                  provenance=_provenance(settings["argv"]), progress_bar=True,
                                  trusted=args.trust_model)
    except TrainingInterrupted as stop:  # the whole comparison goes on from where it stopped
        raise TrainingInterrupted(stop.out, stop.step, stop.timesteps,
                                  resume_command=f"sb3-ecpp compare --resume {out}") from None
    print()
    print(f"{'method':14s} {'coverage %':>16s} {'violations':>14s} {'stranded':>7s} {'path':>16s}  paper (cov / viol)")
    for row in rows:
        print(f"{row['method']:14s} {row['coverage_pct']:>16s} {row['violations']:>14s} "
              f"{row['stranded_mean']:7.2f} {row['path_length']:>16s}  {row['paper_coverage_violations']}")
    print(f"\nWritten: {out / 'comparison.md'}, {out / 'comparison.csv'}, {out / 'comparison.png'}")
    return 0


def tune(args: argparse.Namespace) -> int:
    """Tune the reward weights psi (and optionally DiscreteSAC's settings) with Optuna; resumable by study name."""
    import json

    from sb3_ecpp.envs import EnergyCoverageEnv
    from sb3_ecpp.tuning import TuningConfig, run_study

    EnergyCoverageEnv(**_env_kwargs(args))  # a bad map or battery fails here, not once per trial
    try:
        overrides = json.loads(args.algo_overrides)
    except json.JSONDecodeError as error:
        raise ValueError(f"--algo-overrides is not JSON: {error}") from None
    if not isinstance(overrides, dict):
        raise ValueError(f"--algo-overrides must be a JSON object of DiscreteSAC settings, got {args.algo_overrides}")
    config = TuningConfig(env_kwargs=_env_kwargs(args), timesteps=args.timesteps, eval_episodes=args.eval_episodes,
                          n_evaluations=args.n_evaluations, seed=args.seed, tune_algorithm=args.tune_algorithm,
                          max_violations=args.max_violations, algo_overrides=overrides)
    study = run_study(args.study_name, args.storage, args.n_trials, config, out=args.out,
                      multi_objective=args.multi_objective, n_jobs=args.n_jobs, timeout=args.timeout)
    done = [t for t in study.trials if t.state.name == "COMPLETE"]
    print(f"Study {study.study_name!r}: {len(study.trials)} trials ({len(done)} complete); outputs in {args.out}")
    if args.multi_objective:
        for trial in study.best_trials:
            print(f"  Pareto: trial {trial.number} coverage {trial.values[0]:.1f} %, violations {trial.values[1]:.1f}"
                  f"  {trial.params}")
    elif done:
        print(f"  best so far: {study.best_trial.params} -> coverage {study.best_value:.1f} %")
    print(f"Dashboard: optuna-dashboard {args.storage or 'sqlite:///' + str(Path(args.out).resolve() / 'study.db')}")
    if not done:
        failed = [t for t in study.trials if t.state.name == "FAIL"]
        reason = failed[-1].system_attrs.get("fail_reason") if failed else None
        raise ValueError(f"no trial of study {study.study_name!r} completed ({len(failed)} failed"
                         + (f"; the last: {reason}" if reason else "") + ")")
    return 0


def _add_trust_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trust-model", action="store_true",
                   help="load a model zip or checkpoint that this sb3-ecpp did not write. SB3 zips and replay "
                        "buffers are pickles: loading one runs any code it carries, so give this only for files you "
                        "trust (the package's own files carry a signature and need no flag)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="sb3-ecpp",
        description="Energy-aware coverage path planning with Stable-Baselines3: environments, DiscreteSAC, planners. "
                    "Without a command, runs 'compare' on Map 1. Errors are one line; add --debug for the "
                    "traceback.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("compare", help="train DiscreteSAC, evaluate it and every planner, compare with the paper",
                       description=compare.__doc__)
    _add_env_arguments(p)
    _add_training_arguments(p, COMPARE_TIMESTEPS)
    p.add_argument("--episodes", type=EPISODES, default=20, help="evaluation episodes per planner (default: 20)")
    p.add_argument("--sac-episodes", type=EPISODES, default=5, help="evaluation episodes of DiscreteSAC (default: 5)")
    p.add_argument("--out", default="ecpp_output/compare", help="output folder (default: ecpp_output/compare)")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out")
    p.add_argument("--resume", metavar="DIR", default=None,
                   help="finish the interrupted comparison in DIR (its --out) with its own settings: the training "
                        "resumes from its latest checkpoint, methods already evaluated are read back")
    _add_trust_argument(p)
    p.set_defaults(func=compare)

    p = sub.add_parser("plan", help="plan a mission on a field: waypoints, route picture, summary",
                       description=plan.__doc__)
    p.add_argument("field", nargs="?", default=None,
                   help="a GeoJSON field (.geojson), a map text file or a built-in map (map1, map2, map3, "
                        "paper_example); default: the example field shipped with the package")
    p.add_argument("--planner", default="tour",
                   help="tour, tour_quality, greedy, field (straight lanes and U-turns, cut into sorties: for real "
                        "fields of 1-10 ha), learned (the shipped policy, no training), another planner, or a "
                        "learned planner's model .zip (default: tour)")
    p.add_argument("--samples", type=SAMPLES, default=0,
                   help="learned planner: walks sampled from the policy besides its first, the shortest kept "
                        "(7 gives shorter paths at about eight times the planning time; default: 0)")
    p.add_argument("--time-limit", type=POSITIVE, default=None,
                   help="learned planner: seconds of planning, sampling walks (up to --samples) while another fits; "
                        "the first walk is always planned (default: no limit)")
    p.add_argument("--battery", type=POSITIVE, default=None, metavar="METRES",
                   help="the battery as metres of driving on a full charge (converted with --cell-size)")
    p.add_argument("--reserve", type=NON_NEGATIVE, default=None, metavar="METRES",
                   help="with --battery: metres of driving kept in reserve (default: 10 cells)")
    p.add_argument("--battery-wh", type=POSITIVE, default=None, metavar="WH",
                   help="the battery in Wh (needs --wh-per-m)")
    p.add_argument("--wh-per-m", type=POSITIVE, default=None, metavar="WH",
                   help="Wh one metre of driving takes (with --battery-wh; the summary then reports Wh)")
    p.add_argument("--reserve-wh", type=NON_NEGATIVE, default=None, metavar="WH",
                   help="with --battery-wh: Wh kept in reserve (default: 10 cells of driving)")
    p.add_argument("--speed", type=POSITIVE, default=1.0, metavar="M/S",
                   help="driving speed for the mission time in minutes (default: 1 m/s)")
    p.add_argument("--charge-minutes", type=POSITIVE, default=None, metavar="MIN",
                   help="minutes an empty battery takes to charge full (default: the env's charge rate, 5 energy "
                        "units per move's time)")
    p.add_argument("--max-energy", type=POSITIVE, default=None,
                   help="the battery in the env's units, moves of one cell (default: 100; --battery says it in "
                        "metres)")
    p.add_argument("--min-energy", type=NON_NEGATIVE, default=None,
                   help="the reserve in moves of one cell (default: 10)")
    p.add_argument("--cell-size", type=POSITIVE, default=1.0, help="cell width in metres (default: 1)")
    p.add_argument("--angle", type=_angle, default="auto",
                   help="GeoJSON fields: the grid's column direction in degrees counter-clockwise from east, or "
                        "'auto' along the field's long side (default: auto)")
    p.add_argument("--crs", default=None,
                   help="GeoJSON fields: the CRS of the coordinates when the file has no 'crs' member (default: "
                        "WGS84 lon/lat), e.g. EPSG:32631")
    p.add_argument("--drop-unreachable", action="store_true",
                   help="GeoJSON fields: leave out free cells that obstacles cut off from the base (default: error)")
    p.add_argument("--seed", type=COUNT, default=0, help="random seed (default: 0)")
    p.add_argument("--out", default="ecpp_output/plan", help="output folder (default: ecpp_output/plan)")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out")
    _add_trust_argument(p)
    p.set_defaults(func=plan)

    p = sub.add_parser("train", help="train an agent on a map", description=train.__doc__)
    p.add_argument("--algo", default="discrete_sac", choices=["discrete_sac", "dqn", "qrdqn", "ppo", "maskable_ppo"],
                   help="algorithm (default: discrete_sac); dqn, qrdqn and ppo train behind a SafetyShield")
    _add_env_arguments(p)
    _add_training_arguments(p, TRAIN_TIMESTEPS, resumable=True)
    p.add_argument("--eval-episodes", type=EPISODES, default=5, help="evaluation episodes after training (default: 5)")
    p.add_argument("--out", default="ecpp_output/train", help="output folder (default: ecpp_output/train)")
    p.add_argument("--overwrite", action="store_true", help="replace the results already in --out")
    p.add_argument("--resume", metavar="DIR", default=None,
                   help="continue the interrupted run in DIR (its --out) to its total steps, with its own settings; "
                        "with --timesteps N, any run there (a complete one too) to N steps in all")
    _add_trust_argument(p)
    p.set_defaults(func=train)

    p = sub.add_parser("evaluate", help="evaluate a planner or a trained model", description=evaluate_command.__doc__)
    p.add_argument("--method", default="greedy",
                   help="rrt, pso, aco, greedy, boustrophedon, random_safe, or a model .zip / run folder (default: greedy)")
    _add_env_arguments(p)
    p.add_argument("--episodes", type=EPISODES, default=20, help="episodes (default: 20)")
    p.add_argument("--device", default="auto", help="torch device for models (default: auto)")
    _add_trust_argument(p)
    p.set_defaults(func=evaluate_command)

    p = sub.add_parser("tune", help="tune the reward weights with Optuna", description=tune.__doc__)
    _add_env_arguments(p)
    p.add_argument("--study-name", default="ecpp-psi", help="study name; an existing study is resumed (default: ecpp-psi)")
    p.add_argument("--storage", default=None,
                   help="sqlite:///file.db, postgresql://..., or a journal file path ending in .log "
                        "(default: OUT/study.db)")
    p.add_argument("--n-trials", type=TRIALS, default=20, help="trials to run in this process (default: 20)")
    p.add_argument("--n-jobs", type=THREADS, default=1, help="parallel trials in this process (default: 1)")
    p.add_argument("--timeout", type=POSITIVE, default=None,
                   help="stop starting new trials after this many seconds (default: none)")
    p.add_argument("--timesteps", type=TIMESTEPS, default=20_000, help="training steps per trial (default: 20000)")
    p.add_argument("--eval-episodes", type=EPISODES, default=3, help="evaluation episodes (default: 3)")
    p.add_argument("--n-evaluations", type=EPISODES, default=4, help="evaluations per trial, for pruning (default: 4)")
    p.add_argument("--tune-algorithm", action="store_true",
                   help="also tune learning rates, gamma, tau and the target-entropy ratio")
    p.add_argument("--multi-objective", action="store_true",
                   help="maximise coverage and minimise violations; report the Pareto front")
    p.add_argument("--max-violations", type=NON_NEGATIVE, default=0.0,
                   help="constraint: mean violations per episode allowed (default: 0)")
    p.add_argument("--algo-overrides", default="{}", help="JSON of fixed DiscreteSAC settings (default: {})")
    p.add_argument("--out", default="ecpp_output/tune", help="output folder (default: ecpp_output/tune)")
    p.set_defaults(func=tune)

    p = sub.add_parser("train-planner", help="train a learned planner: clone the tour planner, DAgger, optional RL",
                       description=train_planner.__doc__)
    p.add_argument("--demonstrations", type=DEMONSTRATIONS, default=800,
                   help="tour-guide episodes on random 15x15 fields to clone (default: 800; about 10 min)")
    p.add_argument("--pretrain-steps", type=STEPS, default=20_000,
                   help="behaviour-cloning steps of the actor, after the demonstrations and each DAgger round "
                        "(default: 20000)")
    p.add_argument("--dagger-rounds", type=COUNT, default=1,
                   help="rounds in which the model drives and the tour guide labels its choices (default: 1)")
    p.add_argument("--dagger-episodes", type=EPISODES, default=40, help="episodes per DAgger round (default: 40)")
    p.add_argument("--timesteps", type=STEPS, default=0,
                   help="Soft Actor-Critic decisions after the cloning, with the cloning term kept (default: 0, the "
                        "shipped policy's; see benchmarks/results/beat_greedy.md)")
    p.add_argument("--seed", type=COUNT, default=0, help="random seed (default: 0)")
    p.add_argument("--out", default="runs/learned_planner", help="output folder (default: runs/learned_planner)")
    p.add_argument("--overwrite", action="store_true", help="replace a run already in --out")
    p.add_argument("--threads", type=THREADS, default=1, help="torch CPU threads (default: 1)")
    p.set_defaults(func=train_planner)

    p = sub.add_parser("demo", help="run a random-but-safe policy on a map and draw its path", description=demo.__doc__)
    _add_env_arguments(p)
    p.add_argument("--out", default="ecpp_output", help="folder for the picture (default: ecpp_output)")
    p.set_defaults(func=demo)
    return parser


def _check_out(args: argparse.Namespace) -> None:
    """Refuse an ``--out`` that cannot be written, or that holds another run's results, before any work."""
    from sb3_ecpp.files import MARKER, check_output_folder

    out = check_output_folder(args.out)  # not a system folder, a link or a file
    if getattr(args, "overwrite", True) is False and out.is_dir() and any(out.iterdir()):
        raise ValueError(f"--out {out} already holds results; pass --overwrite to replace them, or choose another "
                         "--out")
    if args.func is plan and out.is_dir() and any(out.iterdir()) and not (out / MARKER).exists():
        raise ValueError(f"--out {out} holds files that sb3-ecpp plan did not write; --overwrite replaces only a "
                         "folder of an earlier plan: choose an empty or new folder")
    for attempt in range(3):
        try:
            out.mkdir(parents=True, exist_ok=True)
            probe = out / f".sb3-ecpp-write-test-{os.getpid()}"
            probe.write_text("")
            # another worker of the same study may have swapped in its results since: the probe left with the old
            # folder, which that worker removes
            probe.unlink(missing_ok=True)
            return
        except OSError as error:
            if isinstance(error, FileNotFoundError) and attempt < 2:
                continue  # the folder was being replaced by such a worker: look again
            raise ValueError(f"--out {out} cannot be written: {error.strerror or error}") from None


def _check_tensorboard_log(args: argparse.Namespace) -> None:
    """Refuse a ``--tensorboard-log`` that cannot be a folder before any training starts."""
    folder = getattr(args, "tensorboard_log", None)
    if not folder:
        return
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--tensorboard-log {folder} cannot be a folder: {error.strerror or error}") from None


def _check_device(args: argparse.Namespace) -> None:
    device = getattr(args, "device", "auto")
    if device == "auto":
        return
    import torch

    try:
        torch.device(device)
    except (RuntimeError, ValueError):
        raise ValueError(f"--device {device!r} is not a torch device; use auto, cpu or cuda") from None
    if torch.device(device).type not in ("cpu", "cuda", "mps"):
        raise ValueError(f"--device {device!r} cannot train or run a model; use auto, cpu or cuda")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"--device {device}: no CUDA device here; use auto or cpu")


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--debug"):
        argv = ["compare"] + argv
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    args = parser.parse_args(argv)
    _resolve_paper_settings(args)
    try:
        _check_device(args)
        if getattr(args, "threads", None):
            import torch

            torch.set_num_threads(args.threads)
        if getattr(args, "resume", None):
            args.out = args.resume  # the run's own folder, which holds its results so far
        elif getattr(args, "out", None) is not None:
            _check_out(args)
        _check_tensorboard_log(args)
        return args.func(args)
    except KeyboardInterrupt as stop:
        parser.exit(130, f"sb3-ecpp: interrupted{': ' + str(stop) if str(stop) else ''}\n")
    except Exception as error:  # one line for the user; the traceback with --debug
        if type(error).__name__ == "TrainingInterrupted":  # saved; the message says how to resume
            parser.exit(130, f"sb3-ecpp: {error}\n")
        if debug:
            raise
        message = str(error) or type(error).__name__
        if not isinstance(error, (ValueError, FileNotFoundError, TypeError)):
            message = f"{type(error).__name__}: {message}"
        parser.exit(2, f"sb3-ecpp: error: {message.splitlines()[0]} (run with --debug for the traceback)\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
