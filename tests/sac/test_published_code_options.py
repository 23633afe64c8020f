"""The published code's SAC as options (docs/task.md §5 "The SAC as the published code ran it").

Each option is pinned to what the author's code does: the likelihood-ratio policy gradient and its
penalties (`models.py` `evaluate`, `mainRexRov.py` `soft_q_update`), the success that ends the
episode on its second step inside the sphere and bootstraps (`envRexRov.py` `setReward`, the
`target_number > nb_target` end), the reward on the observed distance (`setReward`'s `state[-3:]`),
the x/y test commented out (`getState`) and one update per env step from 2,000 transitions with the
policy acting from the first step (`mainRexRov.py`'s loop).
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import ConfigError, EnvConfig, SacConfig, TrainConfig
from auvjax.dynamics.vehicle import VehicleState
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.learning.trainer import learner_terminated, member_params
from auvjax.sac.losses import PolicyObjective, policy_and_value_loss
from auvjax.sac.networks import init_variables, make_networks
from auvjax.task import env

# ---- the likelihood-ratio policy gradient ---------------------------------------------------------

MU, LOG_STD, Q_SLOPE, Q_OFFSET, ALPHA, BASELINE = 0.3, -1.0, 2.0, 0.7, 1.0, 1.1  # alpha 1: the code's


def _objective(mu: float, log_std: float) -> float:
    """J(mu, l) = E[alpha log pi(tanh z) - Q(tanh z)], z ~ N(mu, e^(2l)), by 200-node Gauss-Hermite (float64).

    log pi(tanh z) = log N(z) - log(1 - tanh^2 z), so E[log N(z)] = -l - log(2 pi)/2 - 1/2 is exact
    and the rest is a smooth one-dimensional expectation: the quadrature is exact to rounding.
    """
    nodes, weights = np.polynomial.hermite.hermgauss(200)
    z = mu + np.exp(log_std) * np.sqrt(2.0) * nodes
    expect = lambda f: float(np.sum(weights * f) / np.sqrt(np.pi))
    log_det = 2.0 * (np.log(2.0) - z - np.logaddexp(0.0, -2.0 * z))  # log(1 - tanh^2 z), stable
    entropy_part = -log_std - 0.5 * np.log(2 * np.pi) - 0.5 - expect(log_det)
    return ALPHA * entropy_part - Q_SLOPE * expect(np.tanh(z)) - Q_OFFSET


def _exact_gradient() -> np.ndarray:
    h = 1e-5
    d_mu = (_objective(MU + h, LOG_STD) - _objective(MU - h, LOG_STD)) / (2 * h)
    d_log_std = (_objective(MU, LOG_STD + h) - _objective(MU, LOG_STD - h)) / (2 * h)
    return np.array([d_mu, d_log_std])


def _linear_case():
    """Linear nets on a zero observation: mu, log sigma, Q(s, a) = 2 a + 0.7 and V = 1.1 are their biases."""
    networks = make_networks(SacConfig(hidden_sizes=()), obs_dim=1, action_dim=1)
    params, stats = init_variables(jax.random.key(0), networks)
    zero = lambda tree: jax.tree.map(jnp.zeros_like, tree)
    policy = {"output": {"kernel": zero(params.policy["output"]["kernel"]), "bias": jnp.array([MU, LOG_STD])}}
    q = {"output": {"kernel": jnp.array([[0.0], [Q_SLOPE]]), "bias": jnp.array([Q_OFFSET])}}
    value = {"output": {"kernel": zero(params.value["output"]["kernel"]), "bias": jnp.array([BASELINE])}}
    return networks, policy, q, value, stats


def _policy_gradient(objective: PolicyObjective, key, batch: int = 1 << 18) -> np.ndarray:
    """d(the loss)/d(mu, log sigma) on `batch` copies of the zero observation."""
    networks, policy, q, value, stats = _linear_case()
    obs = jnp.zeros((batch, 1))
    loss = lambda p: policy_and_value_loss(p, value, q, stats, obs, key, networks, ALPHA, objective)[0]
    return np.asarray(jax.jit(jax.grad(loss))(policy)["output"]["bias"])


def test_likelihood_ratio__gradient_is_unbiased_on_a_gaussian_with_a_known_objective():
    exact = _exact_gradient()
    assert np.all(np.abs(exact) > 0.2)  # a gradient of the wrong sign or scale would show
    keys = jax.random.split(jax.random.key(1), 4)
    estimates = np.stack([_policy_gradient(PolicyObjective(gradient="likelihood_ratio"), k) for k in keys])
    # 4 x 2^18 samples: the mean's standard error is about 3e-3 for these values.
    np.testing.assert_allclose(estimates.mean(axis=0), exact, atol=0.012)
    assert np.ptp(estimates, axis=0).max() > 1e-4  # a Monte Carlo estimate, not a closed form in disguise
    # The reparameterised estimator (the default) estimates the same gradient through dQ/da.
    np.testing.assert_allclose(_policy_gradient(PolicyObjective(), keys[0]), exact, atol=0.012)


def test_policy_penalties__add_the_published_codes_regularisers_to_the_gradient():
    key = jax.random.key(3)
    plain = _policy_gradient(PolicyObjective(gradient="likelihood_ratio"), key, batch=4096)
    penalised = _policy_gradient(PolicyObjective(gradient="likelihood_ratio", mean_penalty=1e-3,
                                                 log_std_penalty=2e-3), key, batch=4096)
    # d/dmu 1e-3 mean(mu^2) = 2e-3 mu; d/dl 2e-3 mean(l^2) = 4e-3 l (one action entry, same draw).
    np.testing.assert_allclose(penalised - plain, [2e-3 * MU, 4e-3 * LOG_STD], rtol=1e-3, atol=1e-7)


def test_policy_gradient_options__are_checked():
    with pytest.raises(ConfigError, match="likelihood_ratio needs the value network of v1"):
        SacConfig(algorithm="v2", policy_gradient="likelihood_ratio")
    with pytest.raises(ConfigError, match="policy_mean_penalty must be a finite number >= 0"):
        SacConfig(policy_mean_penalty=-1.0)
    with pytest.raises(ConfigError, match="policy_log_std_penalty is a term of v1's policy loss"):
        SacConfig(algorithm="v3", policy_log_std_penalty=1e-3)
    with pytest.raises(ConfigError, match="policy_gradient"):
        SacConfig(policy_gradient="score")  # type: ignore[arg-type]


# ---- the success end, the reward's distance, the x/y collisions -------------------------------------

CALM = dict(reward="v2", sensor_noise_low=0.0, sensor_noise_high=0.0, action_noise_low=0.0, action_noise_high=0.0,
            current_model="none")
STEP = jax.jit(env.step)


def _at(params, offset, key=1):
    """A fresh episode's state with the vehicle at waypoint + offset [m], at rest."""
    _, state = env.reset(jax.random.key(key), params)
    eta = jnp.concatenate([state.waypoint + jnp.asarray(offset, jnp.float32), jnp.zeros(3)])
    return state.replace(vehicle=VehicleState.from_arrays(eta, jnp.zeros(6), jnp.zeros(6)))


