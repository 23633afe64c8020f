"""The top-level API: a vehicle's env with its defaults, its baseline, batched episodes, a training config."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax
from auvjax.config import ConfigError


def test_make_env__takes_the_vehicles_defaults_then_the_fields():
    rov = auvjax.make_env("bluerov2_heavy", task="hard")
    assert rov.num_thrusters == 8  # the BlueROV2 Heavy's eight thrusters, from its file
    assert float(rov.success_radius) == pytest.approx(0.5)  # its file's env default (the RexROV 2 keeps 1 m)
    assert float(auvjax.make_env("rexrov2").success_radius) != pytest.approx(0.5)
    assert float(auvjax.make_env("bluerov2_heavy", success_radius=0.25).success_radius) == pytest.approx(0.25)


def test_make_env__an_unknown_field_or_vehicle_is_named():
    with pytest.raises(ConfigError, match="not_a_field"):
        auvjax.make_env("rexrov2", not_a_field=1)
    with pytest.raises(ConfigError, match="no_such_vehicle"):
        auvjax.make_env("no_such_vehicle")


def test_reset_and_step__pure_functions_of_their_keys():
    params = auvjax.make_env("rexrov2")
    _, state = auvjax.reset(jax.random.key(0), params)
    action = jnp.zeros(params.num_thrusters)
    one, again = (auvjax.step(jax.random.key(1), state, action, params) for _ in range(2))
    other = auvjax.step(jax.random.key(2), state, action, params)
    np.testing.assert_array_equal(np.asarray(one.obs.vector), np.asarray(again.obs.vector))
    assert not np.array_equal(np.asarray(one.obs.vector), np.asarray(other.obs.vector))  # sensor noise per key
    assert one.obs.vector.shape == (params.obs_dim,) and np.isfinite(float(one.reward))


def test_run_episodes__the_baseline_reaches_its_waypoints_and_episodes_do_not_depend_on_the_count():
    params = auvjax.make_env("rexrov2", task="simple")
    policy, gains = auvjax.baseline(params)
    record = auvjax.run_episodes(params, policy, gains, seed=3, episodes=8)
    assert auvjax.summary(record)["success rate (%)"] >= 85.0  # the study's PID: 100 % over 500 (docs/study-pid.md)
    fewer = auvjax.run_episodes(params, policy, gains, seed=3, episodes=4)
    np.testing.assert_array_equal(np.asarray(record.waypoint)[:4], np.asarray(fewer.waypoint))


def test_train_config__the_vehicle_under_the_preset_and_the_fields_over_it():
    config = auvjax.train_config("configs/train_smoke.yaml", vehicle="bluerov2_heavy", seed=7,
                                 sac={"batch_size": 64})
    assert config.env.vehicle == "bluerov2_heavy" and config.seed == 7 and config.sac.batch_size == 64
    assert config.env.success_radius == pytest.approx(0.5)  # the vehicle's default, under the preset
    plain = auvjax.train_config("configs/train_smoke.yaml")
    assert plain.env.vehicle == "rexrov2" and (plain.seed, plain.sac.batch_size) != (7, 64)
    with pytest.raises(ConfigError, match="not_a_field"):
        auvjax.train_config("configs/train_smoke.yaml", not_a_field=1)
    with pytest.raises(TypeError, match="fields go with a preset"):
        auvjax.train(dataclasses.replace(plain), seed=1)


def test_the_package__names_resolve_lazily_and_do_not_shadow_its_modules():
    import auvjax.rollout

    assert callable(auvjax.rollout.rollout)  # the module, not an API function of the same name
    assert set(auvjax.__all__) <= set(dir(auvjax))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        auvjax.nope  # noqa: B018


def test_baseline__a_fin_vehicle_gets_its_autopilot_a_rov_its_pid():
    from auvjax.policies.autopilot import AUTOPILOT_POLICY
    from auvjax.policies.pid import PID_POLICY

    assert auvjax.baseline(auvjax.make_env("remus100"))[0] is AUTOPILOT_POLICY  # no PID gains in its file
    assert auvjax.baseline(auvjax.make_env("bluerov2_heavy"))[0] is PID_POLICY
