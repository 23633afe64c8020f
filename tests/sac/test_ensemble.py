"""The ensemble of actors (auvjax.sac.actor.make_ensemble_policy): the mean of its members' commands."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import EnvConfig, SacConfig
from auvjax.sac.actor import make_ensemble_policy, make_sac_actor_params, make_sac_policy, stack_actor_params
from auvjax.sac.networks import init_variables, make_networks
from auvjax.task.env import make_env_params, reset


def actors(count, env_params, networks):
    variables = [init_variables(jax.random.key(10 + i), networks) for i in range(count)]
    return [make_sac_actor_params(params, stats, env_params.max_command_rad_s) for params, stats in variables]


def test_ensemble__acts_with_the_mean_of_its_members_commands_and_one_member_acts_alone():
    env_params = make_env_params(EnvConfig(max_steps=30))
    networks = make_networks(SacConfig(hidden_sizes=(8, 8)), env_params.obs_dim, env_params.num_thrusters)
    obs, _ = reset(jax.random.key(0), env_params)
    single, ensemble = make_sac_policy(networks), make_ensemble_policy(networks)
    members = actors(3, env_params, networks)
    key = jax.random.key(1)
    alone = [np.asarray(single.act(m, single.init_carry(m, obs), obs, key)[0]) for m in members]
    assert not np.allclose(alone[0], alone[1])  # different members command differently
    stacked = stack_actor_params(members)
    mean, _ = ensemble.act(stacked, ensemble.init_carry(stacked, obs), obs, key)
    np.testing.assert_allclose(np.asarray(mean), np.mean(alone, axis=0), rtol=1e-5, atol=1e-3)
    assert float(jnp.max(jnp.abs(mean))) <= float(env_params.max_command_rad_s)  # a mean of commands within limits
    one = stack_actor_params(members[:1])
    np.testing.assert_allclose(np.asarray(ensemble.act(one, ensemble.init_carry(one, obs), obs, key)[0]), alone[0],
                               rtol=1e-6)
    with pytest.raises(ValueError, match="at least one actor"):
        stack_actor_params([])
