"""Waypoint missions: the decomposition's geometry, leg switching and counting, per-leg metrics, evaluate.py."""

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import metrics, rollout
from auvjax.config import ConfigError, EnvConfig, EvalConfig, PidConfig
from auvjax.evaluation.controllers import mission_spec
from auvjax.evaluation.paired import run_evaluation
from auvjax.policies import pid
from auvjax.policies.base import Policy
from auvjax.task import env, missions

MAX_STEPS = 30
PARAMS = env.make_env_params(EnvConfig(max_steps=MAX_STEPS))
PID_PARAMS = pid.make_pid_params(PidConfig(), PARAMS.vehicle, 0.1)
HOVER = Policy(init_carry=lambda p, obs: jnp.zeros(()), act=lambda p, carry, obs, key: (jnp.zeros(6), carry))
START = np.array([0.0, 0.0, -20.0])
ROLLOUT = jax.jit(rollout.rollout_batch, static_argnums=(1, 4, 5))


def _fixed(*waypoints):
    return missions.MissionSpec("fixed", max_legs=len(waypoints), waypoints=tuple(map(tuple, waypoints)))


@pytest.mark.parametrize(("goal", "leg_length", "spacings"), [
    ((30.0, 40.0, -20.0), 25.0, [25.0, 25.0]),  # 50 m at 25 m: "2 x 25 m instead of 50 m"
    ((30.0, 40.0, -20.0), 20.0, [20.0, 20.0, 10.0]),
    ((0.0, 12.0, -36.0), 20.0, [20.0]),  # 20 m exactly: one leg
    ((3.0, 0.0, -24.0), 30.0, [5.0]),  # shorter than a leg: the goal alone
])
def test_decompose__waypoints_lie_on_the_line_at_the_stated_spacing_and_end_at_the_goal(goal, leg_length, spacings):
    goal = np.asarray(goal)
    plan = missions.decompose(jnp.asarray(START, jnp.float32), jnp.asarray(goal, jnp.float32), leg_length, 5)
    legs = int(plan.num_legs)
    assert legs == len(spacings)
    points = np.asarray(plan.waypoints, np.float64)
    path = np.concatenate([START[None], points[:legs]])
    np.testing.assert_allclose(np.linalg.norm(np.diff(path, axis=0), axis=1), spacings, atol=1e-4)
    direction = (goal - START) / np.linalg.norm(goal - START)
    offsets = points - START
    np.testing.assert_allclose(np.cross(offsets, direction), 0.0, atol=1e-4)  # on the straight line
    assert np.all(offsets @ direction > 0)  # towards the goal, not behind the start
    np.testing.assert_allclose(points[legs - 1:], np.broadcast_to(goal, points[legs - 1:].shape), atol=1e-5)


def test_rollout__a_two_leg_mission_switches_waypoint_on_arrival_and_counts_its_legs():
    # Leg 1 is the start itself (reached on the first step), leg 2 is 8 m ahead: the PID flies it.
    spec = _fixed(START, START + [8.0, 0.0, 0.0])
    params = env.make_env_params(EnvConfig(max_steps=100))
    record = jax.device_get(ROLLOUT(params, pid.PID_POLICY, PID_PARAMS, rollout.episode_keys(4, 2), 200, spec))
    for i in range(2):
        steps = int(record.valid[i].sum())
        leg, success = record.leg[i, :steps], record.is_success[i, :steps]
        assert leg[0] == 0 and success[0] and not record.terminated[i, 0]  # reached, and the mission goes on
        assert np.all(leg[1:] == 1)
        assert success[-1] and record.terminated[i, steps - 1] and not success[1:-1].any()
        # After the switch the distance is to the second waypoint: about 8 m at the first step.
        assert 6.0 < record.distance[i, 0] < 9.0
    np.testing.assert_array_equal(metrics.legs_reached(record), [2, 2])
    assert bool(np.all(metrics.episode_outcomes(record)["success"]))
    table = metrics.leg_table(record)
    assert [row["reached (%)"] for row in table] == [100.0, 100.0]
    assert table[0]["mean steps"] == 1.0
    np.testing.assert_allclose(table[1]["mean steps"], np.mean(record.valid.sum(axis=1)) - 1.0)


