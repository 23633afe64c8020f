"""The Gymnasium adapter: Gymnasium's own checker, SAME_STEP auto-reset on a hand-made case, and
episodes equal to auvjax's rollout for the same seed and actions."""

import warnings

import gymnasium  # the optional extra auvjax[gym]; the test extra installs it
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from auvjax import gym as auvjax_gym
from auvjax import rollout, vehicles
from auvjax.config import ConfigError, EnvConfig
from auvjax.policies.base import Policy
from auvjax.task import env as env_lib
from auvjax.vehicles import load_vehicle

REXROV2 = load_vehicle("rexrov2")

# Gymnasium's heuristics warn about unbounded Box limits (noisy positions and velocities have none).
EXPECTED_WARNINGS = ("infinity",)


def test_gym__check_env_passes_on_the_registered_env():
    env = gymnasium.make(auvjax_gym.ENV_ID, observation="no_position", reward="v1")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    unexpected = [str(w.message) for w in caught if not any(text in str(w.message) for text in EXPECTED_WARNINGS)]
    assert not unexpected, unexpected
    assert env.unwrapped.observation_space.shape == (20,)
    assert env.unwrapped.config.reward == "v1"


def test_gym__the_vehicle_is_an_argument_of_the_generic_id_and_the_study_has_its_own():
    blue = gymnasium.make(auvjax_gym.ENV_ID, vehicle="bluerov2_heavy").unwrapped
    assert blue.config.vehicle == "bluerov2_heavy" and blue.action_space.shape == (8,)  # its eight T200s
    assert blue.config.success_radius == 0.5  # that vehicle's env defaults come with it (docs/vehicles.md §1)
    rexrov = gymnasium.make(auvjax_gym.REXROV2_ENV_ID).unwrapped
    assert rexrov.config == gymnasium.make(auvjax_gym.ENV_ID).unwrapped.config == EnvConfig()
    assert rexrov.action_space.shape == (6,)
    with pytest.raises(ConfigError, match="unknown vehicle 'bluerov3'"):
        gymnasium.make(auvjax_gym.ENV_ID, vehicle="bluerov3")


def test_gym__spaces_have_the_real_bounds():
    space = auvjax_gym.observation_space(EnvConfig(observation="full"), REXROV2)
    # full = position 3, euler 3, linear 3, angular 3, pitch error, yaw error, position error 3, prev action 6
    assert space.shape == (23,)
    assert np.all(space.high[3:6] == np.float32(np.pi)) and np.all(space.high[12:14] == np.float32(np.pi))
    assert np.all(np.isinf(space.high[:3])) and np.all(np.isinf(space.high[6:12]))
    assert space.high[-1] == pytest.approx(240.85 / 240.0, abs=1e-3)  # thrusters' limit over the action scale
    sin_cos = auvjax_gym.observation_space(EnvConfig(observation="full_sin_cos"), REXROV2)
    assert sin_cos.shape == (26,) and np.all(sin_cos.high[3:9] == 1.0) and np.all(sin_cos.low[3:9] == -1.0)
    distance = auvjax_gym.observation_space(EnvConfig(observation="distance_only"), REXROV2)
    assert distance.low[4] == 0.0 and np.isinf(distance.high[4])
    action = auvjax_gym.action_space(REXROV2)
    assert action.shape == (6,) and np.all(action.low == -1.0) and np.all(action.high == 1.0)


def _replay_policy(max_command: float) -> Policy:
    """A policy that plays the action sequence it is given as params (T, 6), one row per step."""
    return Policy(init_carry=lambda actions, obs: jnp.zeros((), jnp.int32),
                  act=lambda actions, step, obs, key: (actions[step] * max_command, step + 1))


