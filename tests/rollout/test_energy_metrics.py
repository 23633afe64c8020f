"""Energy per episode [Wh] from a vehicle's thruster power curve (the BlueROV2 Heavy's T200 at 16 V)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax import metrics, rollout, vehicles
from auvjax.config import EnvConfig
from auvjax.policies.base import Policy
from auvjax.task import env

BLUE = env.make_env_params(EnvConfig(vehicle="bluerov2_heavy", max_steps=20, substeps=5))
REX = env.make_env_params(EnvConfig(max_steps=20))
CURVE = BLUE.vehicle.power_curve
ROTOR = vehicles.load("bluerov2_heavy")["rotor_constant"]
HOVER = Policy(init_carry=lambda p, obs: jnp.zeros(()), act=lambda p, carry, obs, key: (jnp.zeros(8), carry))


def _table():
    """The file's (force_N, power_W) rows, read here without the module's loader."""
    data = vehicles.load("bluerov2_heavy")["power_curve_16V"]
    rows = np.asarray(data["value"], np.float64)
    return rows[:, data["columns"].index("force_N")], rows[:, data["columns"].index("power_W")]


def _record(command, valid, tick_commands=None):
    """A one-episode record (1, T) of (T, n) commands [rad/s] that reaches its waypoint on its last valid step."""
    command, valid = jnp.asarray(command, jnp.float32)[None], jnp.asarray(valid, bool)[None]
    t = valid.shape[1]
    z = jnp.zeros((1, t), bool)
    success = z.at[0, int(np.sum(valid)) - 1].set(True)
    return rollout.RolloutRecord(
        position=jnp.zeros((1, t, 3)), euler=jnp.zeros((1, t, 3)), command=command, reward=jnp.zeros((1, t)),
        terminated=success, truncated=z, is_success=success, is_collision=z, is_diverged=z,
        distance=jnp.zeros((1, t)), valid=valid, leg=jnp.zeros((1, t), jnp.int32),
        waypoint=jnp.array([[5.0, 0.0, -10.0]]), start_position=jnp.array([[0.0, 0.0, -10.0]]),
        waypoints=jnp.array([[[5.0, 0.0, -10.0]]]), num_legs=jnp.ones((1,), jnp.int32),
        tick_commands=None if tick_commands is None else jnp.asarray(tick_commands, jnp.float32)[None])


def test_energy__the_power_curve_is_the_files_table_with_the_dead_band_as_one_point():
    force, power = _table()
    assert force.shape == (45,) and np.sum(force == 0.0) == 5  # 1472..1528 us: five rows of zero thrust
    assert np.all(np.diff(np.asarray(CURVE.force)) > 0) and len(CURVE.force) == len(CURVE.power) == 41
    np.testing.assert_array_equal(np.unique(force), CURVE.force)
    assert REX.vehicle.power_curve is None  # the RexROV 2 publishes none


def test_energy__power_equals_the_table_at_its_points_and_is_linear_between():
    force, power = _table()
    np.testing.assert_allclose(np.asarray(metrics.power_at_thrust(jnp.asarray(force, jnp.float32), CURVE)), power,
                               rtol=1e-6, atol=1e-6)
    unique, first = np.unique(force, return_index=True)
    for fraction in (0.25, 0.5, 0.8):  # inside every segment: the straight line between its two points
        between = unique[:-1] + fraction * np.diff(unique)
        expected = power[first][:-1] + fraction * np.diff(power[first])
        np.testing.assert_allclose(np.asarray(metrics.power_at_thrust(jnp.asarray(between, jnp.float32), CURVE)),
                                   expected, rtol=1e-5, atol=1e-4)
    # Held at the ends: 388.77 W beyond the full reverse thrust (-39.9 N), 381.28 W beyond full forward (51.4 N).
    ends = np.asarray(metrics.power_at_thrust(jnp.array([-100.0, -39.9079, 51.4362, 100.0]), CURVE))
    np.testing.assert_allclose(ends, [388.773333333333, 388.773333333333, 381.28, 381.28], rtol=1e-6)
    assert float(metrics.power_at_thrust(jnp.float32(0.0), CURVE)) == 0.0


def test_energy__a_two_step_episode_gives_the_hand_computed_watt_hours():
    # Step 1: thruster 0 forward at 9.07435 N, midway between the 1620 us (8.0068 N, 19.2 W) and
    # 1640 us (10.1419 N, 28.8 W) rows: 24.0 W. Step 2: thruster 5 in reverse at -19.0384 N, the
    # 1260 us row: 110.24 W. Step 3 is after the episode's end (full commands, not counted).
    assert BLUE.control_dt == 0.1
    command = np.zeros((3, 8))
    command[0, 0] = np.sqrt(9.07435 / ROTOR["value"])  # [rad/s]: thrust k |x| x
    command[1, 5] = -np.sqrt(19.0384 / ROTOR["reverse_value"])
    command[2, :] = 370.0
    record = _record(command, [1, 1, 0])
    expected = (24.0 + 110.24) * 0.1 / 3600.0  # [Wh] = 3.7289e-3
    np.testing.assert_allclose(np.asarray(metrics.thruster_power(record, BLUE, CURVE))[0, :2], [24.0, 110.24],
                               rtol=1e-5)
    np.testing.assert_allclose(np.asarray(metrics.episode_energy(record, BLUE, CURVE)), [expected], rtol=1e-5)
    table = metrics.summary(record, BLUE)
    assert table["mean energy (Wh)"] == pytest.approx(expected, rel=1e-5)
    assert table["mean energy (Wh) (S)"] == pytest.approx(expected, rel=1e-5)
    names = list(table)
    assert names.index("mean energy (Wh)") == names.index("mean sum ||u|| (1e5 rad/s)") + 1  # beside sum ||u||
    assert metrics.leg_table(record, BLUE)[0]["mean energy (Wh)"] == pytest.approx(expected, rel=1e-5)
    # A controller acting twice a step (each command held half the step): the mean of its ticks' power.
    ticks = np.stack([command, np.zeros_like(command)], axis=1)  # (T, 2, 8): the second tick idles
    np.testing.assert_allclose(np.asarray(metrics.episode_energy(_record(command, [1, 1, 0], ticks), BLUE, CURVE)),
                               [expected / 2], rtol=1e-5)


def test_energy__zero_commands_draw_nothing_and_a_vehicle_without_a_curve_has_no_energy_rows():
    keys = rollout.episode_keys(0, 2)
    record = jax.jit(lambda k: rollout.rollout_batch(BLUE, HOVER, None, k, 20))(keys)
    assert np.asarray(record.valid).sum() > 0
    np.testing.assert_array_equal(np.asarray(metrics.episode_energy(record, BLUE, CURVE)), [0.0, 0.0])
    assert metrics.summary(record, BLUE)["mean energy (Wh)"] == 0.0
    rex = _record(np.full((2, 6), 100.0), [1, 1])
    assert not any("energy" in name for name in metrics.summary(rex, REX))
    assert not any("energy" in name for name in metrics.leg_table(rex, REX)[0])
    assert metrics.summary(rex, REX) == metrics.summary(rex)  # the table as it was without the vehicle