def test_rollout__the_time_limit_counts_per_leg_and_a_leg_timeout_ends_the_mission():
    spec = _fixed(START, START + [10.0, 0.0, 0.0], START + [20.0, 0.0, 0.0])
    record = jax.device_get(ROLLOUT(PARAMS, HOVER, None, rollout.episode_keys(1, 1), 3 * MAX_STEPS, spec))
    steps = int(record.valid[0].sum())
    assert steps == 1 + MAX_STEPS  # one step for leg 1, then leg 2's whole time limit
    assert record.truncated[0, steps - 1] and not record.truncated[0, :steps - 1].any()
    outcomes = metrics.episode_outcomes(record)
    assert bool(outcomes["timeout"][0]) and not bool(outcomes["success"][0])
    table = metrics.leg_table(record)
    assert [row["reached (%)"] for row in table] == [100.0, 0.0, 0.0]
    assert [row["timeout (%)"] for row in table] == [0.0, 100.0, 0.0]
    assert np.isnan(table[2]["mean steps"])


def test_rollout__a_mission_time_limit_times_out_the_whole_mission_at_that_step():
    # Hovering at the start: leg 1 (the start) is reached on step 1, then leg 2 runs out of the
    # mission's 12 steps, long before its own 30-step limit.
    spec = dataclasses.replace(_fixed(START, START + [10.0, 0.0, 0.0], START + [20.0, 0.0, 0.0]), max_steps=12)
    record = jax.device_get(ROLLOUT(PARAMS, HOVER, None, rollout.episode_keys(1, 1), 12, spec))
    steps = int(record.valid[0].sum())
    assert steps == 12 and record.truncated[0, 11] and not record.truncated[0, :11].any()
    assert bool(metrics.episode_outcomes(record)["timeout"][0])
    assert [row["timeout (%)"] for row in metrics.leg_table(record)] == [0.0, 100.0, 0.0]
    with pytest.raises(ValueError, match="max_steps must be >= 0"):
        missions.MissionSpec("random", max_legs=2, max_steps=-1)
    with pytest.raises(ConfigError, match="mission_max_steps"):
        EvalConfig(mission_max_steps=100)  # a time limit without a mission


@pytest.mark.slow
def test_rollout__a_one_leg_decomposition_is_the_direct_task_bit_for_bit():
    keys = rollout.episode_keys(7, 3)
    direct = ROLLOUT(PARAMS, pid.PID_POLICY, PID_PARAMS, keys, MAX_STEPS, None)
    one_leg = ROLLOUT(PARAMS, pid.PID_POLICY, PID_PARAMS, keys, MAX_STEPS,
                      missions.MissionSpec("decompose", max_legs=1, leg_length=1e6))
    chex.assert_trees_all_equal(direct, one_leg)
    # A mission limit of the env's own max_steps changes nothing for one leg.
    timed = ROLLOUT(PARAMS, pid.PID_POLICY, PID_PARAMS, keys, MAX_STEPS,
                    missions.MissionSpec("decompose", max_legs=1, leg_length=1e6, max_steps=MAX_STEPS))
    chex.assert_trees_all_equal(direct, timed)


@pytest.mark.slow
def test_random_missions__inside_the_box_paired_across_policies_and_new_per_episode():
    spec = missions.MissionSpec("random", max_legs=3)
    keys = rollout.episode_keys(2, 4)
    a = jax.device_get(ROLLOUT(PARAMS, HOVER, None, keys, 5, spec))
    b = jax.device_get(ROLLOUT(PARAMS, pid.PID_POLICY, PID_PARAMS, keys, 5, spec))
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert a.waypoints.shape == (4, 3, 3) and np.all(a.num_legs == 3)
    assert np.all(a.waypoints >= np.asarray(PARAMS.waypoint_low)) and np.all(a.waypoints <= PARAMS.waypoint_high)
    assert len({tuple(w.ravel()) for w in a.waypoints}) == 4
    # The random mission's waypoints are drawn apart from the reset's: the direct task's waypoint differs.
    direct = jax.device_get(ROLLOUT(PARAMS, HOVER, None, keys, 5, None))
    assert not np.any(np.all(np.isclose(direct.waypoint[:, None], a.waypoints), axis=-1))


