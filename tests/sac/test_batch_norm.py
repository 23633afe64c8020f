"""Batch normalisation as the study used it (§6.4.3): eps 1e-5, scale 1, offset 0, in every network;
training mode normalises with the batch and moves the running statistics, evaluation uses them
frozen, and they travel in the checkpoint to the evaluated actor."""

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import EnvConfig, SacConfig, TrainConfig, to_dict
from auvjax.files import checkpoints
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.trainer import member_params
from auvjax.sac.actor import make_sac_actor_params
from auvjax.sac.networks import BATCH_NORM_EPSILON, init_variables, make_networks
from auvjax.sac.update import sac_policy_action

OBS_DIM = 5
CONFIG = SacConfig(hidden_sizes=(8, 8), batch_size=4, buffer_size=16, batch_norm=True, init_scale=0.5,
                   critic_layer_norm=False)


@pytest.mark.parametrize("algorithm", ["v1", "v3"])
def test_batch_norm__every_network_starts_with_scale_1_offset_0_and_zero_mean_unit_variance(algorithm):
    networks = make_networks(dataclasses.replace(CONFIG, algorithm=algorithm), OBS_DIM, 6)
    params, stats = init_variables(jax.random.key(0), networks)
    assert BATCH_NORM_EPSILON == 1e-5
    nets = ("policy", "q", "value") if algorithm == "v1" else ("policy", "q")
    for net in nets:
        layers = getattr(params, net)
        norms = sorted(name for name in layers if "norm" in name)
        assert norms == ["hidden_norm_0", "hidden_norm_1", "input_norm"], net  # the input and every hidden layer
        for name in norms:
            np.testing.assert_array_equal(np.asarray(layers[name]["scale"]), 1.0)
            np.testing.assert_array_equal(np.asarray(layers[name]["bias"]), 0.0)
            np.testing.assert_array_equal(np.asarray(getattr(stats, net)[name]["mean"]), 0.0)
            np.testing.assert_array_equal(np.asarray(getattr(stats, net)[name]["var"]), 1.0)


def test_batch_norm__training_mode_normalises_with_the_batch_evaluation_with_the_frozen_statistics():
    networks = make_networks(CONFIG, OBS_DIM, 6)
    params, stats = init_variables(jax.random.key(1), networks)
    obs = 3.0 + 2.0 * jax.random.normal(jax.random.key(2), (64, OBS_DIM))
    (mean, _), new_stats = networks.policy_apply(params.policy, stats.policy, obs, True)
    # Training mode: the input layer normalised this batch, and the running mean moved towards its mean.
    moved = np.asarray(new_stats["input_norm"]["mean"])
    np.testing.assert_allclose(moved, 0.01 * np.asarray(obs).mean(0), rtol=1e-4)  # momentum 0.99 from 0
    # Evaluation mode: statistics returned unchanged, and an action does not depend on its batch-mates.
    (eval_mean, _), same = networks.policy_apply(params.policy, new_stats, obs, False)
    chex.assert_trees_all_equal(same, new_stats)
    (alone, _), _ = networks.policy_apply(params.policy, new_stats, obs[:1], False)
    np.testing.assert_allclose(np.asarray(alone[0]), np.asarray(eval_mean[0]), rtol=1e-5, atol=1e-6)
    # ... whereas in training mode it does (batch moments).
    (train_alone, _), _ = networks.policy_apply(params.policy, stats.policy, obs[:2], True)
    assert not np.allclose(np.asarray(train_alone[0]), np.asarray(mean[0]), atol=1e-3)
    # Evaluation with frozen statistics: (x - running mean) / sqrt(running var + eps) at the input.
    first = params.policy["hidden_0"]
    x = (np.asarray(obs[:1], np.float64) - moved) / np.sqrt(np.asarray(new_stats["input_norm"]["var"]) + 1e-5)
    h = x @ np.asarray(first["kernel"]) + np.asarray(first["bias"])
    captured = networks.policy_module.apply({"params": params.policy, "batch_stats": new_stats}, obs[:1], False,
                                            capture_intermediates=True)[1]["intermediates"]
    np.testing.assert_allclose(np.asarray(captured["hidden_0"]["__call__"][0]), h, rtol=1e-4, atol=1e-5)


@pytest.mark.slow
def test_batch_norm__running_statistics_are_learned_saved_and_used_by_the_evaluated_actor(tmp_path):
    config = TrainConfig(num_envs=4, updates_per_iteration=1, learning_starts=32, random_steps=32,
                         iterations_per_chunk=20, env=EnvConfig(max_steps=15), out_dir=str(tmp_path / "run"),
                         sac=dataclasses.replace(CONFIG, hidden_sizes=(16, 16), batch_size=32, buffer_size=256))
    trainer = make_study_trainer(config)
    state = jax.jit(jax.vmap(trainer.init))(jnp.arange(1))
    state, _ = jax.jit(jax.vmap(trainer.run_chunk, in_axes=(0, None)))(state, member_params(config))
    stats = state.sac.batch_stats
    for net in ("policy", "q", "value"):
        assert not np.allclose(np.asarray(getattr(stats, net)["input_norm"]["mean"]), 0.0), net
    host = jax.device_get(state)
    checkpoints.save(config.out_dir, host, {"episodes_min": 1, "seeds": [0], "episodes": [1]}, to_dict(config))
    template = jax.eval_shape(jax.vmap(trainer.init), jnp.arange(1))
    restored, _ = checkpoints.restore(config.out_dir, None, template)
    chex.assert_trees_all_equal(restored.sac.batch_stats, host.sac.batch_stats)
    # The evaluated actor reads the policy's running statistics, frozen: batch and single obs agree.
    one = jax.tree.map(lambda leaf: leaf[0], restored.sac)
    actor = make_sac_actor_params(one.params, one.batch_stats, 240.0)
    chex.assert_trees_all_equal(actor.batch_stats, one.batch_stats.policy)
    obs = jax.random.normal(jax.random.key(5), (3, trainer.networks.obs_dim))
    batch = sac_policy_action(trainer.networks, one.params, one.batch_stats, obs, jax.random.key(6), True)
    single = sac_policy_action(trainer.networks, one.params, one.batch_stats, obs[1], jax.random.key(6), True)
    np.testing.assert_allclose(np.asarray(single), np.asarray(batch[1]), rtol=1e-5, atol=1e-6)
