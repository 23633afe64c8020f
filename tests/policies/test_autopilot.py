"""The fin vehicle's autopilot: it follows the line to the waypoint and its depth, turns the right way, and runs
through the one rollout and its metrics (with the propeller's energy in Wh)."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import EvalConfig, from_dict, with_vehicle_defaults
from auvjax.dynamics import vehicle
from auvjax.evaluation import paired
from auvjax.policies.autopilot import AUTOPILOT_POLICY, line_of_sight, make_autopilot_params
from auvjax.policies.pid import make_pid_params
from auvjax.task.observations import Observation, Sensors
from auvjax.vehicles import load_vehicle

NAME = "remus100"


def _fly(waypoint, seconds, yaw=0.0, lookahead=None):
    """The true path (eta (k, 6), commands (k, 3)) of the autopilot flying from (0, 0, -20) with no noise or current."""
    fin_vehicle = load_vehicle(NAME)
    params = make_autopilot_params(fin_vehicle, 0.1)
    if lookahead is not None:
        params = params.replace(gains={**params.gains, "lookahead": jnp.float32(lookahead)})
    target = jnp.asarray(waypoint, jnp.float32)

    def observe(state):
        eta, nu, _ = state.arrays()
        sensors = Sensors(position=eta[:3], euler=eta[3:], linear_velocity=nu[:3], angular_velocity=nu[3:])
        return Observation(vector=jnp.zeros(1), sensors=sensors, waypoint=target, prev_command=jnp.zeros(3))

    def body(carry, _):
        state, memory = carry
        command, memory = AUTOPILOT_POLICY.act(params, memory, observe(state), None)
        state = vehicle.step_vehicle(fin_vehicle.physics, state, command, jnp.zeros(3), 0.1, 1, "rk4")
        return (state, memory), (jnp.stack(state.eta), command)

    state = vehicle.VehicleState.from_arrays(jnp.asarray([0, 0, -20, 0, 0, yaw], jnp.float32), jnp.zeros(6),
                                             jnp.zeros(3))
    memory = AUTOPILOT_POLICY.init_carry(params, observe(state))
    _, (eta, commands) = jax.jit(lambda c: jax.lax.scan(body, c, None, length=int(seconds / 0.1)))((state, memory))
    return np.asarray(eta, np.float64), np.asarray(commands, np.float64)


def test_autopilot__settles_on_the_line_and_its_depth_when_the_lookahead_is_long():
    """A far waypoint 30 deg to port, 15 m deeper, a 100 m lookahead: after 300 s within 2 m of the line and closing.

    The guidance loop's bandwidth U / lookahead (0.025 rad/s) is then well below the heading reference
    model's 0.1 rad/s. With the file's 25 m (0.1 rad/s, as fast as the reference model) the vehicle
    swings about the line by some 20 m: bounded, and the task's success radius is 20 m (docs/vehicles.md §9).
    """
    waypoint = np.array([1000 * np.cos(np.radians(30)), 1000 * np.sin(np.radians(30)), -35.0])
    direction = waypoint[:2] / np.linalg.norm(waypoint[:2])
    cross_track = lambda eta: eta[:, 0] * direction[1] - eta[:, 1] * direction[0]
    eta, commands = _fly(waypoint, 300.0, lookahead=100.0)
    assert np.abs(cross_track(eta[-100:])).max() < 2.0 and np.all(np.diff(np.abs(cross_track(eta[-100:]))) < 0)
    travelled = eta[-1, :2] @ direction
    line_depth = -20.0 + (-15.0) * (travelled + 100.0) / np.linalg.norm(waypoint[:2])  # at the aim point
    assert eta[-1, 2] == pytest.approx(line_depth, abs=1.0)
    assert np.all(np.abs(commands[:, :2]) <= 1.0) and np.all(commands[:, 2] == 1.0)
    swinging, _ = _fly(waypoint, 300.0)
    assert np.abs(cross_track(swinging[-1000:])).max() < 30.0


@pytest.mark.parametrize("side, expected_turn", [(-1.0, -1.0), (1.0, 1.0)])
def test_autopilot__turns_toward_the_waypoints_side(side, expected_turn):
    """A waypoint to starboard (ENU y < 0, heading east): a positive rudder, a clockwise turn; to port the opposite."""
    eta, commands = _fly([100.0, side * 100.0, -20.0], 20.0)
    assert np.sign(eta[-1, 5]) == expected_turn
    assert np.sign(commands[50:, 0].mean()) == -expected_turn  # a positive rudder turns to starboard


def test_autopilot__line_of_sight_aims_lookahead_along_the_line_and_stops_at_its_end():
    start, waypoint = jnp.asarray([0.0, 0.0, -20.0]), jnp.asarray([100.0, 0.0, -40.0])
    heading, depth = line_of_sight(start, waypoint, jnp.asarray([50.0, 10.0, -30.0]), jnp.asarray(10.0))
    assert float(heading) == pytest.approx(-np.pi / 4, abs=1e-6) and float(depth) == pytest.approx(-32.0)
    heading, depth = line_of_sight(start, waypoint, jnp.asarray([95.0, 5.0, -39.0]), jnp.asarray(10.0))
    assert float(heading) == pytest.approx(-np.pi / 4, abs=1e-6) and float(depth) == pytest.approx(-40.0)


def test_autopilot__a_fin_vehicle_has_no_pid_and_a_thruster_vehicle_no_autopilot():
    with pytest.raises(ValueError, match="no PID gains"):
        make_pid_params(from_dict(EvalConfig, {}).pid, load_vehicle(NAME), 0.1)
    with pytest.raises(ValueError, match="no autopilot"):
        make_autopilot_params(load_vehicle("rexrov2"), 0.1)


def test_autopilot__flies_the_task_through_the_one_rollout_with_its_energy_in_wh(tmp_path):
    """evaluate's paired run with the vehicle's defaults (2 episodes of 300 steps): the shaft power's Wh.

    At 1525 rpm the shaft power Q n lies between that at the vehicle's top speed (K_Q = 0.0312
    at J = 0.66: about 174 W) and at rest (K_Q = 0.07: about 398 W); the mean over an episode must too.
    """
    data = with_vehicle_defaults(EvalConfig, {"env": {"vehicle": NAME, "max_steps": 300, "current_model": "none"},
                                              "policy": "autopilot",
                                              "episodes": 2, "chunk": 2, "out_dir": str(tmp_path)})
    config = from_dict(EvalConfig, data)
    assert config.env.success_radius == 20.0 and config.env.max_command_rad_s == 1.0  # the vehicle's defaults
    paired.run_evaluation(config, progress=False)
    row = json.loads((tmp_path / "metrics.json").read_text())["autopilot"]
    mean_watts = row["mean energy (Wh)"] * 3600.0 / (row["mean steps"] * 0.1)
    assert 170.0 < mean_watts < 400.0
