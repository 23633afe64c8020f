"""Rewards: the study's v1 and v2 formulas, and the potential reward against hand-computed values."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import ConfigError, EnvConfig, SacConfig, TrainConfig
from auvjax.task import env, rewards

V1 = env.make_env_params(EnvConfig(reward="v1"))
V2 = env.make_env_params(EnvConfig(reward="v2"))
POTENTIAL = env.make_env_params(EnvConfig(reward="potential", potential_scale=10.0, shaping_gamma=0.99,
                                          energy_weight=0.0))
ENERGY = env.make_env_params(EnvConfig(reward="potential", potential_scale=10.0, shaping_gamma=0.99,
                                       energy_weight=0.002))
PROGRESS = env.make_env_params(EnvConfig(reward="potential", potential_scale=10.0, shaping_gamma=1.0,
                                         energy_weight=0.0))
OMEGA = jnp.array([0.0, 0.3, 0.4])  # ||omega|| = 0.5 rad/s
COMMAND = jnp.array([100.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # ||u|| = 100 rad/s
MID_DEPTH = jnp.float32(-30.0)  # 29 m from both depth planes (-1 and -60 m): no depth potential


def _reward(params, d, prev, success=False, failure=False, command=COMMAND):
    return float(rewards.compute_reward(jnp.float32(d), jnp.float32(prev), OMEGA, command, jnp.asarray(success),
                                        jnp.asarray(failure), params, depth=MID_DEPTH, prev_depth=MID_DEPTH))


def test_rewards__v1_and_v2_follow_the_study_formulas():
    assert _reward(V2, 10.0, 10.5) == pytest.approx(40 * np.exp(-10 / 20))
    assert _reward(V2, 10.5, 10.0) == -10.0
    assert _reward(V1, 10.0, 10.5) == pytest.approx(200 * 0.5 - 10 * 0.5)
    assert _reward(V1, 10.5, 10.0) == -10.0
    for params in (V1, V2):
        assert _reward(params, 1.0, 2.0, success=True) == 500.0
        assert _reward(params, 1.0, 2.0, failure=True) == -550.0


def test_rewards__potential_against_hand_computed_values():
    # Approach 10.5 m -> 10.0 m: 0.99 * (-10 * 10) - (-10 * 10.5) = -99 + 105 = 6.
    assert _reward(POTENTIAL, 10.0, 10.5) == pytest.approx(6.0, abs=1e-4)
    # Retreat 10.0 m -> 10.5 m: 0.99 * (-105) + 100 = -3.95.
    assert _reward(POTENTIAL, 10.5, 10.0) == pytest.approx(-3.95, abs=1e-4)
    # Hovering at 3.1 m, just outside the 3 m sphere: (1 - 0.99) * 10 * 3.1 = +0.31 per step ...
    assert _reward(POTENTIAL, 3.1, 3.1) == pytest.approx(0.31, abs=1e-4)
    # ... while arriving from there pays 500 + 0.99 * (-29) + 31 = 502.29 (Phi keeps its value at the terminal state).
    assert _reward(POTENTIAL, 2.9, 3.1, success=True) == pytest.approx(502.29, abs=1e-3)
    # A collision moving out from 12 m to 12.5 m: -550 + 0.99 * (-125) + 120 = -553.75.
    assert _reward(POTENTIAL, 12.5, 12.0, failure=True) == pytest.approx(-553.75, abs=1e-3)
    # A timeout step is not terminal: the ordinary shaping (the learner bootstraps V(s')).
    assert _reward(POTENTIAL, 8.0, 8.2) == pytest.approx(0.99 * -80.0 + 82.0, abs=1e-4)
    # The energy cost: w ||u|| = 0.002 * 100 = 0.2 on every step, terminal or not.
    assert _reward(ENERGY, 10.0, 10.5) == pytest.approx(6.0 - 0.2, abs=1e-4)
    assert _reward(ENERGY, 2.9, 3.1, success=True) == pytest.approx(502.29 - 0.2, abs=1e-3)
    assert _reward(ENERGY, 10.0, 10.5, command=jnp.zeros(6)) == pytest.approx(6.0, abs=1e-4)


def test_rewards__potential_with_shaping_gamma_1_pays_progress_and_charges_the_distance_left():
    # F = Phi(s') - Phi(s) = c (d - d'): approach 10.5 -> 10.0 m pays 10 * 0.5 = 5, the retreat costs 5 ...
    assert _reward(PROGRESS, 10.0, 10.5) == pytest.approx(5.0, abs=1e-4)
    assert _reward(PROGRESS, 10.5, 10.0) == pytest.approx(-5.0, abs=1e-4)
    # ... hovering at 3.1 m pays nothing (at shaping_gamma = gamma it paid +0.31 per step) ...
    assert _reward(PROGRESS, 3.1, 3.1) == 0.0
    # ... and that is the exact shaping minus (1 - gamma) c d' per step: a cost for the distance still to go.
    for d, prev in ((10.0, 10.5), (10.5, 10.0), (3.1, 3.1), (17.2, 17.0)):
        assert _reward(PROGRESS, d, prev) == pytest.approx(_reward(POTENTIAL, d, prev) - 0.01 * 10.0 * d, abs=1e-4)
    assert _reward(PROGRESS, 2.9, 3.1, success=True) == pytest.approx(502.0, abs=1e-3)


DEPTH = env.make_env_params(EnvConfig(reward="potential", potential_scale=10.0, shaping_gamma=1.0,
                                      energy_weight=0.0, boundary_scale=20.0, boundary_margin=5.0))


def _depth_reward(z, prev_z, d=10.0, prev=10.0, success=False, failure=False, params=DEPTH):
    return float(rewards.compute_reward(jnp.float32(d), jnp.float32(prev), OMEGA, jnp.zeros(6), jnp.asarray(success),
                                        jnp.asarray(failure), params, depth=jnp.float32(z),
                                        prev_depth=jnp.float32(prev_z)))


def test_rewards__depth_potential_charges_the_band_next_to_the_surface_and_the_bottom():
    # Planes at z = -1 (surface) and -60 m (bottom); band m = 5 m; k = 20 per m; c = 10 per m, g = 1.
    assert _depth_reward(-30.0, -30.2) == 0.0  # mid-box: nothing
    assert _depth_reward(-6.0, -7.0) == 0.0  # rising to the band's edge (clearance 6 -> 5 m): still nothing
    # Rising from -7 (clearance 6 m, outside) to -4 m (clearance 3 m): Phi_z goes 0 -> -20 * 2 = -40.
    assert _depth_reward(-4.0, -7.0) == pytest.approx(-40.0, abs=1e-4)
    # Deeper into the band (-4 -> -2 m, clearance 3 -> 1 m) costs 20 per m: -40; backing out refunds it.
    assert _depth_reward(-2.0, -4.0) == pytest.approx(-40.0, abs=1e-4)
    assert _depth_reward(-4.0, -2.0) == pytest.approx(40.0, abs=1e-4)
    # The bottom's band alike: -57 -> -59 m (clearance 3 -> 1 m).
    assert _depth_reward(-59.0, -57.0) == pytest.approx(-40.0, abs=1e-4)
    # With the distance shaping: approaching 10.5 -> 10 m inside the band (3 -> 2 m clearance): 5 - 20.
    assert _depth_reward(-3.0, -4.0, d=10.0, prev=10.5) == pytest.approx(5.0 - 20.0, abs=1e-4)
    # A collision through the surface from -1.5 m (clearance 0.5 m) to -0.8 m (-0.2 m): Phi keeps its value,
    # -550 - 20 * (5.2 - 4.5) = -564.
    assert _depth_reward(-0.8, -1.5, failure=True) == pytest.approx(-564.0, abs=1e-3)
    # Arriving at a waypoint next to the surface while rising -4 -> -3 m (clearance 3 -> 2 m): the band's
    # cost stays paid at the terminal state, 500 + 10 * (3.5 - 2.9) - 20 * 1 = 486.
    assert _depth_reward(-3.0, -4.0, d=2.9, prev=3.5, success=True) == pytest.approx(486.0, abs=1e-3)
    # k = 0 (the default) is the plain potential reward, wherever the vehicle is.
    assert _depth_reward(-2.0, -4.0, params=PROGRESS) == 0.0


def test_rewards__depth_potential_keeps_arriving_worth_more_than_never_arriving():
    EnvConfig(reward="potential", potential_scale=50.0, boundary_scale=60.0, boundary_margin=5.0)  # 150 + 300 < 500
    with pytest.raises(ConfigError, match="boundary_scale"):
        EnvConfig(reward="potential", potential_scale=50.0, boundary_scale=80.0, boundary_margin=5.0)  # 150 + 400
    with pytest.raises(ConfigError, match="boundary_scale"):
        EnvConfig(boundary_scale=-1.0)


def test_rewards__potential_shaping_telescopes_on_a_trajectory():
    """Sum_t gamma^t F_t = -Phi(s_0) + gamma^T Phi(s_T), terminal or not (Ng et al. 1999)."""
    gamma, scale = 0.99, 10.0
    distances = jnp.asarray([25.0, 24.2, 24.9, 23.1, 20.0, 20.0, 14.3, 9.0, 5.5, 3.4, 2.7], jnp.float32)
    steps = distances.shape[0] - 1
    success = jnp.arange(1, steps + 1) == steps  # the last step arrives
    zero = jnp.zeros(6)
    reward = lambda d, prev, s: rewards.compute_reward(d, prev, OMEGA, zero, s, jnp.asarray(False), POTENTIAL,
                                                       depth=MID_DEPTH, prev_depth=MID_DEPTH)
    step_rewards = jax.vmap(reward)(distances[1:], distances[:-1], success)
    discounts = gamma ** np.arange(steps)
    shaped_return = float(np.sum(discounts * np.asarray(step_rewards)))
    sparse_return = 500.0 * gamma ** (steps - 1)
    assert shaped_return == pytest.approx(sparse_return + scale * 25.0 - gamma**steps * scale * 2.7, rel=1e-5)
    # Not terminal at the end (a timeout): the same telescoping sum, without the +500.
    open_reward = lambda d, prev: rewards.compute_reward(d, prev, OMEGA, zero, jnp.asarray(False), jnp.asarray(False),
                                                         POTENTIAL, depth=MID_DEPTH, prev_depth=MID_DEPTH)
    open_rewards = jax.vmap(open_reward)(distances[1:], distances[:-1])
    open_return = float(np.sum(discounts * np.asarray(open_rewards)))
    assert open_return == pytest.approx(scale * 25.0 - gamma**steps * scale * 2.7, rel=1e-5)


def _discounted_value(distances, gamma=0.99):
    """Discounted potential-reward return of a distance sequence; it arrives if the last distance is < 3 m."""
    distances = jnp.asarray(distances, jnp.float32)
    steps = distances.shape[0] - 1
    success = (jnp.arange(1, steps + 1) == steps) & (distances[-1] < 3.0)
    step_rewards = jax.vmap(lambda d, prev, s: rewards.compute_reward(d, prev, OMEGA, jnp.zeros(6), s,
                                                                      jnp.asarray(False), POTENTIAL,
                                                                      depth=MID_DEPTH, prev_depth=MID_DEPTH))(
        distances[1:], distances[:-1], success)
    return float(np.sum(gamma ** np.arange(steps) * np.asarray(step_rewards)))


def test_rewards__potential_never_pays_loitering_or_creeping_more_than_arriving():
    """Discounted values from 6 m of the behaviours the README compares (no energy cost, 5000 steps ~ forever)."""
    gamma, horizon = 0.99, 5000
    arrive = _discounted_value(np.linspace(6.0, 2.9, 21))  # 20 steps straight in
    loiter = _discounted_value(np.where(np.arange(horizon) % 2 == 0, 6.0, 5.5))  # closer on half the steps
    creep = _discounted_value(3.0001 + 2.9999 * np.exp(-np.arange(horizon) / 50.0))  # in, never inside 3 m
    assert arrive == pytest.approx(60.0 + 500.0 * gamma**19 - 10.0 * 2.9 * gamma**20, rel=1e-4)
    # Both never-arriving behaviours are worth -Phi(s_0) = 60 and no more: arriving beats them by
    # gamma^19 (500 - 0.99 c d_T) > 0.
    assert loiter == pytest.approx(60.0, abs=0.1) and creep == pytest.approx(60.0, abs=0.1)
    assert arrive - max(loiter, creep) > 380.0


def test_rewards__failure_penalty_sets_the_potential_rewards_cost_of_failing_and_leaves_v1_v2_alone():
    harsh = env.make_env_params(EnvConfig(reward="potential", potential_scale=10.0, shaping_gamma=0.99,
                                          energy_weight=0.0, failure_penalty=1100.0))
    # The collision of the hand-computed case above, at 1100: -1100 + 0.99 * (-125) + 120 = -1103.75 ...
    assert _reward(harsh, 12.5, 12.0, failure=True) == pytest.approx(-1103.75, abs=1e-3)
    # ... while arrival, ordinary steps and the study's rewards are unchanged.
    assert _reward(harsh, 2.9, 3.1, success=True) == _reward(POTENTIAL, 2.9, 3.1, success=True)
    assert _reward(harsh, 10.0, 10.5) == _reward(POTENTIAL, 10.0, 10.5)
    study = env.make_env_params(EnvConfig(reward="v2", failure_penalty=1100.0))
    assert _reward(study, 1.0, 2.0, failure=True) == -550.0
    with pytest.raises(ConfigError, match="failure_penalty must be >= 0"):
        EnvConfig(failure_penalty=-1.0)


def test_rewards__potential_config_checks():
    # The potential reward's own fields (c, g, w) leave the study's rewards exactly as written.
    for name, study in (("v1", V1), ("v2", V2)):
        other = env.make_env_params(EnvConfig(reward=name, energy_weight=0.01, potential_scale=20.0))
        for d, prev in ((10.0, 10.5), (10.5, 10.0)):
            assert _reward(other, d, prev) == _reward(study, d, prev)
    with pytest.raises(ConfigError, match=r"shaping_gamma \(0.95\) must lie in \[sac.gamma, 1\]"):
        TrainConfig(env=EnvConfig(reward="potential", shaping_gamma=0.95), sac=SacConfig(gamma=0.99))
    with pytest.raises(ConfigError, match="shaping_gamma"):
        EnvConfig(reward="potential", shaping_gamma=1.01)
    for shaping_gamma in (0.99, 0.995, 1.0):  # exact shaping, and shaping plus a distance cost
        TrainConfig(env=EnvConfig(reward="potential", shaping_gamma=shaping_gamma), sac=SacConfig(gamma=0.99))
    with pytest.raises(ConfigError, match="potential_scale"):
        EnvConfig(potential_scale=-1.0)
    with pytest.raises(ConfigError, match="must be < 500"):
        EnvConfig(potential_scale=170.0)  # 170 x 3 m: arriving would be worth less than never arriving
    with pytest.raises(ConfigError, match="reward"):
        EnvConfig(reward="v3")