def test_second_arrival__pays_500_twice_ends_on_the_second_step_inside_and_bootstraps():
    params = env.make_env_params(EnvConfig(**CALM, success_end="second_arrival"))
    first = STEP(jax.random.key(2), _at(params, [1.0, 0.0, 0.0]), jnp.zeros(6), params)
    assert float(first.reward) == 500.0 and not bool(first.terminated) and not bool(first.info.is_success)
    assert int(first.state.arrivals) == 1
    second = STEP(jax.random.key(3), first.state, jnp.zeros(6), params)
    assert float(second.reward) == 500.0 and bool(second.terminated) and bool(second.info.is_success)
    # Neither arrival stops the learner's bootstrap; a collision still does.
    assert not bool(learner_terminated(first.terminated, first.info, params))
    assert not bool(learner_terminated(second.terminated, second.info, params))
    crash = STEP(jax.random.key(4), _at(params, [0.0, 0.0, 0.0]).replace(waypoint=jnp.array([0.0, 0.0, -59.9]))
                 .replace(vehicle=VehicleState.from_arrays(jnp.array([0.0, 0, -60.5, 0, 0, 0]), jnp.zeros(6),
                                                           jnp.zeros(6))), jnp.zeros(6), params)
    assert bool(crash.info.is_collision) and bool(learner_terminated(crash.terminated, crash.info, params))


def test_second_arrival__counts_steps_inside_the_sphere_not_consecutive_ones():
    params = env.make_env_params(EnvConfig(**CALM, success_end="second_arrival"))
    first = STEP(jax.random.key(2), _at(params, [1.0, 0.0, 0.0]), jnp.zeros(6), params)
    outside = first.state.replace(vehicle=first.state.vehicle.replace(eta=_at(params, [8.0, 0, 0]).vehicle.eta))
    away = STEP(jax.random.key(3), outside, jnp.zeros(6), params)
    assert not bool(away.terminated) and int(away.state.arrivals) == 1 and float(away.reward) != 500.0
    back = away.state.replace(vehicle=away.state.vehicle.replace(eta=first.state.vehicle.eta))
    again = STEP(jax.random.key(4), back, jnp.zeros(6), params)
    assert bool(again.info.is_success) and bool(again.terminated) and float(again.reward) == 500.0