def test_cross_track_error__measured_from_each_leg_s_own_line():
    spec = _fixed(START + [10.0, 0.0, 0.0], START + [10.0, 10.0, 0.0])
    record = jax.device_get(ROLLOUT(PARAMS, HOVER, None, rollout.episode_keys(0, 1), 4, spec))
    record = record.replace(position=np.array([[[5.0, 2.0, -20.0], [12.0, 5.0, -20.0], [0, 0, 0], [0, 0, 0]]]),
                            leg=np.array([[0, 1, 1, 1]]))
    np.testing.assert_allclose(np.asarray(metrics.cross_track_error(record))[0, :2], [2.0, 2.0], atol=1e-5)


def test_mission_spec__bad_waypoints_are_config_errors_naming_the_problem(tmp_path):
    with pytest.raises(ConfigError, match="need --mission fixed"):
        EvalConfig(mission_waypoints=(1.0, 2.0, -10.0))
    with pytest.raises(ConfigError, match="x y z triples"):
        EvalConfig(mission="fixed", mission_waypoints=(1.0, 2.0))
    with pytest.raises(ConfigError, match="exactly one of"):
        EvalConfig(mission="fixed")
    outside = EvalConfig(mission="fixed", mission_waypoints=(1.0, 2.0, -10.0, 5.0, 0.0, -0.5))
    with pytest.raises(ConfigError, match=r"waypoint 1 \(5, 0, -0.5\) m is outside"):
        mission_spec(outside, PARAMS)
    bad_file = tmp_path / "mission.yaml"
    bad_file.write_text("points: [[1, 2, -10]]\n")
    with pytest.raises(ConfigError, match="one key `waypoints"):
        mission_spec(EvalConfig(mission="fixed", mission_file=str(bad_file)), PARAMS)
    good = tmp_path / "good.yaml"
    good.write_text("waypoints:\n  - [1, 2, -10]\n  - [5, 0, -30]\n")
    from_file = mission_spec(EvalConfig(mission="fixed", mission_file=str(good)), PARAMS)
    from_flags = mission_spec(EvalConfig(mission="fixed", mission_waypoints=(1, 2, -10, 5, 0, -30)), PARAMS)
    assert from_file == from_flags and from_file.max_legs == 2


def test_mission_spec__decompose_pads_to_the_farthest_waypoint_of_the_box():
    spec = mission_spec(EvalConfig(mission="decompose", leg_length=25.0), PARAMS)
    # simple task: the farthest box corner from (0, 0, -20) is (20, 20, -60), sqrt(2400) = 49.0 m
    assert spec.max_legs == 2 and spec.max_steps == 0
    timed = mission_spec(EvalConfig(mission="decompose", leg_length=25.0, mission_max_steps=1000), PARAMS)
    assert timed.max_steps == 1000 and timed.max_legs == 2
    # The rollout's length: every leg's own limit, cut to the mission's limit where it has one.
    assert missions.rollout_steps(spec, 1000) == 2000 and missions.rollout_steps(timed, 1000) == 1000
    assert missions.rollout_steps(dataclasses.replace(timed, max_steps=5000), 1000) == 2000
    assert missions.rollout_steps(None, 1000) == 1000


@pytest.mark.slow
def test_run_evaluation__missions_write_the_leg_table_and_every_waypoint_in_the_figures(tmp_path):
    config = EvalConfig(mission="decompose", leg_length=10.0, episodes=3, chunk=3, out_dir=str(tmp_path / "ev"),
                        env=EnvConfig(max_steps=MAX_STEPS, waypoint_box="text"))  # waypoints up to 5 legs away
    result = run_evaluation(config, progress=False)
    legs = result["legs"]["PID"]
    assert len(legs) == 5 and legs[0]["missions"] == 3.0
    assert (tmp_path / "ev" / "legs.csv").read_text().count("\n") == 1 + 5
    np.testing.assert_allclose(result["metrics"]["PID"]["mean legs"], sum(row["missions"] for row in legs) / 3)
    assert (tmp_path / "ev" / "episode_0_trajectory_3d.png").stat().st_size > 10_000
