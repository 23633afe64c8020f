"""The Polyak average of the actor's weights (`sac.actor_average`): the recurrence it keeps, that it
changes nothing of the learning, and that validation, the saved models and evaluation act with it."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tiny_run import TINY, read_rows, template_of

from auvjax.config import ConfigError, SacConfig
from auvjax.evaluation import controllers
from auvjax.files import checkpoints
from auvjax.sac.networks import make_networks
from auvjax.sac.update import acting_params, default_hyperparams, init_sac_state, make_update
from auvjax.training import loop, validation
from auvjax.types import Transition

OBS_DIM, ACTION_DIM, BATCH = 5, 6, 16
CONFIG = SacConfig(hidden_sizes=(16, 16), batch_size=BATCH, buffer_size=64, init_scale=0.5)


def _batch(key):
    k = jax.random.split(key, 4)
    return Transition(obs=jax.random.normal(k[0], (BATCH, OBS_DIM)),
                      action=jnp.tanh(jax.random.normal(k[1], (BATCH, ACTION_DIM))),
                      reward=jax.random.normal(k[2], (BATCH,)), next_obs=jax.random.normal(k[3], (BATCH, OBS_DIM)),
                      terminated=jnp.zeros(BATCH, bool), truncated=jnp.zeros(BATCH, bool))


def _train(config, updates=5):
    """(state after each update), from the same initial weights and batches whatever config.actor_average is."""
    networks = make_networks(config, OBS_DIM, ACTION_DIM)
    update = jax.jit(make_update(config, networks))
    state, states = init_sac_state(jax.random.key(0), config, networks), []
    for i in range(updates):
        state, _ = update(state, _batch(jax.random.key(10 + i)), jax.random.key(100 + i), default_hyperparams(config))
        states.append(state)
    return states


@pytest.mark.parametrize("algorithm", ["v1", "v3"])
def test_the_average_is_the_polyak_recurrence_over_the_policys_weights_and_changes_no_learning(algorithm):
    rate = 0.2
    plain = _train(dataclasses.replace(CONFIG, algorithm=algorithm))
    averaged = _train(dataclasses.replace(CONFIG, algorithm=algorithm, actor_average=rate))
    # The learning is the same number for number: the average only reads the policy.
    jax.tree.map(np.testing.assert_array_equal, averaged[-1].params, plain[-1].params)
    # a_0 = the initial policy, a_k = (1 - rate) a_{k-1} + rate p_k, computed in float64 from the updates' policies.
    initial = init_sac_state(jax.random.key(0), CONFIG, make_networks(CONFIG, OBS_DIM, ACTION_DIM)).params.policy
    expected = jax.tree.map(lambda x: np.asarray(x, np.float64), initial)
    for state in averaged:
        expected = jax.tree.map(lambda a, p: (1 - rate) * a + rate * np.asarray(p, np.float64), expected,
                                state.params.policy)
    jax.tree.map(lambda got, want: np.testing.assert_allclose(np.asarray(got), want, rtol=1e-5, atol=1e-7),
                 averaged[-1].policy_average, expected)
    # It lags the last weights (it is not a copy of them) and is what the SAC acts with.
    last, average = averaged[-1].params.policy, averaged[-1].policy_average
    assert not np.allclose(np.asarray(last["hidden_0"]["kernel"]), np.asarray(average["hidden_0"]["kernel"]))
    assert acting_params(averaged[-1]).policy is average and acting_params(plain[-1]).policy is plain[-1].params.policy


def test_rate_1_keeps_the_last_weights_and_no_average_adds_no_leaves():
    last = _train(dataclasses.replace(CONFIG, actor_average=1.0), updates=2)[-1]
    jax.tree.map(np.testing.assert_array_equal, last.policy_average, last.params.policy)
    plain = init_sac_state(jax.random.key(0), CONFIG, make_networks(CONFIG, OBS_DIM, ACTION_DIM))
    assert plain.policy_average is None  # older checkpoints (no average) have the same leaves
    with pytest.raises(ConfigError, match="actor_average"):
        SacConfig(actor_average=1.5)


def test_validation_saved_models_and_evaluation_act_with_the_average(tmp_path):
    config = dataclasses.replace(TINY, out_dir=str(tmp_path / "run"), num_seeds=1,
                                 sac=dataclasses.replace(TINY.sac, actor_average=0.05))
    loop.run_training(config, progress=False, log=lambda message: None)
    number = max(config.checkpoint_episodes)
    state, _ = checkpoints.restore_part(config.out_dir, number, template_of(config), (".sac",))
    average, last = state.sac.policy_average, state.sac.params.policy
    assert not np.allclose(np.asarray(average["hidden_0"]["kernel"]), np.asarray(last["hidden_0"]["kernel"]))
    model = controllers.load_sac_model(f"{config.out_dir}:{number}", 0)
    jax.tree.map(lambda a, b: np.testing.assert_array_equal(np.asarray(a)[0], np.asarray(b)), average,
                 model.params.policy)
    # The run's validation row of that model is the average's, not the last weights'.
    (row,) = [row for row in read_rows(tmp_path / "run" / "validation.csv") if int(row["model"]) == number]
    trainer = loop.compiled_trainer(config).trainer
    validate = jax.jit(validation.make_sac_validate(trainer.env_params, trainer.networks, validation.validation_keys(
        config.validation_episodes, config.validation_seed)))
    sum_u = {name: validation.stats_rows(validate(params, state.sac.batch_stats))[0]["mean_sum_u"]
             for name, params in (("average", acting_params(state.sac)), ("last", state.sac.params))}
    assert float(row["mean_sum_u"]) == sum_u["average"] != sum_u["last"]
