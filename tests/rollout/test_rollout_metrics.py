"""One rollout for every policy, paired episodes, and the study's metrics on known records."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import metrics, rollout
from auvjax.config import EnvConfig, PidConfig
from auvjax.dynamics import actuators
from auvjax.policies import pid
from auvjax.policies.base import Policy
from auvjax.task import env

PARAMS = env.make_env_params(EnvConfig(max_steps=40))
PID_PARAMS = pid.make_pid_params(PidConfig(), PARAMS.vehicle, 0.1)
CONSTANT = Policy(init_carry=lambda p, obs: jnp.zeros(()),
                  act=lambda p, carry, obs, key: (jnp.full(6, p), carry + 1.0))


def _batch(policy, policy_params, n=3, steps=40):
    return jax.jit(lambda k: rollout.rollout_batch(PARAMS, policy, policy_params, k, steps))(rollout.episode_keys(5, n))


@pytest.mark.slow
def test_rollout__pid_and_other_policies_give_records_of_identical_structure_on_paired_episodes():
    a, b = _batch(pid.PID_POLICY, PID_PARAMS), _batch(CONSTANT, jnp.float32(50.0))
    chex.assert_trees_all_equal_shapes_and_dtypes(a, b)
    np.testing.assert_array_equal(np.asarray(a.waypoint), np.asarray(b.waypoint))  # same episodes
    assert not np.allclose(np.asarray(a.position), np.asarray(b.position))


def test_rollout__valid_mask_stops_at_the_end_of_the_episode():
    params = env.make_env_params(EnvConfig(max_steps=15))
    keys = rollout.episode_keys(2, 2)
    record = jax.jit(lambda k: rollout.rollout_batch(params, CONSTANT, jnp.float32(0.0), k, 25))(keys)
    valid = np.asarray(record.valid)
    assert valid[:, :15].all() and not valid[:, 15:].any()
    assert np.asarray(record.truncated)[:, 14].all()
    np.testing.assert_array_equal(np.asarray(metrics.episode_length(record)), [15, 15])


@pytest.mark.slow
def test_rollout__vmapped_batch_equals_single_rollouts():
    # XLA vectorises the PID's small matrix products by batch size, and the sums' float32 rounding
    # (about 6e-8 relative) differs between the two programs, by CPU (AVX2, AVX-512) too. The PID
    # multiplies it: errors of tens of metres through Kp = 1.2e4 N/m move a thruster's demand by
    # hundredths of a newton, and near zero thrust the command sqrt(|f| / k_r) has an unbounded slope.
    # So the comparison is on what does not amplify rounding: the outcomes exactly, the thrusts to
    # 0.5 N (3e-4 of the 1540 N clip; measured at most 0.025 N over 8 episodes) and the path to 0.1 mm
    # (measured 2e-6 m after 40 steps).
    keys = rollout.episode_keys(3, 2)
    batch = jax.jit(lambda k: rollout.rollout_batch(PARAMS, pid.PID_POLICY, PID_PARAMS, k, 40))(keys)
    thrust = lambda command: np.asarray(actuators.thrust(PID_PARAMS.rotor_constant, PID_PARAMS.reverse_rotor_constant,
                                                         command))
    for i in range(2):
        single = jax.jit(lambda k: rollout.rollout(PARAMS, pid.PID_POLICY, PID_PARAMS, k, 40))(keys[i])
        one = jax.tree.map(lambda x, i=i: np.asarray(x[i]), batch)
        for name in ("valid", "terminated", "truncated", "is_success", "is_collision", "is_diverged", "leg"):
            np.testing.assert_array_equal(getattr(one, name), np.asarray(getattr(single, name)), err_msg=name)
        np.testing.assert_allclose(thrust(one.command), thrust(single.command), rtol=0, atol=0.5)
        for name in ("position", "distance", "waypoint", "start_position"):
            np.testing.assert_allclose(getattr(one, name), np.asarray(getattr(single, name)), rtol=0, atol=1e-4,
                                       err_msg=name)
        np.testing.assert_allclose(one.euler, np.asarray(single.euler), rtol=0, atol=1e-5)


def test_rollout__a_policy_that_reads_only_the_vector_flies_the_same_episodes_without_the_odometry():
    # The default task measures the PID's odometry every step from counters of its own; a policy that
    # never reads obs.sensors (the SAC) is rolled out without it, and every recorded number is unchanged.
    seen = []

    def act(weights, carry, obs, key):
        seen.append(obs.sensors.quaternion is None)  # at trace time: was the odometry measured?
        return 200.0 * jnp.tanh(weights @ obs.vector), carry

    weights = jax.random.normal(jax.random.key(4), (6, PARAMS.obs_dim)) * 0.3
    vector_only = Policy(init_carry=lambda p, obs: jnp.zeros(()), act=act, reads_sensors=False)
    reading = Policy(init_carry=lambda p, obs: jnp.zeros(()), act=act)
    assert PARAMS.controller_sensors == "odometry"
    without, with_odometry = _batch(vector_only, weights), _batch(reading, weights)
    assert seen == [True, False]
    chex.assert_trees_all_equal(without, with_odometry)
    assert np.ptp(np.asarray(without.command)) > 10.0  # the policy flew: its commands vary


def test_rollout__episode_keys_do_not_depend_on_the_number_of_episodes():
    np.testing.assert_array_equal(jax.random.key_data(rollout.episode_keys(0, 3)),
                                  jax.random.key_data(rollout.episode_keys(0, 10)[:3]))


def _record(position, command, valid, success, collision=None, truncated=None):
    position, command, valid = (jnp.asarray(x, jnp.float32) for x in (position, command, valid))
    b, t = valid.shape
    z = jnp.zeros((b, t), bool)
    flag = lambda rows: z.at[:, -1].set(jnp.asarray(rows)) if rows is not None else z
    return rollout.RolloutRecord(
        position=position, euler=jnp.zeros((b, t, 3)), command=command, reward=jnp.zeros((b, t)),
        terminated=flag(success), truncated=flag(truncated), is_success=flag(success), is_collision=flag(collision),
        is_diverged=z, distance=jnp.zeros((b, t)), valid=valid.astype(bool), leg=jnp.zeros((b, t), jnp.int32),
        waypoint=jnp.tile(jnp.array([10.0, 0.0, -20.0]), (b, 1)),
        start_position=jnp.tile(jnp.array([0.0, 0.0, -20.0]), (b, 1)),
        waypoints=jnp.tile(jnp.array([[10.0, 0.0, -20.0]]), (b, 1, 1)), num_legs=jnp.ones((b,), jnp.int32))


def test_metrics__cross_track_error_is_distance_to_the_start_waypoint_line():
    position = [[[2.0, 3.0, -20.0], [5.0, 0.0, -16.0], [-1.0, 0.0, -20.0]]]
    record = _record(position, np.zeros((1, 3, 6)), [[1, 1, 1]], [True])
    np.testing.assert_allclose(np.asarray(metrics.cross_track_error(record)), [[3.0, 4.0, 0.0]], atol=1e-6)


def test_metrics__table_rows_respect_the_valid_mask_and_successful_episodes():
    position = np.zeros((2, 3, 3)) + np.array([0.0, 0.0, -20.0])
    position[1, :, 1] = 2.0  # episode 1 runs 2 m off the line
    command = np.zeros((2, 3, 6))
    command[0, :, 0] = 3.0  # ||u|| = 3 in episode 0
    command[1, :, 0] = 4.0
    command[1, 2, 0] = 1000.0  # an invalid step must not count
    valid = [[1, 1, 1], [1, 1, 0]]
    record = _record(position, command, valid, success=[True, False], truncated=[False, True])
    record = record.replace(truncated=record.truncated.at[1, 1].set(True).at[1, 2].set(False))
    table = metrics.summary(record)
    assert table["success rate (%)"] == 50.0 and table["timeout rate (%)"] == 50.0
    assert table["collision rate (%)"] == 0.0
    assert table["mean ||u|| (rad/s)"] == pytest.approx((3 * 3 + 2 * 4) / 5)
    assert table["mean ||u|| (rad/s) (S)"] == pytest.approx(3.0)
    assert table["mean steps"] == pytest.approx(2.5) and table["mean steps (S)"] == pytest.approx(3.0)
    assert table["mean d_delta (m)"] == pytest.approx(4 / 5)
    assert table["SD d_delta (m)"] == pytest.approx(np.std([0, 0, 0, 2, 2]))
    assert table["mean d_delta (m) (S)"] == pytest.approx(0.0)
    assert table["mean sum ||u|| (1e5 rad/s)"] == pytest.approx((9 + 8) / 2 / 1e5)


def test_metrics__successful_only_rows_are_nan_without_successes():
    record = _record(np.zeros((1, 2, 3)), np.zeros((1, 2, 6)), [[1, 1]], success=[False], collision=[True])
    table = metrics.summary(record)
    assert table["collision rate (%)"] == 100.0 and np.isnan(table["mean steps (S)"])


def test_metrics__outcome_name_is_one_priority_for_every_report():
    assert metrics.OUTCOMES == ("success", "collision", "diverged", "timeout")
    assert metrics.outcome_name(True, True, False, True) == "success"
    assert metrics.outcome_name(False, True, True, False) == "collision"
    assert metrics.outcome_name(False, False, True, True) == "diverged"
    assert metrics.outcome_name(False, False, False, True) == "timeout"
    assert metrics.outcome_name(False, False, False, False) == "unfinished"


def test_metrics__an_episode_with_two_flags_has_one_outcome_and_the_rates_add_up_to_100():
    # Episode 0 reaches the sphere on the step it crosses a collision plane; episode 1 only collides.
    position = np.zeros((2, 3, 3)) + np.array([0.0, 0.0, -20.0])
    record = _record(position, np.zeros((2, 3, 6)), [[1, 1, 1], [1, 1, 1]], [True, False], collision=[True, True])
    outcomes = {name: np.asarray(flag) for name, flag in metrics.episode_outcomes(record).items()}
    np.testing.assert_array_equal(outcomes["success"], [True, False])
    np.testing.assert_array_equal(outcomes["collision"], [False, True])
    table = metrics.summary(record)
    assert table["success rate (%)"] == 50.0 and table["collision rate (%)"] == 50.0
    assert sum(table[f"{name} rate (%)"] for name in metrics.OUTCOMES) == 100.0
    names = [metrics.outcome_name(*(bool(outcomes[n][i]) for n in metrics.OUTCOMES)) for i in range(2)]
    assert names == ["success", "collision"]
