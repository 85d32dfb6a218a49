"""
Resumable SB3 runs, for any algorithm and env: the latest weights, replay buffer and run state written as one
checkpoint set that becomes current only once all of it is on disk (:func:`sb3_ecpp.files.write_checkpoint_set`),
loaded back by :func:`load_latest`, and Ctrl-C or SIGTERM turned into a clean stop at the end of a step
(:class:`StopOnSignal`) that raises the ``KeyboardInterrupt`` on which a run saves.

:func:`sb3_ecpp.training.train_model` and :func:`~sb3_ecpp.training.resume_training` build on these for the coverage
env; the classic-task and stability benchmarks use them directly::

    loaded = load_latest(folder, DiscreteSAC, env)
    model, state = loaded if loaded else (DiscreteSAC("MlpPolicy", env), {})
    checkpoint = LatestCheckpoint(folder, every=5_000)
    with StopOnSignal() as stop:
        model.learn(total - model.num_timesteps, callback=CallbackList([checkpoint, stop]),
                    reset_num_timesteps=not state)
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Dict, Optional, Tuple, Type

import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from sb3_ecpp.files import latest_checkpoint_set, write_checkpoint_set
from sb3_ecpp.trust import sign


class LatestCheckpoint(BaseCallback):
    """
    Every ``every`` steps: the latest weights, the replay buffer and the checkpoint selection state, on disk as one
    set that becomes current only once all of it is written; the previous set stays until then, so a run killed at
    any moment (``kill -9``, an OOM kill, a power loss) resumes from a complete checkpoint. Every file is signed
    (:mod:`sb3_ecpp.trust`), so a resume can tell this user's checkpoint from one put there.

    :param folder: where the sets go (one folder per set, a ``LATEST`` pointer)
    :param every: callback calls (env steps of one env) between two sets
    :param selection: a checkpoint selection whose best step and score go into the state (``best_timestep`` and
        ``best_score``, as :class:`~sb3_ecpp.callbacks.CoverageEvalCallback` has them)
    :param pretrain_loss: recorded in the state, for a run that cloned demonstrations before it trained
    """

    def __init__(self, folder: Path, every: int, selection: Optional[Any] = None,
                 pretrain_loss: Optional[float] = None):
        super().__init__()
        self.folder, self.every, self.selection, self.pretrain_loss = Path(folder), int(every), selection, pretrain_loss
        self.started = time.time()

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            self.save(time.time() - self.started)
        return True

    def save(self, train_seconds: float) -> None:
        state: Dict[str, Any] = dict(step=int(self.model.num_timesteps), train_seconds=round(train_seconds, 1),
                                     pretrain_loss=self.pretrain_loss)
        if self.selection is not None and self.selection.best_timestep is not None:
            state.update(best_step=int(self.selection.best_timestep),
                         best_coverage_pct=float(self.selection.best_score[0]),
                         best_return=float(self.selection.best_score[1]))

        def write(folder: Path) -> None:
            self.model.save(folder / "model.zip")
            sign(folder / "model.zip")
            if hasattr(self.model, "save_replay_buffer"):
                self.model.save_replay_buffer(folder / "replay_buffer.pkl")
                sign(folder / "replay_buffer.pkl")
            (folder / "state.yaml").write_text(yaml.safe_dump(state, sort_keys=False))
            self.write_extra(folder)

        write_checkpoint_set(self.folder, state["step"], write)

    def write_extra(self, folder: Path) -> None:
        """Write what a subclass needs to resume into the new set's ``folder`` (nothing here)."""


class StopOnSignal(BaseCallback):
    """
    Ctrl-C (SIGINT) or SIGTERM stops training at the end of the current step, cleanly, and then raises
    ``KeyboardInterrupt``, so that a run stopped by a user, a job scheduler or ``kill`` is saved by one
    ``except KeyboardInterrupt`` path.

    Python raises ``KeyboardInterrupt`` wherever the main thread happens to be when the signal arrives: inside a
    progress bar holding its lock (the process then hangs at exit) or inside a finaliser, which swallows it (the
    run goes on as if nothing happened). Here the signal only sets a flag; the callback ends ``learn`` at the next
    step, which closes the progress bar as a finished run does, and leaving the ``with`` block raises. A second
    signal raises ``KeyboardInterrupt`` at once, for a user who will not wait. The previous handlers come back on
    exit. Outside the main thread (where Python cannot set signal handlers) it only stops on what it is told
    (:meth:`request_stop`).

    Use it both as the context and as one of ``learn``'s callbacks::

        with StopOnSignal() as stop:
            model.learn(total, callback=CallbackList([checkpoint, stop]))
    """

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self):
        super().__init__()
        self.requested: Optional[str] = None
        self._previous: Dict[Any, Any] = {}

    def request_stop(self, reason: str = "stop") -> None:
        """Stop training at the end of the current step (what a signal does)."""
        self.requested = reason

    def _handle(self, signum: int, frame: Any) -> None:
        import signal

        if self.requested is not None:
            raise KeyboardInterrupt
        self.request_stop(signal.Signals(signum).name)

    def __enter__(self) -> "StopOnSignal":
        import signal
        import threading

        self.requested = None
        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                number = getattr(signal, name)
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, kind, value, traceback) -> bool:
        import signal

        for number, previous in self._previous.items():
            signal.signal(number, previous)
        self._previous = {}
        if kind is None and self.requested is not None:
            raise KeyboardInterrupt
        return False

    def _on_step(self) -> bool:
        return self.requested is None


def checkpoint_state(checkpoint_set: Path) -> Dict[str, Any]:
    """What a checkpoint set's ``state.yaml`` holds (``step``, ``train_seconds``, ...)."""
    return yaml.safe_load((Path(checkpoint_set) / "state.yaml").read_text()) or {}


def load_latest(folder: Path, algo: Type[BaseAlgorithm], env: Any, device: str = "auto",
                tensorboard_log: Optional[str] = None) -> Optional[Tuple[BaseAlgorithm, Dict[str, Any]]]:
    """
    The model of the latest complete checkpoint set in ``folder`` on ``env``, its replay buffer loaded where it has
    one, and the set's state (``step``, ``train_seconds``, ...); None where no set is complete yet.

    The files are pickles: call it on a folder this process's user wrote, or check them first
    (:func:`sb3_ecpp.trust.check_trusted`).
    """
    latest = latest_checkpoint_set(Path(folder))
    if latest is None:
        return None
    model = algo.load(latest / "model.zip", env=env, device=device, tensorboard_log=tensorboard_log)
    if hasattr(model, "load_replay_buffer") and (latest / "replay_buffer.pkl").exists():
        model.load_replay_buffer(latest / "replay_buffer.pkl")
    return model, checkpoint_state(latest)