def test_terminal_success__is_the_default_and_ends_the_bootstrap():
    params = env.make_env_params(EnvConfig(**CALM))
    out = STEP(jax.random.key(2), _at(params, [1.0, 0.0, 0.0]), jnp.zeros(6), params)
    assert out.state.arrivals is None
    assert bool(out.info.is_success) and bool(learner_terminated(out.terminated, out.info, params))


@pytest.mark.parametrize("reward", ["v1", "v2"])
def test_observed_reward_distance__is_the_norm_of_the_observations_position_error(reward):
    noisy = dict(reward=reward, observation="full", current_model="none", sensor_noise_low=0.5, sensor_noise_high=1.0)
    params = env.make_env_params(EnvConfig(**noisy, reward_distance="observed"))
    true_params = env.make_env_params(EnvConfig(**noisy))
    action = jnp.full(6, 50.0)
    start = _at(params, [15.0, 0.0, 0.0])
    first = STEP(jax.random.key(5), start, action, params)
    # Before the first step the code holds the reset's true distance (getGoalDistace); after it, the
    # observed ones: the norms of the full observation's position-error entries.
    error_norm = lambda obs: float(jnp.linalg.norm(obs.vector[-9:-6]))

    def expected(d, d_prev, state):
        if not d < d_prev:
            return -10.0
        if reward == "v2":
            return 40.0 * np.exp(-d / 20.0)
        return 200.0 * (d_prev - d) - 10.0 * float(jnp.linalg.norm(jnp.stack(state.vehicle.nu[3:])))

    np.testing.assert_allclose(float(first.reward), expected(error_norm(first.obs), float(start.distance), first.state),
                               rtol=1e-4)
    keys = jax.random.split(jax.random.key(6), 64)
    seconds = jax.vmap(STEP, in_axes=(0, None, None, None))(keys, first.state, action, params)
    for i in range(8):
        second = jax.tree.map(lambda x, i=i: x[i], seconds)
        np.testing.assert_allclose(float(second.reward), expected(error_norm(second.obs), error_norm(first.obs),
                                                                  second.state), rtol=1e-4, atol=1e-4)
    true_rewards = jax.vmap(STEP, in_axes=(0, None, None, None))(keys, first.state, action, true_params).reward
    assert float(jnp.mean(seconds.reward != true_rewards)) > 0.2  # metres of noise move the reward
    quiet = dict(noisy, sensor_noise_low=0.0, sensor_noise_high=0.0)
    a, b = (STEP(keys[0], first.state, action, env.make_env_params(EnvConfig(**quiet, reward_distance=d)))
            for d in ("true", "observed"))
    np.testing.assert_allclose(float(a.reward), float(b.reward), rtol=1e-5)  # without noise they agree


def test_xy_collisions__off_leaves_only_the_depth_planes():
    for xy_collisions, collides in ((True, True), (False, False)):
        params = env.make_env_params(EnvConfig(**CALM, xy_collisions=xy_collisions))
        state = _at(params, [0.0, 0.0, 0.0]).replace(waypoint=jnp.array([-10.0, 10.0, -30.0]))
        state = state.replace(vehicle=VehicleState.from_arrays(jnp.array([31.0, 0, -20, 0, 0, 0]), jnp.zeros(6),
                                                               jnp.zeros(6)))
        assert bool(STEP(jax.random.key(4), state, jnp.zeros(6), params).info.is_collision) == collides


def test_delayed_applied_prev_action__the_state_holds_a_t_minus_1_after_noise_mapped_to_0_1():
    params = env.make_env_params(EnvConfig(reward="v2", observation="full", prev_action="delayed_applied"))
    obs, state = env.reset(jax.random.key(1), params)
    prev = lambda o: np.asarray(o.vector[-6:])  # the full variant ends with the previous action
    np.testing.assert_array_equal(prev(obs), 0.5)  # the code's first past_action, zeros, as (0 + 1) / 2
    first = STEP(jax.random.key(2), state, jnp.full(6, 120.0), params)
    np.testing.assert_array_equal(prev(first.obs), 0.5)  # s(1) still holds the action before a(0)
    second = STEP(jax.random.key(3), first.state, jnp.full(6, -60.0), params)
    applied = np.asarray(first.info.applied_command) / 240.0
    assert np.std(applied) > 1e-3  # a(0) = 0.5 plus each thruster's own noise
    np.testing.assert_allclose(prev(second.obs), (applied + 1.0) / 2.0, rtol=1e-6)
    # The text's: the last command over max_command_rad_s, before noise.
    text = env.make_env_params(EnvConfig(reward="v2", observation="full"))
    _, text_state = env.reset(jax.random.key(1), text)
    np.testing.assert_allclose(prev(STEP(jax.random.key(2), text_state, jnp.full(6, 60.0), text).obs), 0.25)


