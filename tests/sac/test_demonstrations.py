"""Learning from the PID inside the jitted trainer: the PID's transitions, its carry, the bootstrap switch."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import EnvConfig, PidConfig, SacConfig, TrainConfig
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.trainer import member_params
from auvjax.policies.pid import PID_POLICY, make_pid_params

pytestmark = pytest.mark.slow  # each builds and runs a trainer


def _config(**changes):
    base = dict(num_envs=2, updates_per_iteration=1, learning_starts=16, random_steps=16, iterations_per_chunk=1,
                env=EnvConfig(max_steps=8), sac=SacConfig(hidden_sizes=(16, 16), batch_size=16, buffer_size=256))
    return TrainConfig(**{**base, **changes})


def _pid_actions(trainer, config, state):
    """What the demonstrating PID does from this state: its command mapped to the SAC's actions, and its carry."""
    params = make_pid_params(PidConfig(max_thrust=config.demonstration_max_thrust), trainer.env_params.vehicle,
                             trainer.env_params.control_dt)
    act = jax.vmap(PID_POLICY.act, in_axes=(None, 0, 0, None))
    command, carry = act(params, state.demonstrator_carry, state.obs, jax.random.key(0))
    return np.clip(np.asarray(command) / float(trainer.env_params.max_command_rad_s), -1.0, 1.0), carry


def test_demonstrations__pid_only_stores_the_pids_own_actions_and_resets_its_carry_with_each_episode():
    config = _config(demonstrations="pid_only", demonstration_max_thrust=1000.0)
    trainer = make_study_trainer(config)
    state = jax.jit(trainer.init)(jnp.int32(3))
    step = jax.jit(trainer.run_chunk)
    hyperparams = member_params(config)
    resets = 0
    for _ in range(20):  # two and a half 8-step episodes per env, the first 16 steps past learning_starts
        expected, carry = _pid_actions(trainer, config, state)
        slots = (np.asarray(state.buffer.write_index) + np.arange(2)) % config.sac.buffer_size
        state, metrics = step(state, hyperparams)
        np.testing.assert_allclose(np.asarray(state.buffer.storage.action)[slots], expected, rtol=1e-6, atol=1e-6)
        done = np.asarray(metrics.is_done[0])
        for i in range(2):  # the carry the PID would carry on with, or a fresh one for a fresh episode
            for name in ("integral", "prev_error"):
                kept = np.asarray(getattr(state.demonstrator_carry, name))[i]
                want = np.zeros(6) if done[i] else np.asarray(getattr(carry, name))[i]
                np.testing.assert_allclose(kept, want, rtol=1e-6, atol=1e-6)
        resets += int(done.sum())
    assert resets >= 4
    # The softer PID's thrust clip (1000 N) bounds its commands below the SAC's action range.
    assert np.max(np.abs(np.asarray(state.buffer.storage.action)[:40])) < 0.9
    assert int(state.grad_steps) > 0  # the SAC learned from the PID's transitions meanwhile


def test_demonstrations__bootstrap_empties_the_buffer_at_episode_n_and_the_sac_drives_on_with_its_parameters():
    config = _config(demonstrations="bootstrap", demonstration_episodes=3)
    trainer = make_study_trainer(config)
    init = jax.jit(trainer.init)(jnp.int32(4))
    step = jax.jit(trainer.run_chunk)
    hyperparams = member_params(config)
    state, sizes, episodes = init, [], []
    for _ in range(24):
        before = state
        expected, _ = _pid_actions(trainer, config, state)
        slots = (np.asarray(state.buffer.write_index) + np.arange(2)) % config.sac.buffer_size
        state, _ = step(state, hyperparams)
        stored = np.asarray(state.buffer.storage.action)[slots]
        if int(before.episodes) < 3:
            np.testing.assert_allclose(stored, expected, rtol=1e-6, atol=1e-6)  # the PID drives
        else:
            assert not np.allclose(stored, expected, atol=1e-3)  # the SAC drives
        sizes.append(int(state.buffer.size))
        episodes.append(int(state.episodes))
    # Both envs time out at step 8: episodes 0 -> 2 at iteration 8 and -> 4 (past N = 3) at iteration 16.
    switch = episodes.index(4)
    assert switch == 15 and sizes[switch - 1] == 30 and sizes[switch] == 0
    assert sizes[switch + 1:] == [2 * k for k in range(1, len(sizes) - switch)]
    # The SAC keeps what it learned from the demonstrations: not its initial parameters.
    assert int(state.grad_steps) > 0
    assert not jax.tree.all(jax.tree.map(jnp.array_equal, state.sac.params.policy, init.sac.params.policy))


def test_demonstrations__without_them_the_state_has_no_pid_and_the_trainer_is_unchanged():
    plain = make_study_trainer(_config())
    state = jax.jit(plain.init)(jnp.int32(0))
    assert state.demonstrator_carry is None
    chex.assert_trees_all_equal_structs(state, jax.jit(make_study_trainer(_config()).init)(jnp.int32(0)))
