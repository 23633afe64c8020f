"""`env.vehicle`: the command lines' vehicle defaults, the task scaled to the vehicle, n thrusters everywhere."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import metrics, rollout, vehicles
from auvjax.cli import parse_config
from auvjax.config import ConfigError, EnvConfig, EvalConfig, TrainConfig, vehicle_pid_config
from auvjax.evaluation.episodes import HOST_FIELDS, evaluate_policy
from auvjax.policies.pid import make_pid_params, pid_policy
from auvjax.task import env as env_lib
from auvjax.task import random_numbers
from auvjax.vehicles import load_vehicle

BLUE = EnvConfig(vehicle="bluerov2_heavy", success_radius=0.5, current_speed_max=0.3, max_command_rad_s=370.0,
                 potential_scale=100.0, substeps=5)


def test_vehicle_choice__the_flag_brings_the_vehicles_defaults_and_flags_still_win():
    config = parse_config(TrainConfig, ["--vehicle", "bluerov2_heavy"])
    assert (config.env.vehicle, config.env.success_radius, config.env.current_speed_max) == ("bluerov2_heavy", 0.5, 0.3)
    assert (config.sac.target_entropy, config.demonstration_max_thrust) == (-8.0, 39.9)
    mine = parse_config(TrainConfig, ["--vehicle", "bluerov2_heavy", "--success-radius", "1.0"])
    assert mine.env.success_radius == 1.0 and mine.env.current_speed_max == 0.3
    assert parse_config(TrainConfig, []) == TrainConfig()  # the RexROV 2's defaults are the dataclasses'


def test_vehicle_choice__an_evaluation_of_a_runs_env_takes_that_vehicles_pid():
    config = parse_config(EvalConfig, [], base={"env": {"vehicle": "bluerov2_heavy"}})
    assert config.pid == vehicle_pid_config(load_vehicle("bluerov2_heavy"))
    assert (config.pid.max_thrust, config.pid.max_forward_speed) == (39.9, 0.5)
    assert parse_config(EvalConfig, []).pid == vehicle_pid_config(load_vehicle("rexrov2"))


def test_vehicle_choice__an_unknown_vehicle_is_named():
    with pytest.raises(ConfigError, match="unknown vehicle 'bluerov3'.*" + ", ".join(vehicles.names())):
        EnvConfig(vehicle="bluerov3")
    with pytest.raises(SystemExit):
        parse_config(TrainConfig, ["--vehicle", "bluerov3"])


def test_vehicle_choice__the_bluerov2_task_is_its_box_and_its_eight_thrusters():
    params = env_lib.make_env_params(BLUE)
    assert params.num_thrusters == 8 and params.obs_dim == 20 + 8
    keys = jax.random.split(jax.random.key(0), 256)
    obs, state = jax.vmap(env_lib.reset, in_axes=(0, None))(keys, params)
    waypoints = np.asarray(state.waypoint)  # the code box at half the RexROV 2's scale (docs/vehicles.md §3)
    np.testing.assert_array_equal(waypoints * 2.0, np.round(waypoints * 2.0))  # a 0.5 m grid
    assert np.all(np.abs(waypoints[:, :2]) <= 10.0) and np.all(np.abs(waypoints[:, 1]) >= 2.5)
    assert np.all((waypoints[:, 2] >= -15.0) & (waypoints[:, 2] <= -5.0))
    assert np.ptp(waypoints[:, 0]) > 15.0 and np.ptp(waypoints[:, 2]) > 8.0  # it fills the box
    text = env_lib.make_env_params(dataclasses.replace(BLUE, waypoint_box="text"))
    _, uniform = jax.vmap(env_lib.reset, in_axes=(0, None))(keys, text)
    assert np.all((np.asarray(uniform.waypoint)[:, 2] >= -20.0) & (np.asarray(uniform.waypoint)[:, 2] <= -1.0))
    np.testing.assert_array_equal(np.asarray(state.vehicle.eta[2]), -10.0)
    assert obs.vector.shape == (256, 28) and state.prev_command.shape == (256, 8)
    step = env_lib.step(jax.random.key(1), jax.tree.map(lambda x: x[0], state), jnp.full(8, 100.0), params)
    assert step.info.command.shape == (8,) and step.info.applied_command.shape == (8,)
    with pytest.raises(ValueError, match=r"shape \(8,\).*bluerov2_heavy"):
        env_lib.step(jax.random.key(1), jax.tree.map(lambda x: x[0], state), jnp.zeros(6), params)
    layout = random_numbers.layout(8)
    assert (layout.step, layout.reset) == (12 + 8 + 12 + 8 + 3, 12 + 8 + 3 + 3 + 1 + 12)


def test_vehicle_choice__the_rexrov2_layout_is_unchanged():
    layout = random_numbers.layout(6)
    assert (layout.step, layout.reset, layout.autoreset) == (39, 37, 55)  # the counts since the study's task


def test_vehicle_choice__the_bluerov2s_own_pid_reaches_its_waypoints():
    params = env_lib.make_env_params(BLUE)
    config = vehicle_pid_config(params.vehicle)
    pid_params = make_pid_params(config, params.vehicle, params.control_dt)
    record = evaluate_policy(params, pid_policy(config), pid_params, rollout.episode_keys(3, 8), 8, fields=HOST_FIELDS)
    summary = metrics.summary(record)
    assert summary["success rate (%)"] == 100.0
    assert summary["mean d_delta (m)"] < 0.5  # it follows its line (the success radius is 0.5 m)
    # The RexROV 2's gains on the 13.5 kg vehicle: wrenches of thousands of newtons, clipped, and no arrival.
    with_rexrov_gains = params.vehicle.replace(pid_gains=load_vehicle("rexrov2").pid_gains)
    rexrov_gains = make_pid_params(config, with_rexrov_gains, params.control_dt)
    record = evaluate_policy(params, pid_policy(config), rexrov_gains, rollout.episode_keys(3, 8), 8,
                             fields=HOST_FIELDS)
    assert metrics.summary(record)["success rate (%)"] < 100.0


def test_vehicle_choice__the_gym_spaces_follow_the_vehicle():
    gym_module = pytest.importorskip("auvjax.gym")
    blue, rexrov = load_vehicle("bluerov2_heavy"), load_vehicle("rexrov2")
    assert gym_module.action_space(blue).shape == (8,)
    assert gym_module.observation_space(BLUE, blue).shape == (28,)
    assert gym_module.action_space(rexrov).shape == (6,)
    config = gym_module.make_env_config(None, {"vehicle": "bluerov2_heavy", "max_steps": 50})
    assert (config.success_radius, config.current_speed_max, config.max_steps) == (0.5, 0.3, 50)
    assert blue.physics.tam.shape == (6, 8) and blue.actuators.count == 8


def test_vehicle_choice__a_sweep_trial_or_study_preset_naming_a_vehicle_gets_its_defaults():
    from auvjax.config import with_vehicle_defaults
    from auvjax.experiments import sweep

    for config in (sweep.trial_config({"env": {"vehicle": "bluerov2_heavy"}}, {}),
                   sweep.trial_config({}, {"env.vehicle": "bluerov2_heavy", "env.success_radius": 0.8})):
        assert config.env.vehicle == "bluerov2_heavy" and config.env.current_speed_max == 0.3
        assert config.sac.target_entropy == -8.0
    mine = sweep.trial_config({}, {"env.vehicle": "bluerov2_heavy", "env.success_radius": 0.8})
    assert mine.env.success_radius == 0.8
    assert with_vehicle_defaults(TrainConfig, {"num_envs": 8}) == {"num_envs": 8}  # no vehicle named: as given
    data = with_vehicle_defaults(EvalConfig, {"env": {"vehicle": "bluerov2_heavy"}})
    assert data["pid"]["max_thrust"] == 39.9 and "sac" not in data
