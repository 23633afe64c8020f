"""The waypoint task: reset, termination, rewards, noise, currents, auto-reset, bad input."""

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from auvjax.config import ConfigError, EnvConfig
from auvjax.dynamics.vehicle import VehicleState
from auvjax.task import autoreset, env, observations, random_numbers
from auvjax.task.observations import OBSERVATION_NAMES

SIMPLE = env.make_env_params(EnvConfig(reward="v2", observation="full"))  # the study's reward and observation
CALM = env.make_env_params(EnvConfig(reward="v2", sensor_noise_low=0.0, sensor_noise_high=0.0, action_noise_low=0.0,
                                     action_noise_high=0.0, current_model="none"))
PAIRED = env.make_env_params(EnvConfig(max_steps=40))
TEXT_BOX = env.make_env_params(EnvConfig(max_steps=40, waypoint_box="text"))  # uniform in the whole depth range
STEP = jax.jit(env.step)
LAYOUT = random_numbers.layout(SIMPLE.num_thrusters)  # the RexROV 2's six thrusters


def _place(state, eta, nu=None):
    nu = jnp.zeros(6) if nu is None else jnp.asarray(nu)
    return state.replace(vehicle=VehicleState.from_arrays(jnp.asarray(eta, jnp.float32), nu, jnp.zeros(6)))


def test_env__edge_waypoint_fraction_puts_that_share_of_waypoints_next_to_the_planes_and_zero_is_the_task():
    keys = jax.random.split(jax.random.key(1), 4000)
    uniforms = jax.vmap(random_numbers.uniform, (0, None))(keys, LAYOUT.reset)
    uniforms = jax.vmap(random_numbers.odometry_draws, (0, 0, None))(keys, uniforms, True)  # the PID's odometry draws
    reset = jax.jit(jax.vmap(env.reset_from_uniforms, (0, None)))
    _, nominal = reset(uniforms, TEXT_BOX)
    low, high = np.asarray(TEXT_BOX.waypoint_low), np.asarray(TEXT_BOX.waypoint_high)
    # one episode by hand: low + (high - low) u
    unit = np.asarray(random_numbers.split_reset_draws(uniforms[0, :LAYOUT.reset], SIMPLE.num_thrusters).waypoint)
    np.testing.assert_array_equal(np.asarray(nominal.waypoint[0]), (low + (high - low) * unit).astype(np.float32))
    edged = TEXT_BOX.replace(edge_waypoint_fraction=jnp.float32(0.5))
    _, weighted = reset(uniforms, edged)
    a, b = np.asarray(nominal.waypoint), np.asarray(weighted.waypoint)
    np.testing.assert_array_equal(a[:, :2], b[:, :2])  # x, y and every other draw unchanged
    near = lambda z: (z < -60.0 + 3.0) | (z > -1.0 - 3.0)  # within success_radius of the bottom or the top plane
    band = 6.0 / 59.0  # the uniform box's own share next to the planes
    assert abs(near(a[:, 2]).mean() - band) < 0.02
    assert abs(near(b[:, 2]).mean() - (0.5 + 0.5 * band)) < 0.03
    assert abs((b[:, 2] > -4.0).mean() - (b[:, 2] < -57.0).mean()) < 0.04  # half each
    assert np.all((b[:, 2] >= -60.0) & (b[:, 2] <= -1.0))
    # The other half spreads uniformly over the whole height: its mean depth is the box's middle.
    u = np.asarray(uniforms)[:, LAYOUT.noise_scales + 3 + 2]  # the z draw
    middle = (u >= 0.25) & (u < 0.75)
    assert abs(b[middle, 2].mean() - (-30.5)) < 1.5 and b[middle, 2].min() < -58 and b[middle, 2].max() > -3


