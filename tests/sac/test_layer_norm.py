"""Layer-normalised critics (`sac.critic_layer_norm`): the Q and V nets normalise every hidden
pre-activation per sample, so that their output no longer depends on the scale of a layer's
pre-activations; the policy is left as it is; a training runs with them."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import EnvConfig, SacConfig, TrainConfig
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.trainer import member_params
from auvjax.sac.networks import init_variables, make_networks

OBS_DIM, ACTION_DIM = 5, 6
CONFIG = SacConfig(hidden_sizes=(8, 8), batch_size=4, buffer_size=16, critic_layer_norm=True, init_scale=0.5)


def scaled_first_layer(layers: dict, factor: float) -> dict:
    """The net's parameters with its first layer's kernel and bias times `factor`."""
    first = {name: factor * value for name, value in layers["hidden_0"].items()}
    return {**layers, "hidden_0": first}


@pytest.mark.parametrize("algorithm", ["v1", "v3"])
def test_only_the_critics_carry_a_layer_norm_at_every_hidden_layer_starting_at_scale_1_offset_0(algorithm):
    networks = make_networks(dataclasses.replace(CONFIG, algorithm=algorithm), OBS_DIM, ACTION_DIM)
    params, _ = init_variables(jax.random.key(0), networks)
    assert not [name for name in params.policy if "norm" in name]
    for net in ("q", "value") if algorithm == "v1" else ("q",):
        layers = getattr(params, net)
        if algorithm != "v1":  # twin Qs: parameters stacked on a leading axis of 2
            layers = jax.tree.map(lambda x: x[0], layers)
        assert sorted(name for name in layers if "norm" in name) == ["hidden_layer_norm_0", "hidden_layer_norm_1"]
        for name in ("hidden_layer_norm_0", "hidden_layer_norm_1"):
            np.testing.assert_array_equal(np.asarray(layers[name]["scale"]), 1.0)
            np.testing.assert_array_equal(np.asarray(layers[name]["bias"]), 0.0)


def test_a_layer_normalised_critic_does_not_see_the_scale_of_its_first_layer():
    """LayerNorm(c h) = LayerNorm(h) for c > 0 (up to its epsilon): scaling the first layer's weights and
    bias leaves Q and V unchanged, where the plain critic's output moves."""
    obs = 3.0 * jax.random.normal(jax.random.key(2), (32, OBS_DIM))
    action = jnp.tanh(jax.random.normal(jax.random.key(3), (32, ACTION_DIM)))
    for layer_norm in (True, False):
        networks = make_networks(dataclasses.replace(CONFIG, critic_layer_norm=layer_norm), OBS_DIM, ACTION_DIM)
        params, stats = init_variables(jax.random.key(1), networks)
        q = lambda layers, nets=networks, kept=stats: np.asarray(nets.q_apply(layers, kept.q, obs, action, False)[0])
        v = lambda layers, nets=networks, kept=stats: np.asarray(nets.value_apply(layers, kept.value, obs, False)[0])
        for apply, layers in ((q, params.q), (v, params.value)):
            base, scaled = apply(layers), apply(scaled_first_layer(layers, 7.0))
            if layer_norm:
                np.testing.assert_allclose(scaled, base, rtol=1e-4, atol=1e-5)
            else:
                assert not np.allclose(scaled, base, rtol=1e-2, atol=1e-3)
    # Per sample: a critic's value for one sample does not depend on the rest of the batch.
    networks = make_networks(CONFIG, OBS_DIM, ACTION_DIM)
    params, stats = init_variables(jax.random.key(1), networks)
    alone = networks.q_apply(params.q, stats.q, obs[:1], action[:1], True)[0]
    batch = networks.q_apply(params.q, stats.q, obs, action, True)[0]
    np.testing.assert_allclose(np.asarray(alone[0]), np.asarray(batch[0]), rtol=1e-6, atol=1e-7)


def test_a_training_with_layer_normalised_critics_learns_their_scale():
    config = TrainConfig(num_envs=4, updates_per_iteration=1, learning_starts=32, random_steps=32,
                         iterations_per_chunk=20, env=EnvConfig(max_steps=15),
                         sac=dataclasses.replace(CONFIG, hidden_sizes=(16, 16), batch_size=32, buffer_size=256))
    trainer = make_study_trainer(config)
    state = jax.jit(jax.vmap(trainer.init))(jnp.arange(1))
    state, _ = jax.jit(jax.vmap(trainer.run_chunk, in_axes=(0, None)))(state, member_params(config))
    for net in ("q", "value"):
        scale = np.asarray(getattr(state.sac.params, net)["hidden_layer_norm_0"]["scale"])
        assert np.all(np.isfinite(scale)) and not np.allclose(scale, 1.0), net  # trained, and finite