# ---- the trainer: the bootstrapped success, the update rate ------------------------------------------

def _tiny(**changes) -> TrainConfig:
    base = TrainConfig(num_envs=2, updates_per_iteration=1, learning_starts=32, random_steps=32,
                       iterations_per_chunk=20, env=EnvConfig(max_steps=15, reward="v2", potential_scale=0.0),
                       sac=SacConfig(hidden_sizes=(8,), batch_size=16, buffer_size=4096))
    return dataclasses.replace(base, **changes)


def _run(config: TrainConfig, chunks: int = 1):
    trainer = make_study_trainer(config)
    chunk = jax.jit(trainer.run_chunk)
    state, outputs = trainer.init(jnp.asarray(0)), []
    for _ in range(chunks):
        state, metrics = chunk(state, member_params(config))
        outputs.append(metrics)
    return state, jax.tree.map(lambda *xs: np.concatenate(xs), *outputs)


@pytest.mark.parametrize("success_end, length, terminal", [("terminal", 1, True), ("second_arrival", 2, False)])
def test_trainer__stores_arrivals_as_the_success_end_says(success_end, length, terminal):
    # A 1 km sphere: every step is an arrival, so every episode is one success of 1 or 2 steps.
    config = _tiny(env=dataclasses.replace(_tiny().env, success_radius=1000.0, success_end=success_end))
    state, metrics = _run(config)
    done = metrics.is_done
    assert np.all(metrics.is_success[done]) and np.all(metrics.episode_length[done] == length)
    stored = jax.tree.map(lambda x: np.asarray(x)[: int(state.buffer.size)], state.buffer.storage)
    assert np.all(stored.reward == 500.0)
    assert np.all(stored.terminated == terminal)  # second_arrival: Q bootstraps through both +500 steps


def test_trainer__one_update_per_env_step_from_2000_transitions_with_the_policy_acting_from_the_start():
    config = _tiny(num_envs=1, learning_starts=2000, random_steps=0, iterations_per_chunk=1000,
                   env=EnvConfig(max_steps=100))
    state, metrics = _run(config, chunks=3)
    learned = metrics.did_learn
    assert not learned[:1999].any() and learned[1999:].all()  # from the 2000th transition on
    assert int(state.grad_steps) == int(state.env_steps) - 1999 == 1001
    # The policy's first actions are tanh(N(0, 1)) draws (its initial mean 0, std 1), not U[-1, 1]:
    # E[tanh(z)^2] = 0.394 against 1/3 for uniform random actions.
    actions = np.asarray(state.buffer.storage.action[:2000])
    nodes, weights = np.polynomial.hermite.hermgauss(100)
    expected = float(np.sum(weights * np.tanh(np.sqrt(2.0) * nodes) ** 2) / np.sqrt(np.pi))
    assert abs(float(np.mean(actions**2)) - expected) < 0.01 and abs(expected - 1 / 3) > 0.05


def test_trainer__stores_the_applied_command_where_the_published_code_stores_its_noisy_action():
    config = _tiny(iterations_per_chunk=16)  # 32 transitions, all before the first update
    policy, _ = _run(config)
    applied, _ = _run(dataclasses.replace(config, stored_action="applied"))
    # The same episodes (nothing has learned yet); the stored actions differ by the actuator noise,
    # N(0, s^2) with s ~ U[0.01, 0.05] of the command range per thruster and step (the env's, the code's).
    difference = np.asarray(applied.buffer.storage.action - policy.buffer.storage.action)[:32]
    np.testing.assert_array_equal(np.asarray(applied.buffer.storage.obs), np.asarray(policy.buffer.storage.obs))
    assert 0.01 < float(np.std(difference)) < 0.05 and abs(float(np.mean(difference))) < 0.01
    quiet = dataclasses.replace(config.env, action_noise_low=0.0, action_noise_high=0.0)
    a, _ = _run(dataclasses.replace(config, env=quiet))
    b, _ = _run(dataclasses.replace(config, env=quiet, stored_action="applied"))
    np.testing.assert_allclose(np.asarray(a.buffer.storage.action), np.asarray(b.buffer.storage.action), atol=1e-6)
