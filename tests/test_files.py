"""Result files survive a kill: atomic writes, checkpoint sets that resume, route folders replaced whole."""

import os
import subprocess
import sys
import textwrap

import pytest
import yaml

from sb3_ecpp.files import (MARKER, atomic_write_text, check_output_folder, latest_checkpoint_set, replace_folder,
                            write_checkpoint_set)


def test_a_failed_write_leaves_the_old_file_and_no_partial_one(tmp_path):
    target = tmp_path / "route.csv"
    target.write_text("old")

    def broken(path):
        path.write_text("half")
        raise RuntimeError("disk full")

    from sb3_ecpp.files import atomic_write

    with pytest.raises(RuntimeError):
        atomic_write(target, broken)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["route.csv"]


def test_a_symbolic_link_at_the_target_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    link = tmp_path / "waypoints.csv"
    link.symlink_to(victim)
    atomic_write_text(link, "new route")
    assert victim.read_text() == "keep me"
    assert not link.is_symlink() and link.read_text() == "new route"


@pytest.mark.parametrize("folder", ["/etc", "/usr/lib", "/", "/proc/self"])
def test_system_folders_are_refused(folder):
    with pytest.raises(ValueError, match="--out"):
        check_output_folder(folder)


def test_an_output_folder_that_is_a_link_or_a_file_is_refused(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(ValueError, match="symbolic link"):
        check_output_folder(tmp_path / "link")
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="is a file"):
        check_output_folder(tmp_path / "file")


def test_a_folder_is_replaced_whole_and_a_foreign_one_is_refused(tmp_path):
    out = tmp_path / "plan"
    replace_folder(out, lambda f: [(f / "route.geojson").write_text("1"), (f / "summary.txt").write_text("1")])
    replace_folder(out, lambda f: (f / "summary.txt").write_text("2"))  # another field: no route.geojson
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "summary.txt"]
    assert (out / "summary.txt").read_text() == "2"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("")
    with pytest.raises(ValueError, match="did not write"):
        replace_folder(mine, lambda f: None)
    assert (mine / "thesis.tex").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "plan"]  # no staging folder left


