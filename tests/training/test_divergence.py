"""The training's divergence check: non-finite numbers, and finite losses no learning critic reaches."""

from types import SimpleNamespace

import numpy as np

from auvjax.training.failures import BLOWN_UP_Q, divergence_report


def _chunk(mean_q, q_loss=1.0):
    """A chunk's metrics and parameters as `divergence_report` reads them: one member, 3 iterations."""
    losses = SimpleNamespace(q_loss=np.full((1, 3), q_loss), value_loss=np.ones((1, 3)), policy_loss=np.ones((1, 3)),
                             mean_log_pi=np.ones((1, 3)), mean_q=np.full((1, 3), mean_q))
    metrics = SimpleNamespace(did_learn=np.ones((1, 3), bool), losses=losses)
    nets = ("policy", "q", "value", "target_value", "target_q", "log_alpha")
    return metrics, SimpleNamespace(**{net: {"w": np.ones((1, 2))} for net in nets})


def test_divergence__finite_losses_beyond_any_return_the_rewards_give_stop_a_training_and_a_learning_critic_does_not():
    # The study's runs keep |mean_q| below about 2e3 (terminal rewards +500 / -550, shaping of order 1 per step).
    assert divergence_report(*_chunk(mean_q=-1.7e3, q_loss=2.7e3), ["seed 0"]) is None
    report = divergence_report(*_chunk(mean_q=-1.2e14), ["seed 0"])
    assert report is not None and report.startswith("blown-up losses of seed 0") and "|mean_q| 1.2e+14" in report
    assert divergence_report(*_chunk(mean_q=1.0, q_loss=BLOWN_UP_Q**2 * 10), ["seed 0"]).startswith("blown-up")
    assert divergence_report(*_chunk(mean_q=np.nan), ["seed 0"]) == "non-finite mean_q of seed 0"