@pytest.mark.parametrize("vehicle", ["rexrov2", "remus100"])
def test_gym__an_episode_equals_auvjax_rollout_for_the_same_seed_and_actions(vehicle):
    env = gymnasium.make(auvjax_gym.env_id(vehicle), max_steps=60).unwrapped
    config, params = env.config, env.params
    assert vehicle != "rexrov2" or config == EnvConfig(max_steps=60)  # the study's id and env, under another name
    count = params.vehicle.actuators.count  # six thrusters; the REMUS 100's rudder, stern planes and propeller
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (60, count)).astype(np.float32)
    episodes = rollout.episode_keys(5, 2)
    for episode in range(2):  # reset(seed=5) then reset(): episodes 0 and 1 of evaluate.py's seed 5
        obs, _ = env.reset(seed=5) if episode == 0 else env.reset()
        record = jax.jit(rollout.rollout, static_argnums=(1, 4))(
            params, _replay_policy(config.max_command_rad_s), jnp.asarray(actions), episodes[episode], 60)
        first_obs, _ = env_lib.reset(jax.random.split(episodes[episode])[0], params)
        # The same numbers up to float32 rounding (two XLA programs fuse the arithmetic differently).
        np.testing.assert_allclose(obs, np.asarray(first_obs.vector), rtol=1e-5, atol=1e-5)
        length = int(np.sum(np.asarray(record.valid)))
        rewards, distances, flags = [], [], []
        for t in range(length):
            obs, reward, terminated, truncated, info = env.step(actions[t])
            rewards.append(reward)
            distances.append(info["distance"])
            flags.append((terminated, truncated))
        assert terminated or truncated
        np.testing.assert_allclose(rewards, np.asarray(record.reward)[:length], rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(distances, np.asarray(record.distance)[:length], rtol=1e-6, atol=1e-5)
        assert flags == list(zip(np.asarray(record.terminated)[:length].tolist(),
                                 np.asarray(record.truncated)[:length].tolist(), strict=True))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(actions[0])


@pytest.mark.slow
def test_gym__vector_env_auto_resets_in_same_step_mode():
    # Seed 0's episode 2 starts 2.86 m from its waypoint in the text box: hovering arrives on the first step there.
    num_envs = 4
    vec = gymnasium.make_vec(auvjax_gym.ENV_ID, num_envs=num_envs, vectorization_mode="vector_entry_point",
                             max_steps=3, waypoint_box="text")
    assert vec.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    obs, _ = vec.reset(seed=0)
    single = auvjax_gym.WaypointEnv(max_steps=3, waypoint_box="text")
    single_obs, _ = single.reset(seed=0)
    np.testing.assert_allclose(obs[0], single_obs, rtol=1e-5, atol=1e-5)  # sub-env 0: episode 0, as the single env
    zero = np.zeros((num_envs, 6), np.float32)
    obs, reward, terminated, truncated, info = vec.step(zero)
    assert terminated.tolist() == [False, False, True, False] and not truncated.any()
    assert reward[2] > 490.0  # +500 on arrival
    assert info["_final_obs"].tolist() == [False, False, True, False]
    assert info["final_info"]["is_success"][2] and info["final_info"]["_is_success"][2]
    assert info["final_obs"][0] is None and info["final_obs"][2].shape == (26,)  # the default, full_sin_cos
    assert not info["_distance"][2] and info["_distance"][0]  # the finished env's step info is its final_info
    # Sub-env 2 now flies episode 2 + 4 = 6 of seed 0: its first observation.
    fresh = auvjax_gym.start_envs(num_envs, jnp.int32(0), jnp.int32(4), vec.unwrapped.params)
    np.testing.assert_allclose(obs[2], np.asarray(fresh.vector[2]), rtol=1e-5, atol=1e-5)
    assert not np.array_equal(info["final_obs"][2], obs[2])
    obs, reward, terminated, truncated, info = vec.step(zero)
    assert not terminated.any() and not truncated.any() and "final_obs" not in info
    obs, reward, terminated, truncated, info = vec.step(zero)
    # Step 3: the time limit ends episodes 0, 1 and 3 (truncated, not terminated); episode 6 is at its step 2.
    assert truncated.tolist() == [True, True, False, True] and not terminated.any()
    assert info["_final_obs"].tolist() == [True, True, False, True]
    np.testing.assert_array_equal(np.asarray(vec.unwrapped._envs.episode), [4, 5, 6, 7])


def test_gym__seeding_reproduces_and_bad_input_is_named():
    env = auvjax_gym.WaypointEnv()
    first, _ = env.reset(seed=11)
    again, _ = env.reset(seed=11)
    other, _ = env.reset(seed=12)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    with pytest.raises(ValueError, match=r"shape \(6,\)"):
        env.step(np.zeros(5))
    with pytest.raises(ConfigError, match="unknown key.*bogus"):
        auvjax_gym.WaypointEnv(bogus=1)
    with pytest.raises(ConfigError, match="observation"):
        auvjax_gym.WaypointEnv(observation="nope")
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    vec = auvjax_gym.WaypointVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 6)))
    vec.reset(seed=1)
    with pytest.raises(ValueError, match=r"shape \(2, 6\)"):
        vec.step(np.zeros((3, 6)))
    with pytest.raises(ConfigError, match="num_envs"):
        auvjax_gym.WaypointVectorEnv(0)