# ---------------------------------------------------------------- kills at every point of a write
#: A child process that writes checkpoint sets of a small model and kills itself (SIGKILL, as an OOM kill or a power
#: loss) half-way through the file named by KILL_IN in its second set.
CHECKPOINT_WRITER = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    import yaml
    from sb3_ecpp import DiscreteSAC
    from sb3_ecpp.files import write_checkpoint_set

    folder, kill_in = Path(sys.argv[1]), sys.argv[2]
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", learning_starts=10, batch_size=8, buffer_size=500,
                        policy_kwargs=dict(net_arch=[8]), seed=0)

    def half_then_kill(write, name):
        def wrapped(path, *args, **kwargs):
            write(path, *args, **kwargs)
            if name == kill_in:
                data = Path(path).read_bytes()
                Path(path).write_bytes(data[: len(data) // 2])
                os.kill(os.getpid(), signal.SIGKILL)
        return wrapped

    for n in (1, 2):
        model.learn(20, reset_num_timesteps=False)
        def write(set_folder):
            half_then_kill(model.save, "model" if n == 2 else "")(set_folder / "model.zip")
            half_then_kill(model.save_replay_buffer, "buffer" if n == 2 else "")(set_folder / "replay_buffer.pkl")
            text = yaml.safe_dump(dict(step=int(model.num_timesteps)))
            half_then_kill(lambda p: Path(p).write_text(text), "state" if n == 2 else "")(set_folder / "state.yaml")
        write_checkpoint_set(folder, model.num_timesteps, write)
        if n == 2 and kill_in == "after":
            os.kill(os.getpid(), signal.SIGKILL)
""")


def run_script(tmp_path, source, *args, timeout=180):
    """Run ``source`` as a child Python process with ``args``; its completed process."""
    script = tmp_path / "child.py"
    script.write_text(source)
    return subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "OMP_NUM_THREADS": "1"})


def test_the_out_check_survives_another_worker_replacing_the_folder_under_it(tmp_path, monkeypatch):
    """Two tune workers of one study share --out: one may swap in its results while the other checks that it can
    write there (its probe file then leaves with the old folder)."""
    import argparse
    import pathlib

    from sb3_ecpp.cli import _check_out

    out = tmp_path / "study"
    replace_folder(out, lambda folder: (folder / "trials.csv").write_text("trial 0\n"))
    original = pathlib.Path.write_text

    def write_then_swap(path, *args, **kwargs):
        written = original(path, *args, **kwargs)
        if path.name.startswith(".sb3-ecpp-write-test"):  # the other worker writes its results now
            replace_folder(out, lambda folder: original(folder / "trials.csv", "trials 0-1\n"))
        return written

    monkeypatch.setattr(pathlib.Path, "write_text", write_then_swap)
    _check_out(argparse.Namespace(out=str(out), func=None, overwrite=True))
    monkeypatch.undo()
    assert (out / "trials.csv").read_text() == "trials 0-1\n"
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "trials.csv"])  # no probe left behind


@pytest.mark.slow
@pytest.mark.parametrize("kill_in", ["model", "buffer", "state", "after"])
def test_a_checkpoint_killed_at_any_point_leaves_a_complete_set(tmp_path, kill_in):
    from sb3_ecpp import DiscreteSAC

    folder = tmp_path / "checkpoints"
    done = run_script(tmp_path, CHECKPOINT_WRITER, folder, kill_in)
    assert done.returncode == -9, done.stderr[-2000:]
    latest = latest_checkpoint_set(folder)
    assert latest is not None
    step = yaml.safe_load((latest / "state.yaml").read_text())["step"]
    assert step == (40 if kill_in == "after" else 20)  # the new set only once all of it is written
    model = DiscreteSAC.load(latest / "model.zip")
    model.load_replay_buffer(latest / "replay_buffer.pkl")
    assert model.num_timesteps == step and model.replay_buffer.size() == step


def test_the_older_sets_are_removed_once_the_new_one_is_current(tmp_path):
    for step in (1, 2, 3):
        write_checkpoint_set(tmp_path, step, lambda f, step=step: (f / "state.yaml").write_text(f"step: {step}"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["LATEST", "step-000000000003"]
    # the same step again (a save at the stop right after a periodic one) replaces it
    write_checkpoint_set(tmp_path, 3, lambda f: (f / "state.yaml").write_text("step: 3 again"))
    assert (latest_checkpoint_set(tmp_path) / "state.yaml").read_text() == "step: 3 again"


TRAIN_KILLED = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    from sb3_ecpp import DiscreteSAC
    from sb3_ecpp.recipe import PRESETS
    from sb3_ecpp.training import train_model

    out, kill_in = Path(sys.argv[1]), sys.argv[2]
    calls = {"n": 0}
    name = "save_replay_buffer" if kill_in == "buffer" else "save"
    original = getattr(DiscreteSAC, name)

    def killing(self, path, *args, **kwargs):
        original(self, path, *args, **kwargs)
        if "/.step-" in str(path):  # a file of a checkpoint set being written
            calls["n"] += 1
            if calls["n"] == 2:  # inside the second set
                Path(path).write_bytes(Path(path).read_bytes()[:100])
                os.kill(os.getpid(), signal.SIGKILL)

    setattr(DiscreteSAC, name, killing)
    config = PRESETS["recipe"].replace(demonstrations=0, pretrain_steps=0, eval_freq=300, eval_episodes=1,
                                       env={"map": "paper_example", "max_energy": 28.0}, timesteps=900)
    train_model(config, out)
""")


@pytest.mark.slow
@pytest.mark.parametrize("kill_in", ["model", "buffer"])
def test_train_killed_during_a_checkpoint_resumes_to_the_end(tmp_path, kill_in):
    from sb3_ecpp.training import resume_training

    out = tmp_path / "run"
    killed = run_script(tmp_path, TRAIN_KILLED, out, kill_in, timeout=300)
    assert killed.returncode == -9, killed.stderr[-2000:]
    latest = latest_checkpoint_set(out / "checkpoints")
    assert yaml.safe_load((latest / "state.yaml").read_text())["step"] == 300  # the first set, whole
    model, config = resume_training(out)
    assert config["status"] == "complete" and model.num_timesteps >= 900
    assert yaml.safe_load((out / "config.yaml").read_text())["status"] == "complete"


PLAN_KILLED = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    import sb3_ecpp.route_picture as route_picture
    import sb3_ecpp.routes as routes
    from sb3_ecpp.cli import main

    out, kill_in, energy = sys.argv[1], sys.argv[2], sys.argv[3]

    def killing(write, target):
        def wrapped(*args, **kwargs):
            result = write(*args, **kwargs)
            path = next(str(a) for a in args if str(a).endswith(target))
            os.truncate(path, 10)  # half-written, then the power goes
            os.kill(os.getpid(), signal.SIGKILL)
            return result
        return wrapped

    if kill_in == "waypoints":
        routes.write_waypoints = killing(routes.write_waypoints, "waypoints.csv")
    elif kill_in == "geojson":
        routes.write_route_geojson = killing(routes.write_route_geojson, "route.geojson")
    elif kill_in == "png":
        route_picture.plot_route = killing(route_picture.plot_route, "route.png")
    elif kill_in == "summary":
        original = Path.write_text
        Path.write_text = lambda self, *a, **k: (killing(original, "summary.txt")(self, *a, **k)
                                                 if self.name == "summary.txt" else original(self, *a, **k))
    main(["plan", "--planner", "greedy", "--max-energy", energy, "--out", out, "--overwrite"])
""")


@pytest.mark.slow
def test_a_plan_killed_while_writing_any_route_file_leaves_the_previous_route(tmp_path):
    out = tmp_path / "plan"
    first = run_script(tmp_path, PLAN_KILLED, out, "none", 100)
    assert first.returncode == 0, first.stderr[-2000:]
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert {"waypoints.csv", "route.geojson", "route_local.geojson", "route.png", "summary.txt"} <= set(before)
    for kill_in in ("waypoints", "geojson", "png", "summary"):  # another battery: another route, were it written
        killed = run_script(tmp_path, PLAN_KILLED, out, kill_in, 150)
        assert killed.returncode == -9, (kill_in, killed.stderr[-2000:])
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before, kill_in  # the old complete set
        assert len(list(tmp_path.glob(".plan.partial-*"))) == 1  # only the last killed writer's, not piling up
    again = run_script(tmp_path, PLAN_KILLED, out, "none", 150)
    assert again.returncode == 0, again.stderr[-2000:]
    assert (out / "summary.txt").read_bytes() != before["summary.txt"]  # the new route, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["child.py", "plan"]  # and what killed writers left is gone


def test_a_complete_run_goes_on_to_a_larger_total_and_refuses_a_smaller_one(logged_run):
    import csv

    from sb3_ecpp.callbacks import EpisodeLogCallback
    from sb3_ecpp.training import resume_training

    out, log, first = logged_run
    with pytest.raises(ValueError, match="complete"):
        resume_training(out)  # without a new total there is nothing to do
    with pytest.raises(ValueError, match="--timesteps 150"):
        resume_training(out, timesteps=150)
    model, summary = resume_training(out, callbacks=[EpisodeLogCallback(log)], timesteps=400)
    assert model.num_timesteps == 400 and summary["timesteps"] == 400
    recorded = yaml.safe_load((out / "config.yaml").read_text())
    assert recorded["status"] == "complete" and recorded["arguments"]["timesteps"] == 400
    rows = list(csv.DictReader(open(log)))
    assert len(rows) > len(first) and int(rows[-1]["timestep"]) > 200