@pytest.mark.slow
def test_env__reset_draws_waypoints_in_the_box_and_starts_level_at_20m():
    keys = jax.random.split(jax.random.key(0), 2000)
    for params, half in ((SIMPLE, 20.0), (env.make_env_params(EnvConfig(task="hard")), 50.0)):
        _, states = jax.vmap(env.reset, (0, None))(keys, params)
        w = np.asarray(states.waypoint)
        assert np.all(np.abs(w[:, :2]) <= half) and np.abs(w[:, :2]).max() > 0.9 * half
        assert np.all((w[:, 2] >= -40) & (w[:, 2] <= -10))  # the code box (the text's: test_odometry)
        eta, nu, prop = (np.asarray(x) for x in states.vehicle.arrays())
        np.testing.assert_allclose(eta[:, :3], np.tile([0, 0, -20], (2000, 1)))
        np.testing.assert_allclose(eta[:, 3:5], 0.0)
        assert eta[:, 5].min() < -3.0 and eta[:, 5].max() > 3.0  # yaw covers the circle
        assert np.all(nu == 0) and np.all(prop == 0)


def test_env__success_within_3m_gives_500_and_terminates():
    _, state = env.reset(jax.random.key(1), CALM)
    state = _place(state, jnp.concatenate([state.waypoint + jnp.array([1.0, 0.0, 0.0]), jnp.zeros(3)]))
    out = STEP(jax.random.key(2), state, jnp.zeros(6), CALM)
    assert bool(out.info.is_success) and bool(out.terminated) and not bool(out.truncated)
    assert float(out.reward) == 500.0


@pytest.mark.parametrize("position, task, collides", [
    ((0, 0, -0.5), "simple", True), ((0, 0, -60.5), "simple", True), ((31, 0, -20), "simple", True),
    ((0, -31, -20), "simple", True), ((31, 0, -20), "hard", False), ((0, 0, -0.5), "hard", True)])
def test_env__collision_bounds_depend_on_the_task(position, task, collides):
    params = env.make_env_params(EnvConfig(task=task, reward="v2", current_model="none"))
    _, state = env.reset(jax.random.key(3), params)
    state = _place(state, (*position, 0, 0, 0)).replace(waypoint=jnp.array([-40.0, 40.0, -30.0]))
    out = STEP(jax.random.key(4), state, jnp.zeros(6), params)
    assert bool(out.info.is_collision) == collides and bool(out.terminated) == collides
    if collides:
        assert float(out.reward) == -550.0


def test_env__timeout_truncates_without_terminating():
    params = env.make_env_params(EnvConfig(max_steps=5, current_model="none"))
    _, state = env.reset(jax.random.key(5), params)
    state = state.replace(waypoint=jnp.array([15.0, 15.0, -50.0]))
    flags = []
    for i in range(5):
        out = STEP(jax.random.fold_in(jax.random.key(6), i), state, jnp.zeros(6), params)
        state = out.state
        flags.append((bool(out.terminated), bool(out.truncated)))
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_env__observation_variants_have_the_sizes_of_the_study():
    sizes = {"full": 23, "no_position": 20, "no_euler": 16, "no_angular_speed": 13, "distance_only": 11,
             "no_linear_speed": 10, "no_yaw_error": 9, "no_prev_action": 4, "pitch_instead_of_position": 8,
             "full_sin_cos": 26, "full_sin_cos_cross_track": 29}  # the last two not the study's
    assert set(sizes) == set(OBSERVATION_NAMES)
    for name, size in sizes.items():
        params = env.make_env_params(EnvConfig(observation=name))
        obs, _ = env.reset(jax.random.key(7), params)
        assert obs.vector.shape == (size,) == (params.obs_dim,)


def test_env__full_observation_is_built_from_the_sensors():
    obs, state = env.reset(jax.random.key(8), SIMPLE)
    s = state.sensors  # the channel sensors (obs.sensors is the PID's odometry)
    pitch_error, yaw_error = observations.pointing_errors(s.position, s.euler, state.waypoint)
    expected = np.concatenate([s.position, s.euler, s.linear_velocity, s.angular_velocity, [pitch_error],
                               [yaw_error], state.waypoint - s.position, np.zeros(6)])
    np.testing.assert_allclose(np.asarray(obs.vector), expected, rtol=1e-6, atol=1e-6)


