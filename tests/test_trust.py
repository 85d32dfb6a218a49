"""No code runs from a model this sb3-ecpp did not write, unless the user says so; the shipped policy is not a pickle."""

import base64
import json
import zipfile

import cloudpickle
import pytest

from sb3_ecpp.cli import main
from sb3_ecpp.trust import MAX_DATA_BYTES, check_model_zip, is_signed, sign


class Payload:
    """Unpickling this creates the file ``path``: what a hostile model could do instead."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.fixture
def signing_key(tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_ECPP_SIGNING_KEY", str(tmp_path / "key"))


def hostile_zip(tmp_path, marker):
    """A real DiscreteSAC zip whose ``data`` carries a cloudpickle payload, as SB3 stores its objects."""
    from sb3_ecpp import DiscreteSAC
    from sb3_ecpp.envs import EnergyCoverageEnv

    model = DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="map1"), policy_kwargs=dict(net_arch=[8]), buffer_size=10)
    good = tmp_path / "good.zip"
    model.save(good)
    bad = tmp_path / "model.zip"
    with zipfile.ZipFile(good) as source, zipfile.ZipFile(bad, "w") as target:
        for item in source.infolist():
            content = source.read(item.filename)
            if item.filename == "data":
                data = json.loads(content)
                payload = base64.b64encode(cloudpickle.dumps(Payload(marker))).decode()
                data["policy_kwargs"] = {":type:": "<class 'dict'>", ":serialized:": payload}
                content = json.dumps(data).encode()
            target.writestr(item, content)
    return bad


def test_a_hostile_zip_runs_no_code_without_trust_model(tmp_path, capsys, signing_key):
    marker = tmp_path / "pwned"
    bad = hostile_zip(tmp_path, marker)
    commands = [["evaluate", "--method", str(bad), "--map", "map1", "--episodes", "1"],
                ["plan", "map1", "--planner", str(bad), "--out", str(tmp_path / "plan")]]
    for command in commands:
        with pytest.raises(SystemExit) as stop:
            main(command)
        assert stop.value.code == 2
        err = capsys.readouterr().err
        assert "pickles" in err and "--trust-model" in err and len(err.strip().splitlines()) == 1
        assert not marker.exists()
    # the threat is real: with --trust-model the same file runs its code (then fails to be a model)
    with pytest.raises(SystemExit):
        main(commands[0] + ["--trust-model"])
    assert marker.exists()


@pytest.mark.slow
def test_resume_refuses_a_checkpoint_it_did_not_write(tmp_path, capsys, signing_key):
    from sb3_ecpp.recipe import PRESETS
    from sb3_ecpp.training import train_model
    from sb3_ecpp.files import latest_checkpoint_set

    out = tmp_path / "run"
    config = PRESETS["recipe"].replace(demonstrations=0, pretrain_steps=0, eval_freq=200, eval_episodes=1,
                                       env={"map": "paper_example", "max_energy": 28.0}, timesteps=400)
    train_model(config, out)
    import yaml

    state = yaml.safe_load((out / "config.yaml").read_text())
    (out / "config.yaml").write_text(yaml.safe_dump({**state, "status": "interrupted"}))
    latest = latest_checkpoint_set(out / "checkpoints")
    assert is_signed(latest / "model.zip") and is_signed(latest / "replay_buffer.pkl")
    (latest / "replay_buffer.pkl").write_bytes(cloudpickle.dumps(Payload(tmp_path / "pwned")))  # swapped in
    with pytest.raises(SystemExit) as stop:
        main(["train", "--resume", str(out)])
    assert stop.value.code == 2
    assert "replay buffer this sb3-ecpp did not write" in capsys.readouterr().err
    assert not (tmp_path / "pwned").exists()


def test_a_signature_follows_the_file(tmp_path, signing_key):
    file = tmp_path / "model.zip"
    file.write_bytes(b"weights")
    assert not is_signed(file)
    sign(file)
    assert is_signed(file)
    file.write_bytes(b"other weights")
    assert not is_signed(file)


def test_a_zip_that_unpacks_past_the_cap_is_refused_before_unpacking(tmp_path):
    bomb = tmp_path / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("data", b" " * (MAX_DATA_BYTES + 1))
    assert bomb.stat().st_size < 2**20
    with pytest.raises(ValueError, match="entry 'data' unpacks to 64 MiB, over the cap"):
        check_model_zip(bomb)


def test_the_shipped_policy_loads_without_unpickling(monkeypatch):
    import pickle

    import torch

    from sb3_ecpp import pretrained

    def refuse(*args, **kwargs):
        raise AssertionError("the shipped policy was unpickled")

    monkeypatch.setattr(cloudpickle, "loads", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    loads = []
    original = torch.load
    monkeypatch.setattr(torch, "load", lambda *a, **k: (loads.append(k.get("weights_only")), original(*a, **k))[1])
    model = pretrained.load("learned-planner-v1")
    assert loads == [True]
    assert model.action_space.n == 9


@pytest.mark.slow
def test_compare_resume_refuses_a_run_it_did_not_write(tmp_path, capsys, signing_key):
    out = tmp_path / "compare"
    argv = ["compare", "--map", "paper_example", "--timesteps", "300", "--eval-freq", "0", "--episodes", "1",
            "--sac-episodes", "1", "--out", str(out)]
    assert main(argv) == 0
    (out / "comparison.md").unlink()
    model = out / "discrete_sac" / "model.zip"
    model.write_bytes(model.read_bytes())  # the same bytes, but its signature file is gone: written elsewhere
    (out / "discrete_sac" / "model.zip.sig").unlink()
    with pytest.raises(SystemExit) as stop:
        main(["compare", "--resume", str(out)])
    assert stop.value.code == 2 and "did not write" in capsys.readouterr().err
    assert main(["compare", "--resume", str(out), "--trust-model"]) == 0
