"""Bad arguments to the benchmark scripts are refused before any work starts, naming the flag."""

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from sb3_ecpp.files import latest_checkpoint_set

def stopped_at(n_calls, checkpoint_class):
    """A subclass of a benchmark's checkpoint callback that saves as usual, then stops training (Ctrl-C) at step
    ``n_calls``."""

    class Stopped(checkpoint_class):
        def _on_step(self) -> bool:
            super()._on_step()
            if self.n_calls == n_calls:
                raise KeyboardInterrupt
            return True

    return Stopped


BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.mark.parametrize("arguments, message", [
    (["--maps", "map1", "no_such_map"], "--maps no_such_map: 'no_such_map' is neither a built-in map"),
    (["--maps", "map1", "--timesteps", "0"], "--timesteps must be a whole number >= 1, got 0"),
    (["--train-freq", "-1"], "--train-freq must be a whole number >= 1, got -1"),
    (["--target-entropy-ratio", "lin_0.5_0.1"], "--target-entropy-ratio: target_entropy_ratio 'lin_0.5_0.1' is neither"),
    (["--target-entropy-ratio", "lin_0.5_0_0.5"], "--target-entropy-ratio must stay in (0, 1], got lin_0.5_0_0.5"),
])
def test_paper_system_refuses_bad_arguments(arguments, message, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import paper_system

    monkeypatch.setattr(sys, "argv", ["paper_system.py", *arguments])
    with pytest.raises(SystemExit) as stopped:  # argparse's exit: status 2 and one line on stderr
        paper_system.main()
    assert stopped.value.code == 2
    assert message in capsys.readouterr().err
    assert not (BENCHMARKS / "runs" / "paper_system" / "no_such_map_paper_tf1_seed0").exists()


def test_paper_system_names_each_change_and_keeps_the_old_run_names(monkeypatch):
    """A run folder is how a stopped run is found again: the runs made before a flag existed keep their names."""
    import argparse

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import paper_system

    plain = dict(extractor="fast", masks=False, energy=False, view="global", train_freq=4, seed=0,
                 dsac_variant="soft", target_entropy_ratio=None)
    assert paper_system.run_name("map1", argparse.Namespace(**plain)) == "map1_fast_tf4_seed0"
    assert paper_system.run_name("map1", argparse.Namespace(**{**plain, "masks": True})) == "map1_fast_masks_tf4_seed0"
    changed = argparse.Namespace(**{**plain, "energy": True, "dsac_variant": "centred_epsilon_greedy"})
    assert paper_system.run_name("map2", changed) == "map2_fast_energy_tf4_seed0_centred_epsilon_greedy"
    egocentric = argparse.Namespace(**{**plain, "view": "egocentric"})
    assert paper_system.run_name("map1", egocentric) == "map1_fast_egocentric_tf4_seed0"
    annealed = argparse.Namespace(**{**plain, "target_entropy_ratio": "lin_0.5_0.1_0.5"})
    assert paper_system.run_name("map3", annealed) == "map3_fast_tf4_seed0_ratio-lin_0.5_0.1_0.5"
    variants = paper_system.learner_variants()
    assert "centred_epsilon_greedy" in variants and "soft" in variants and "munchausen_critic_layer_norm" in variants
    # only critic options: the paper's extractor is never replaced
    assert all(set(v.get("policy_kwargs", {})) <= {"critic_layer_norm"} for v in variants.values())


def test_paper_system_adds_a_variants_critic_options_to_the_papers_network(monkeypatch):
    import argparse

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import paper_system

    args = argparse.Namespace(extractor="fast", masks=True, energy=False, view="egocentric", train_freq=4, seed=0,
                              dsac_variant="munchausen_critic_layer_norm_epsilon_greedy", eval_freq=5000,
                              timesteps=1000, target_entropy_ratio=None)
    settings = paper_system.new_run_config("map1", args).hyperparameters()
    plain = paper_system.new_run_config("map1", argparse.Namespace(**{**vars(args), "dsac_variant": "soft"}))
    paper_network = plain.hyperparameters()["policy_kwargs"]
    assert "critic_layer_norm" not in paper_network
    assert settings["policy_kwargs"] == {**paper_network, "critic_layer_norm": True}
    assert settings["munchausen_coef"] == 0.9 and settings["exploration"] == "epsilon_greedy"
    assert settings["use_masking"] is True and settings["train_freq"] == 4


def test_paper_system_keeps_an_annealed_entropy_target_as_written_and_builds_its_schedule(monkeypatch):
    """config.yaml (safe YAML) holds the ratio as the command wrote it; the constructor gets SB3's LinearSchedule."""
    import argparse

    import yaml
    from stable_baselines3.common.utils import LinearSchedule

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import paper_system

    args = argparse.Namespace(extractor="fast", masks=True, energy=False, view="egocentric", train_freq=4, seed=0,
                              dsac_variant="soft", eval_freq=5000, timesteps=1000, target_entropy_ratio="lin_0.5_0.1_0.5")
    config = paper_system.new_run_config("map1", args)
    assert yaml.safe_load(yaml.safe_dump(config.to_dict()))["overrides"]["target_entropy_ratio"] == "lin_0.5_0.1_0.5"
    ratio = config.hyperparameters()["target_entropy_ratio"]
    assert isinstance(ratio, LinearSchedule)
    assert [round(ratio(p), 6) for p in (1.0, 0.75, 0.5, 0.0)] == [0.5, 0.3, 0.1, 0.1]
    plain = paper_system.new_run_config("map1", argparse.Namespace(**{**vars(args), "target_entropy_ratio": None}))
    assert plain.hyperparameters()["target_entropy_ratio"] == 0.5  # the paper preset's


def test_paper_system_goes_on_with_a_complete_run_only_below_the_commands_budget(tmp_path, monkeypatch):
    """A run complete at 3 episodes and 500 steps (an earlier command's budget) goes on under a larger one."""
    import argparse

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import paper_system

    latest = tmp_path / "checkpoints" / "step-000000000500"
    latest.mkdir(parents=True)
    (latest / "state.yaml").write_text("step: 500\n")
    (tmp_path / "episodes.csv").write_text("timestep,episode\n100,1\n300,2\n480,3\n")
    budget = lambda episodes, timesteps: argparse.Namespace(episodes=episodes, timesteps=timesteps)  # noqa: E731
    assert paper_system.within_budget(tmp_path, latest, budget(600, 1000))
    assert not paper_system.within_budget(tmp_path, latest, budget(3, 1000))  # its episodes are done
    assert not paper_system.within_budget(tmp_path, latest, budget(600, 500))  # its steps are done
    assert not paper_system.within_budget(tmp_path, None, budget(600, 1000))  # no checkpoint to go on from


def test_classic_benchmark_refuses_a_ratio_that_is_neither_a_number_nor_a_schedule():
    result = subprocess.run([sys.executable, "discrete_sac_classic.py", "--target-entropy-ratio", "0.1", "lin_0.5_x"],
                            cwd=BENCHMARKS, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "'lin_0.5_x' is neither a number nor lin_START_END_FRACTION" in result.stderr
    assert "Traceback" not in result.stderr


def test_classic_benchmark_refuses_lunarlander_without_box2d(monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import importlib.util

    import discrete_sac_classic as classic

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "Box2D" else find_spec(name, *a))
    monkeypatch.setattr(sys, "argv", ["discrete_sac_classic.py", "--tasks", "LunarLander-v3"])
    with pytest.raises(SystemExit) as stopped:
        classic.main()
    assert stopped.value.code == 2
    assert 'LunarLander-v3 needs Box2D: pip install "gymnasium[box2d]"' in capsys.readouterr().err


@pytest.mark.parametrize("script, arguments, message", [
    ("teacher_routing.py", ["--routing", "0"], "--routing > 0"),
    ("train_learned_planner.py", ["--teacher-routing", "-1"], "--teacher-routing must be >= 0 seconds, got -1"),
    ("finetune_learned_planner.py", ["--timesteps", "0"], "--timesteps must be > 0, got 0"),
])
def test_teacher_scripts_refuse_bad_routing_times(script, arguments, message):
    result = subprocess.run([sys.executable, script, *arguments], cwd=BENCHMARKS, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("episodes_on_record", [True, False])
def test_classic_benchmark_run_goes_on_from_its_checkpoint(tmp_path, monkeypatch, capsys, episodes_on_record):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import discrete_sac_classic as classic

    monkeypatch.setattr(classic, "CHECKPOINTS", tmp_path)
    monkeypatch.setattr(classic, "CHECKPOINT_EVERY", 100)
    small = dict(n_timesteps=300, learning_starts=50, batch_size=16, buffer_size=1_000,
                 policy_kwargs=dict(net_arch=[8]))
    monkeypatch.setattr(classic, "settings", lambda *args: dict(small))
    trained_steps = []
    monkeypatch.setattr(classic, "evaluate_policy",
                        lambda model, env, **kwargs: (trained_steps.append(model.num_timesteps), (1.0, 0.0))[1])

    StoppedAt150 = stopped_at(150, classic.RunCheckpoint)

    original = classic.RunCheckpoint
    monkeypatch.setattr(classic, "RunCheckpoint", StoppedAt150)
    with pytest.raises(KeyboardInterrupt):
        classic.run("CartPole-v1", "dqn", 0, "0.1", "zoo_dqn")
    folder = classic.checkpoint_folder("CartPole-v1", "dqn", 0, "0.1", "zoo_dqn")
    latest = latest_checkpoint_set(folder)
    assert "step: 150\n" in (latest / "state.yaml").read_text()  # saved at the stop, not at step 100
    episodes_before_stop = len(yaml.safe_load((latest / "train_episodes.yaml").read_text()))
    if not episodes_on_record:  # a checkpoint from before the benchmark kept its training episodes
        (latest / "train_episodes.yaml").unlink()

    monkeypatch.setattr(classic, "RunCheckpoint", original)
    row = classic.run("CartPole-v1", "dqn", 0, "0.1", "zoo_dqn")
    assert "resuming at step 150 of 300" in capsys.readouterr().out
    # Resumed mid-way through a rollout of DQN's train_freq (4), it may end up to 3 steps past the budget.
    assert trained_steps[0] == trained_steps[1] and 300 <= trained_steps[0] < 304 and row["timesteps"] == 300
    if episodes_on_record:
        assert row["train_episodes"] > episodes_before_stop > 0 and float(row["best_train_return"]) > 0
        assert len(row["train_curve"].split(" / ")) == 10
    else:  # part of the training episodes is unknown: no summary of them rather than a wrong one
        assert row["train_episodes"] == row["best_train_return"] == row["train_curve"] == ""
    assert not folder.exists()  # a finished run leaves no checkpoint behind


def test_classic_benchmark_adds_new_columns_to_an_older_runs_file(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import discrete_sac_classic as classic

    runs_file = tmp_path / "runs.csv"
    runs_file.write_text("task,algo,target_entropy_ratio,settings,seed,timesteps,final_return,wall_s,steps_per_s\n"
                         "CartPole-v1,dqn,,zoo,0,50000,500.0,72,695\n")
    raw = classic.read_runs(runs_file)
    assert raw[0]["final_return"] == "500.0" and raw[0]["best_train_return"] == ""
    assert runs_file.read_text().splitlines()[0] == ",".join(classic.RUN_COLUMNS)
    assert classic.summarize(raw)[0]["best_train_per_seed"] == "-"


def test_training_curve_averages_the_episodes_ending_in_each_tenth(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import discrete_sac_classic as classic

    episodes = [[5, -10.0], [10, -20.0], [15, -30.0], [100, 50.0]]
    assert classic.training_curve(episodes, 100) == "-15 / -30 / - / - / - / - / - / - / - / 50"
    assert classic.training_columns([], 100)["train_curve"] == ""


def test_classic_curves_draw_the_zoo_files_entry_and_dqn_only(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import discrete_sac_classic as classic

    curve = " / ".join(["-50", "-"] + ["100"] * 8)
    row = dict(task="Acrobot-v1", algo="discrete_sac", target_entropy_ratio="0.1", timesteps="1000", train_curve=curve)
    chosen = f"zoo_dqn/{classic.ZOO_CHOICES['Acrobot-v1']}"
    raw = [dict(row, settings=chosen, seed="1"), dict(row, settings=chosen, seed="0"),
           dict(row, settings="zoo_dqn/soft", seed="0"),  # not the Zoo file's entry
           dict(row, settings=chosen, seed="2", train_curve=""),  # a run from before curves were recorded
           dict(row, algo="dqn", target_entropy_ratio="", settings="zoo", seed="3")]
    drawn = classic.plot_training_curves(raw, tmp_path / "curves.png")
    assert drawn["Acrobot-v1"] == ["discrete_sac 0", "discrete_sac 1", "dqn 3"]
    assert drawn["CartPole-v1"] == [] and (tmp_path / "curves.png").stat().st_size > 0


def test_stability_benchmark_run_resumes_from_its_checkpoint_set_and_reports(tmp_path, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import discrete_sac_stability as stability
    from sb3_ecpp import DiscreteSAC

    for name, value in (("RUNS", tmp_path / "runs"), ("RESULTS", tmp_path), ("CHECKPOINT_EVERY", 100),
                        ("RUNS_FILE", tmp_path / "runs.csv"), ("CURVES_FILE", tmp_path / "curves.csv")):
        monkeypatch.setattr(stability, name, value)

    def tiny(options):
        model = DiscreteSAC("MlpPolicy", "CartPole-v1", learning_starts=50, batch_size=16, buffer_size=1_000,
                            policy_kwargs=dict(net_arch=[8]), seed=0, **options)
        return model, 300, lambda m: float(m.num_timesteps)

    StoppedAt150 = stopped_at(150, stability.LatestCheckpoint)

    original = stability.LatestCheckpoint
    monkeypatch.setattr(stability, "LatestCheckpoint", StoppedAt150)
    with pytest.raises(KeyboardInterrupt):
        stability.run_one("tiny", "tiny_seed0", "default", tiny)
    latest = latest_checkpoint_set(tmp_path / "runs" / "tiny_seed0_default")
    assert yaml.safe_load((latest / "state.yaml").read_text())["step"] == 150  # saved at the stop
    monkeypatch.setattr(stability, "LatestCheckpoint", original)
    row = stability.run_one("tiny", "tiny_seed0", "default", tiny)
    assert "resuming at step 150" in capsys.readouterr().out
    assert row["timesteps"] >= 300 and ("tiny_seed0", "default") in stability.finished_runs()
    curves = stability.read_rows(tmp_path / "curves.csv")
    steps = [int(r["step"]) for r in curves if r["step"]]
    assert steps == sorted(steps) and min(steps) < 150 < max(steps)  # both segments, in step order
    monkeypatch.setattr(stability, "write_results",
                        lambda name, *args, **kwargs: (tmp_path / f"{name}.md").write_text("t"))
    stability.report()
    assert (tmp_path / "discrete_sac_stability.png").exists() and (tmp_path / "discrete_sac_stability.md").exists()


@pytest.mark.slow
def test_learned_planner_fine_tuning_keeps_the_best_validation_walk_and_resumes(tmp_path):
    small = ["--demonstrations", "10", "--demonstrations-dir", str(tmp_path / "demonstrations"), "--eval-freq", "300",
             "--val-fields", "2", "--learning-starts", "100", "--actor-learning-starts", "200", "--out",
             str(tmp_path / "run")]
    first = subprocess.run([sys.executable, "finetune_learned_planner.py", "--timesteps", "300", *small],
                           cwd=BENCHMARKS, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    second = subprocess.run([sys.executable, "finetune_learned_planner.py", "--timesteps", "600", *small],
                            cwd=BENCHMARKS, capture_output=True, text=True, timeout=300)
    assert second.returncode == 0, second.stderr
    assert "resuming at step 300" in second.stdout
    rows = (tmp_path / "run" / "curve.csv").read_text().splitlines()
    assert rows[0].startswith("step,vs_greedy") and [r.split(",")[0] for r in rows[1:]] == ["0", "300", "600"]
    assert rows[1].endswith(",1")  # the clone is the first best
    assert (tmp_path / "run" / "best_model.zip").exists() and (tmp_path / "run" / "best_model.zip.sig").exists()


@pytest.mark.parametrize("variant", ["munchausen", "munchausen_critic_layer_norm"])
def test_fine_tuning_starts_from_the_clones_actor_with_a_variants_critics(variant, monkeypatch):
    """A variant that changes only the critics (layer norm) still starts from the clone's actor."""
    import argparse

    import torch as th

    from sb3_ecpp.envs import EnergyCoverageEnv
    from sb3_ecpp.planners import LearnedPlanner
    from sb3_ecpp.planners.learned.training import make_target_env

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import finetune_learned_planner

    flags = ("actor_learning_starts", "ent_coef", "learning_rate", "critic_learning_rate", "bc_coef",
             "learning_starts", "train_freq")
    args = argparse.Namespace(dsac_variant=variant, seed=0, start="learned-planner-v1", **dict.fromkeys(flags))
    model = finetune_learned_planner.build(args, make_target_env())
    clone = LearnedPlanner("learned-planner-v1", EnergyCoverageEnv(map="map1")).model
    ours, theirs = model.actor.state_dict(), clone.actor.state_dict()
    assert ours.keys() == theirs.keys() and all(th.equal(ours[k], theirs[k]) for k in ours)
    assert model.policy.critic_layer_norm == variant.endswith("layer_norm")
    assert model.munchausen_coef == 0.9


def test_masked_identity_seeds_counts_states_whose_right_action_was_tried_and_summarises(tmp_path, monkeypatch):
    import numpy as np

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import masked_identity_seeds as mis

    states = np.array([0, 0, 1, 2, 2, 69])
    actions = np.array([1, 0, 3, 2, 2, 0])  # right in states 0 and 2 (twice): 2 of 70 states
    assert mis.right_tried_pct(states.reshape(-1, 1, 1), actions.reshape(-1, 1, 1)) == pytest.approx(200 / 70)
    # visits 2, 1, 2 and 1 (states 0, 1, 2, 69), none elsewhere: each is missed with probability (14 / 15) ** n
    expected = 100 * (2 * (1 - (14 / 15) ** 2) + 2 * (1 - 14 / 15)) / 70
    assert mis.uniform_tried_pct(states.reshape(-1, 1, 1)) == pytest.approx(expected)
    assert mis.uniform_tried_pct(np.repeat(np.arange(70), 10_000)) == pytest.approx(100.0)
    monkeypatch.setattr(mis, "RUNS_CSV", tmp_path / "runs.csv")
    old_fields = [f for f in mis.FIELDS if f != "uniform_pct"]  # a runs file from before the column
    mis.append_row(mis.RUNS_CSV, dict(algo="maskable_ppo", variant="default", seed=1, score="80.0", tried_pct="85.0",
                                      seconds="1.0"), old_fields)
    for seed, score in ((32, "95.0"), (0, "90.0")):
        mis.append_run(dict(algo="maskable_ppo", variant="default", seed=seed, score=score, tried_pct="85.0",
                            uniform_pct="86.0", seconds="1.0"))
    assert [r["uniform_pct"] for r in mis.read_rows(mis.RUNS_CSV)] == ["", "86.0", "86.0"]
    written = {}
    monkeypatch.setattr(mis, "write_results", lambda name, title, rows, columns, notes: written.update(rows=rows))
    mis.summarise()
    (row,) = written["rows"]
    assert row["seed_32"] == "95.0" and row["other_seeds"] == 2 and row["other_mean"] == "85.0"
    assert row["reach_90"] == "2 of 3" and row["per_seed"] == "95.0 / 90.0 / 80.0"
    assert row["uniform_pct"] == "86.0 / 86.0 / ?"


def test_every_flag_of_every_benchmark_script_says_what_it_does_in_its_help():
    import ast

    silent = []
    for script in sorted(BENCHMARKS.glob("*.py")):
        for node in ast.walk(ast.parse(script.read_text())):
            if (isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "add_argument"
                    and not any(keyword.arg == "help" for keyword in node.keywords)):
                silent.append(f"{script.name}:{node.lineno} {ast.unparse(node.args[0]) if node.args else '?'}")
    assert len(list(BENCHMARKS.glob("*.py"))) > 10  # the scripts were found
    assert silent == [], f"flags without help: {silent}"


def grid_of_subplots_drawn(plt, monkeypatch) -> dict:
    """A dict that holds, once a picture is drawn, the rows and columns its ``plt.subplots`` call asked for."""
    drawn = {}
    real_subplots = plt.subplots

    def subplots(*args, **kwargs):
        drawn["shape"] = args
        return real_subplots(*args, **kwargs)

    monkeypatch.setattr(plt, "subplots", subplots)
    return drawn


def test_paper_system_report_draws_one_column_per_map_and_keeps_every_episode(tmp_path, monkeypatch):
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import _common
    import paper_system

    results, runs = tmp_path / "results", tmp_path / "runs"
    results.mkdir()
    for run in ("map1_fast_tf4_seed0", "map2_fast_tf4_seed0", "map2_fast_masks_tf4_seed0"):
        (runs / run).mkdir(parents=True)
        (runs / run / "config.yaml").write_text("status: running\n")
        with open(runs / run / "episodes.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=paper_system.EPISODE_COLUMNS)
            writer.writeheader()
            for episode in range(30):
                writer.writerow({**{k: 0 for k in paper_system.EPISODE_COLUMNS}, "episode": episode,
                                 "timestep": 100 * (episode + 1), "coverage": 0.5, "return": -1.0})
    monkeypatch.setattr(paper_system, "RESULTS", results)
    monkeypatch.setattr(_common, "RESULTS", results)
    monkeypatch.setattr(paper_system, "RUNS", runs)
    drawn = grid_of_subplots_drawn(plt, monkeypatch)
    paper_system.report()
    assert drawn["shape"] == (2, 2)  # coverage and return rows, one column per map (map1, map2)
    assert (results / "paper_system.png").stat().st_size > 0
    with open(results / paper_system.EPISODES_FILE) as f:
        assert len(list(csv.DictReader(f))) == 90
    table = (results / "paper_system.md").read_text()
    assert "map2_fast_masks_tf4_seed0 | running | 30 | 3000" in table


def test_stability_variants_picture_draws_a_row_per_case_run_at_several_settings(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import discrete_sac_stability as stability

    monkeypatch.setattr(stability, "RESULTS", tmp_path)
    keys = [key for _, key in stability.VARIANT_PANELS]
    curves = [dict(run=run, variant=variant, step=str(step), **{key: str(step * 0.1) for key in keys})
              for run, variant in (("her_seed0", "default"), ("her_seed0", "munchausen"), ("her_seed1", "default"),
                                   ("her_seed1", "munchausen"), ("acrobot_seed1", "default"))
              for step in range(1, 4)]
    drawn = grid_of_subplots_drawn(plt, monkeypatch)
    stability.plot_variants(plt, curves)
    # her's first seed alone (acrobot was run at one setting), a panel per value
    assert drawn["shape"] == (1, len(stability.VARIANT_PANELS))
    assert (tmp_path / "discrete_sac_stability_variants.png").stat().st_size > 0


def test_beat_greedy_frontier_has_a_legend_entry_per_method_drawn(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.syspath_prepend(str(BENCHMARKS))
    import beat_greedy

    raw = [dict(set=s, method=m, path_length="110", lower_bound="100", plan_s="0.5")
           for s in ("15x15, E_max 40", "30x30") for m in ("greedy", "tour", "learned")]
    legends = []
    monkeypatch.setattr(plt.Figure, "legend", lambda self, handles, labels, **kw: legends.append(list(labels)))
    beat_greedy.plot_frontier(raw, tmp_path / "frontier.png")
    assert legends == [["learned", "greedy", "tour"]]  # each method once, in the picture's colour order
    assert (tmp_path / "frontier.png").stat().st_size > 0