def test_env__full_sin_cos_is_full_with_each_angle_as_its_sine_and_cosine_continuous_across_pi():
    params = env.make_env_params(EnvConfig(observation="full_sin_cos"))
    obs, state = env.reset(jax.random.key(8), params)
    full = np.asarray(observations.observation_vector("full", state.sensors, state.waypoint, np.zeros(6)))
    euler = np.asarray(state.sensors.euler)
    expected = np.concatenate([full[:3], np.sin(euler), np.cos(euler), full[6:]])
    np.testing.assert_allclose(np.asarray(obs.vector), expected, rtol=1e-6, atol=1e-6)
    # headings either side of +-pi: the study's yaw jumps by 2 pi, (sin, cos) moves by 2e-3
    near_pi = [state.sensors.replace(euler=np.array([0.0, 0.0, yaw], np.float32))
               for yaw in (np.pi - 1e-3, -np.pi + 1e-3)]
    vector = lambda name, s: np.asarray(observations.observation_vector(name, s, state.waypoint, np.zeros(6)))
    vectors = {name: [vector(name, s) for s in near_pi] for name in ("full", "full_sin_cos")}
    assert abs(vectors["full"][0][5] - vectors["full"][1][5]) > 6.28
    assert np.abs(vectors["full_sin_cos"][0][3:9] - vectors["full_sin_cos"][1][3:9]).max() < 2.1e-3


def test_env__cross_track_error_is_the_offset_from_the_start_to_waypoint_line():
    rng = np.random.default_rng(5)
    start, waypoint = np.array([0.0, 0.0, -20.0]), np.array([12.0, -7.0, -31.0])
    line = (waypoint - start) / np.linalg.norm(waypoint - start)
    for along in (-0.5, 0.0, 0.3, 1.0, 1.7):  # on the line, before the start and past the waypoint too: zero
        on_line = start + along * (waypoint - start)
        np.testing.assert_allclose(observations.cross_track_error(on_line, start, waypoint), 0.0, atol=2e-5)
    for _ in range(5):  # off the line: orthogonal to it, as long as the distance to the line (|offset x line|)
        p = rng.normal(0.0, 15.0, 3)
        error = np.asarray(observations.cross_track_error(jnp.asarray(p), start, waypoint), np.float64)
        assert abs(np.dot(error, line)) < 1e-4
        assert np.linalg.norm(error) == pytest.approx(np.linalg.norm(np.cross(p - start, line)), rel=1e-5)
        np.testing.assert_allclose(p - error, start + np.dot(p - start, line) * line, atol=1e-4)  # the foot
    # a waypoint at the start: the line is a point, the error the offset from it
    np.testing.assert_allclose(observations.cross_track_error(jnp.ones(3), jnp.zeros(3), jnp.zeros(3)), 1.0)