def test_gym__every_shipped_vehicle_has_its_id_and_the_fin_vehicle_takes_three_commands():
    assert {auvjax_gym.ENV_ID, auvjax_gym.REXROV2_ENV_ID} < set(gymnasium.registry)
    for name in vehicles.names():
        assert gymnasium.make(auvjax_gym.env_id(name)).unwrapped.config.vehicle == name
    env = gymnasium.make(auvjax_gym.env_id("remus100"))
    remus = env.unwrapped
    assert env.action_space.shape == (3,)
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    assert remus.config.success_radius == 20.0 and remus.config.max_command_rad_s == 1.0  # its file's env defaults
    assert remus.observation_space.high[-1] == 1.0  # prev_action: the command limit (1) over the action scale (1)
    env.reset(seed=3)
    distances, speeds = [], []
    for _ in range(30):  # full propeller, fins centred: the hull accelerates from rest along its axis
        obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        distances.append(info["distance"])
        speeds.append(float(np.linalg.norm([component[0] for component in remus._envs.state.vehicle.nu[:3]])))
    assert not (terminated or truncated) and np.all(np.isfinite(obs)) and obs.shape == remus.observation_space.shape
    assert info["command_norm"] == pytest.approx(1.0, abs=0.2)  # the propeller's 1 plus the actuator noise
    assert 0.5 < speeds[-1] < 2.6 and speeds[-1] > speeds[0]  # towards its 2.5 m/s top speed (docs/vehicles.md §9)
    with pytest.raises(ValueError, match=r"shape \(3,\) \(rudder, stern planes, propeller commands"):
        env.step(np.zeros(6, np.float32))
    vec = gymnasium.make_vec(auvjax_gym.env_id("remus100"), num_envs=2, vectorization_mode="vector_entry_point")
    assert vec.single_action_space.shape == (3,) and vec.action_space.shape == (2, 3)
    obs, _ = vec.reset(seed=3)
    single_obs, _ = gymnasium.make(auvjax_gym.env_id("remus100")).reset(seed=3)
    np.testing.assert_allclose(obs[0], single_obs, rtol=1e-5, atol=1e-5)  # sub-env 0 flies the single env's episode
    obs, reward, terminated, truncated, info = vec.step(np.tile([0.0, 0.0, 1.0], (2, 1)).astype(np.float32))
    assert obs.shape == (2, remus.observation_space.shape[0]) and np.all(np.isfinite(reward))
    with pytest.raises(ValueError, match=r"shape \(2, 3\)"):
        vec.step(np.zeros((2, 6), np.float32))
