"""Ctrl-C and SIGTERM stop a run at the end of a step, then raise: no hang in a progress bar, no lost signal."""

import os
import signal

import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from sb3_ecpp.checkpoints import StopOnSignal


class SignalAt(BaseCallback):
    """Sends ``signum`` to this process at the given steps (``n_calls``)."""

    def __init__(self, steps, signum):
        super().__init__()
        self.steps, self.signum = set(steps), signum

    def _on_step(self) -> bool:
        if self.n_calls in self.steps:
            os.kill(os.getpid(), self.signum)
        return True


def tiny_dqn():
    return DQN("MlpPolicy", "CartPole-v1", learning_starts=10, buffer_size=1000, policy_kwargs=dict(net_arch=[8]),
               seed=0)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_learn_at_the_next_step_then_raises(signum):
    model = tiny_dqn()
    before = signal.getsignal(signum)
    with pytest.raises(KeyboardInterrupt):
        with StopOnSignal() as stop:
            model.learn(2_000, callback=[SignalAt([50], signum), stop], progress_bar=True)
    assert model.num_timesteps == 50  # learn returned at the step the signal came in, not later
    assert stop.requested == signal.Signals(signum).name
    assert signal.getsignal(signum) is before


def test_a_second_ctrl_c_raises_at_once():
    model = tiny_dqn()

    class SecondPress(BaseCallback):
        def _on_step(self) -> bool:
            if self.n_calls == 20:
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGINT)  # raised here, inside the callback
            return True

    with pytest.raises(KeyboardInterrupt):
        with StopOnSignal():
            model.learn(2_000, callback=[SecondPress()])
    assert model.num_timesteps == 20


def test_without_a_signal_learn_runs_to_its_end():
    model = tiny_dqn()
    with StopOnSignal() as stop:
        model.learn(100, callback=stop)
    assert model.num_timesteps == 100 and stop.requested is None