def test_env__the_cross_track_variant_is_full_sin_cos_plus_the_measured_offset_from_the_line():
    params = env.make_env_params(EnvConfig(observation="full_sin_cos_cross_track"))
    obs, state = env.reset(jax.random.key(8), params)
    base = np.asarray(observations.observation_vector("full_sin_cos", state.sensors, state.waypoint, np.zeros(6)))
    vector = np.asarray(obs.vector)
    assert vector.shape == (29,) == (observations.observation_size("full_sin_cos_cross_track", 6),)
    expected = observations.cross_track_error(state.sensors.position, state.start_position, state.waypoint)
    np.testing.assert_allclose(vector[:20], base[:20], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(vector[20:23], expected, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(vector[23:], base[20:], rtol=1e-6, atol=1e-6)
    assert np.linalg.norm(vector[20:23]) < 1.0  # at the start: only the position noise puts it off the line
    with pytest.raises(ValueError, match="start position"):
        observations.observation_vector("full_sin_cos_cross_track", state.sensors, state.waypoint, np.zeros(6))


def test_env__pointing_errors_point_at_the_waypoint():
    pitch_error, yaw_error = observations.pointing_errors(jnp.zeros(3), jnp.zeros(3), jnp.array([0.0, 10.0, 10.0]))
    assert float(yaw_error) == pytest.approx(np.pi / 2)
    assert float(pitch_error) == pytest.approx(-np.pi / 4)  # nose up is negative pitch in FLU


def test_env__unknown_observation_or_task_or_config_key_is_a_clear_error():
    with pytest.raises(ConfigError, match="unknown observation variant 'no_such'"):
        EnvConfig(observation="no_such")
    with pytest.raises(ConfigError, match="unknown task"):
        EnvConfig(task="medium")
    with pytest.raises(ValueError, match="unknown observation variant"):
        observations.observation_size("bogus", 6)
    from auvjax.config import from_dict
    with pytest.raises(ConfigError, match="unknown key.*taks"):
        from_dict(EnvConfig, {"taks": "hard"})


@pytest.mark.slow
def test_env__sensor_noise_is_bounded_by_its_scale_and_scales_lie_in_range():
    keys = jax.random.split(jax.random.key(9), 500)
    uniform = env.make_env_params(EnvConfig(noise_distribution="uniform"))
    _, states = jax.vmap(env.reset, (0, None))(keys, uniform)
    scale = np.asarray(states.sensor_noise_scale)
    assert scale.min() >= 0.05 and scale.max() <= 0.1 and scale.std() > 0.01
    action_scale = np.asarray(states.action_noise_scale)
    assert action_scale.min() >= 0.01 and action_scale.max() <= 0.05
    eta, nu, _ = (np.asarray(x) for x in states.vehicle.arrays())
    error = np.asarray(states.sensors.position) - eta[:, :3]
    assert np.all(np.abs(error) <= scale[:, :3] + 1e-6) and np.abs(error).max() > 0.04
    calm_obs, calm_states = jax.vmap(env.reset, (0, None))(keys[:5], CALM)
    for sensors in (calm_states.sensors, calm_obs.sensors):  # the channels and the PID's odometry
        np.testing.assert_allclose(np.asarray(sensors.position), np.tile([0, 0, -20.0], (5, 1)))


@pytest.mark.slow
def test_env__gaussian_noise_option_has_the_requested_sigma():
    params = env.make_env_params(EnvConfig(noise_distribution="gaussian", sensor_noise_low=0.1, sensor_noise_high=0.1))
    _, states = jax.vmap(env.reset, (0, None))(jax.random.split(jax.random.key(10), 4000), params)
    error = np.asarray(states.sensors.position)[:, 0]
    assert np.std(error) == pytest.approx(0.1, rel=0.06) and np.abs(error).max() > 0.2


def _run(params, key, steps, action=None):
    _, state = env.reset(key, params)
    action = jnp.zeros(6) if action is None else action
    body = lambda s, k: (lambda out: (out.state, out.state))(env.step(k, s, action, params))
    _, states = jax.jit(lambda s: jax.lax.scan(body, s, jax.random.split(key, steps)))(state)
    return state, states


def test_env__piecewise_current_is_redrawn_every_period_and_stays_in_range():
    params = env.make_env_params(EnvConfig(current_period=10, noise_period=7))
    first, states = _run(params, jax.random.key(11), 40)
    # Row i is the state after i steps; it holds the current that acts during step i + 1.
    # Steps 1-10 (rows 0-9) share the first current, steps 11-20 (rows 10-19) the second, ...
    current = np.concatenate([np.asarray(first.current)[None], np.asarray(states.current)])
    changes = np.flatnonzero(np.any(np.diff(current, axis=0) != 0, axis=1)) + 1
    assert list(changes) == [10, 20, 30, 40]
    assert np.all((current[:, 0] >= 0) & (current[:, 0] <= 1.0))
    assert np.all(np.abs(current[:, 1:]) <= 0.5)
    scales = np.concatenate([np.asarray(first.sensor_noise_scale)[None], np.asarray(states.sensor_noise_scale)])
    # The scales of row i act on step i + 1's actuator noise and on the measurement after it.
    assert list(np.flatnonzero(np.any(np.diff(scales, axis=0) != 0, axis=1)) + 1) == [7, 14, 21, 28, 35]


def test_env__gauss_markov_current_moves_by_bounded_increments_and_stays_clamped():
    params = env.make_env_params(EnvConfig(current_model="gauss_markov", gm_speed_noise=0.2, gm_angle_noise=0.1))
    _, states = _run(params, jax.random.key(12), 200)
    current = np.asarray(states.current)
    steps = np.abs(np.diff(current, axis=0))
    assert steps[:, 0].max() <= 0.1 + 1e-6 and steps[:, 1:].max() <= 0.05 + 1e-6 and steps.max() > 0.0
    assert current[:, 0].min() >= 0.0 and current[:, 0].max() <= 1.0 and np.abs(current[:, 1:]).max() <= 0.5


def test_env__autoreset_starts_a_fresh_episode_and_keeps_the_final_observation():
    params = env.make_env_params(EnvConfig(max_steps=3))
    _, state = env.reset(jax.random.key(13), params)
    fn = jax.jit(autoreset.step_autoreset)
    for i in range(3):
        out = fn(jax.random.key(100 + i), state, jnp.zeros(6), params)
        state = out.state
    assert bool(out.truncated) and int(state.step) == 0
    eta = np.asarray(state.vehicle.arrays()[0])
    np.testing.assert_allclose(eta[:3], [0, 0, -20])
    assert not np.allclose(np.asarray(out.obs.vector), np.asarray(out.final_obs.vector))
    np.testing.assert_allclose(np.asarray(out.final_obs.vector[-6:]), 0.0)  # zero commands were applied


@pytest.mark.slow
def test_env__batch_autoreset_equals_the_vmapped_per_env_autoreset_number_for_number():
    n = 48
    _, states = jax.vmap(env.reset, (0, None))(jax.random.split(jax.random.key(30), n), SIMPLE)
    # A third of the envs time out at this step and two collide: 18 fresh episodes.
    steps = np.where(np.arange(n) % 3 == 0, SIMPLE.max_steps - 1, 5).astype(np.int32)
    states = states.replace(step=jnp.asarray(steps))
    eta = np.where(np.isin(np.arange(n), [4, 5])[:, None], [0, 0, -0.5, 0, 0, 0], [0, 0, -20, 0, 0, 0])
    states = jax.vmap(_place)(states, eta)
    actions = jax.random.uniform(jax.random.key(31), (n, 6), minval=-240, maxval=240)
    keys = jax.random.split(jax.random.key(32), n)
    reference = jax.jit(jax.vmap(autoreset.step_autoreset, (0, 0, 0, None)))(keys, states, actions, SIMPLE)
    done = np.asarray(reference.terminated | reference.truncated)
    assert done.sum() == 18 and np.all(np.asarray(reference.state.step)[done] == 0)
    batch = jax.jit(autoreset.step_autoreset_batch, static_argnums=4)
    # The task's numbers are equal number for number. The PID's odometry of a fresh episode (the
    # rotation of its noise into the body frame, products XLA vectorises by the width of the reset
    # batch) is equal to float32 rounding.
    without_odometry = lambda result: (result.reward, result.terminated, result.truncated, result.info,
                                       result.obs.vector, result.final_obs.vector,
                                       dataclasses.replace(result.state, odometry=None))
    odometry = lambda result: (result.state.odometry, result.obs.sensors)
    for max_resets in (1, 5, 18, 47):  # 18, 4, 1 and 1 passes of the reset loop
        result = batch(keys, states, actions, SIMPLE, max_resets)
        chex.assert_trees_all_equal(without_odometry(result), without_odometry(reference))
        chex.assert_trees_all_close(odometry(result), odometry(reference), rtol=1e-6, atol=1e-7)
        chex.assert_trees_all_equal(result.final_obs.sensors, reference.final_obs.sensors)  # the step's own
    # vmapped over seeds (train.py --seeds), the reset loop runs until every seed's envs are reset
    # (the physics of the extra batch axis fuses differently: equal to float32 rounding).
    seed_keys = jnp.stack([keys, jax.random.split(jax.random.key(34), n)])
    pair = jax.tree.map(lambda x: jnp.stack([x, x]), (states, actions))
    seeds = jax.jit(jax.vmap(lambda k, s, a: autoreset.step_autoreset_batch(k, s, a, SIMPLE, 5)))(seed_keys, *pair)
    chex.assert_trees_all_close(jax.tree.map(lambda x: x[0], seeds), reference, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(seeds.state.step[0]), np.asarray(reference.state.step))
    assert not np.array_equal(np.asarray(seeds.obs.vector[1]), np.asarray(reference.obs.vector))
    with pytest.raises(ValueError, match="max_resets must be >= 1"):
        autoreset.step_autoreset_batch(keys, states, actions, SIMPLE, 0)
    assert autoreset.default_max_resets(16) == 16 and autoreset.default_max_resets(4096) == 64


def test_env__uniform_with_a_start_computes_the_tail_of_the_longer_draw():
    keys = jax.random.split(jax.random.key(33), 4)
    full = jax.vmap(lambda k: jax.random.uniform(k, (55,)))(keys)
    tail = jax.jit(jax.vmap(lambda k: random_numbers.uniform(k, 16, 39)))(keys)
    np.testing.assert_array_equal(np.asarray(tail), np.asarray(full[:, 39:]))


def test_env__wrong_action_shape_is_an_error_and_nan_action_ends_the_episode():
    _, state = env.reset(jax.random.key(14), SIMPLE)
    with pytest.raises(ValueError, match=r"action must have shape \(6,\)"):
        env.step(jax.random.key(15), state, jnp.zeros(5), SIMPLE)
    out = STEP(jax.random.key(15), state, jnp.full(6, jnp.nan), SIMPLE)
    assert bool(out.info.is_invalid_action) and bool(out.terminated) and float(out.reward) == -550.0
    chex.assert_tree_all_finite(out.state)


def test_env__commands_beyond_the_thrusters_limit_act_as_the_limit_whoever_sends_them():
    limit = float(SIMPLE.vehicle.physics.max_propeller_command)
    assert limit == pytest.approx(np.sqrt(1540.0 / 0.026546960744430276), rel=1e-6)  # 240.85 rad/s (1540 N)
    _, state = env.reset(jax.random.key(16), SIMPLE)
    key = jax.random.key(17)
    huge = jnp.array([1e4, -1e4, 300.0, -241.0, 120.0, -60.0])
    clipped = jnp.array([limit, -limit, limit, -limit, 120.0, -60.0])
    over, at = STEP(key, state, huge, SIMPLE), STEP(key, state, clipped, SIMPLE)
    chex.assert_trees_all_equal(over.state, at.state)  # same propellers, same vehicle, same observation
    assert float(over.reward) == float(at.reward)
    np.testing.assert_array_equal(np.asarray(over.info.command), np.asarray(clipped))
    np.testing.assert_array_equal(np.asarray(over.info.applied_command), np.asarray(at.info.applied_command))
    with pytest.raises(ConfigError, match=r"max_command_rad_s must be at most the thrusters' limit 240\.85"):
        env.make_env_params(EnvConfig(max_command_rad_s=300.0))  # the vehicle's limit, checked with the vehicle


@pytest.mark.slow
def test_env__vmap_equals_a_python_loop_and_jit_traces_once():
    keys = jax.random.split(jax.random.key(16), 4)
    actions = jax.random.uniform(jax.random.key(17), (4, 6), minval=-240, maxval=240)
    _, states = jax.vmap(env.reset, (0, None))(keys, SIMPLE)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def batched(keys, states, actions):
        return jax.vmap(env.step, (0, 0, 0, None))(keys, states, actions, SIMPLE)

    out = batched(keys, states, actions)
    batched(jax.random.split(jax.random.key(18), 4), states, actions)  # no retrace
    for i in range(4):
        single = STEP(keys[i], jax.tree.map(lambda x, i=i: x[i], states), actions[i], SIMPLE)
        chex.assert_trees_all_close(jax.tree.map(lambda x, i=i: x[i], out), single, rtol=1e-5, atol=1e-5)


@pytest.mark.slow
def test_env__same_key_same_result_different_key_different_result():
    _, a = _run(SIMPLE, jax.random.key(19), 30, jnp.full(6, 100.0))
    _, b = _run(SIMPLE, jax.random.key(19), 30, jnp.full(6, 100.0))
    _, c = _run(SIMPLE, jax.random.key(20), 30, jnp.full(6, 100.0))
    chex.assert_trees_all_equal(a, b)
    assert not np.allclose(np.asarray(a.vehicle.arrays()[0]), np.asarray(c.vehicle.arrays()[0]))


def test_env__uniform_draws_match_jax_random_uniform_bit_for_bit_and_look_uniform():
    keys = jax.random.split(jax.random.key(21), 8)
    for n in (1, 7, LAYOUT.autoreset):
        ours = jax.jit(jax.vmap(lambda k, n=n: random_numbers.uniform(k, n)))(keys)
        reference = jax.vmap(lambda k, n=n: jax.random.uniform(k, (n,)))(keys)
        np.testing.assert_array_equal(np.asarray(ours), np.asarray(reference))
    raw = jax.random.PRNGKey(3)
    np.testing.assert_array_equal(np.asarray(random_numbers.uniform(raw, 5)), np.asarray(jax.random.uniform(raw, (5,))))
    keys = jax.random.split(jax.random.key(4), 4096)
    drawn = np.asarray(jax.jit(jax.vmap(lambda k: random_numbers.uniform(k, 55)))(keys))
    assert drawn.min() >= 0.0 and drawn.max() < 1.0
    # 55 x 4096 draws: mean and variance of U[0, 1) within 5 standard errors, no two channels correlated.
    assert abs(drawn.mean() - 0.5) < 5 * np.sqrt(1 / 12 / drawn.size)
    assert abs(drawn.var() - 1 / 12) < 5 * np.sqrt(1 / 180 / drawn.size)
    assert np.max(np.abs(np.corrcoef(drawn.T) - np.eye(55))) < 5 / np.sqrt(4096)


def test_env__steps_with_the_same_keys_draw_the_same_currents_and_noise_whatever_the_actions():
    """Every draw of a step comes from its key alone, whatever the policy did before."""
    key = jax.random.fold_in(jax.random.key(1), 0)
    _, start = env.reset(key, PAIRED)

    def run(action):
        def body(state, k):
            state = env.step(k, state, jnp.full(6, action), PAIRED).state
            eta, nu, _ = state.vehicle.arrays()
            noise = jnp.concatenate([state.sensors.position - eta[:3], state.sensors.linear_velocity - nu[:3]])
            return state, (state.current, noise)
        return jax.jit(lambda s: jax.lax.scan(body, s, jax.random.split(key, 150))[1])(start)

    (current_a, noise_a), (current_b, noise_b) = run(0.0), run(200.0)
    np.testing.assert_array_equal(np.asarray(current_a), np.asarray(current_b))
    assert len(np.unique(np.asarray(current_a)[:, 0])) >= 2  # the current did change
    np.testing.assert_allclose(np.asarray(noise_a), np.asarray(noise_b), atol=1e-4)


def test_env__split_element_is_one_key_of_jax_random_split_bit_for_bit():
    key = jax.random.key(7)
    steps = jax.random.split(key, (1000, 2))  # rollout's per-step keys; the env's key of step t is [t, 1]
    index = jnp.asarray([0, 1, 2, 999, 1001, 1999])
    ours = jax.jit(jax.vmap(lambda i: random_numbers.split_element(key, i, 2000)))(index)
    np.testing.assert_array_equal(np.asarray(jax.random.key_data(ours)),
                                  np.asarray(jax.random.key_data(steps.reshape(-1)[index])))
    raw = jax.random.PRNGKey(3)  # raw uint32 keys too
    np.testing.assert_array_equal(np.asarray(random_numbers.split_element(raw, 1, 2)),
                                  np.asarray(jax.random.split(raw)[1]))
