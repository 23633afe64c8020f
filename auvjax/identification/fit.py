"""Fit a vehicle's parameters to a dive by Levenberg-Marquardt through the dynamics (docs/identification.md §2).

The log is cut into windows of `window` samples, end to end. Each window is simulated under the
logged commands through auvjax's own dynamics (`auvjax.dynamics.vehicle.integrate_step` with the
vehicle's own derivative, thrusters' or fins', RK4 with substeps of at most `MAX_SUBSTEP_S`) from
its own start, so a long log cannot make the fit diverge. The actuators' state at a window's start
is the logged commands through their first-order lags from the log's start (`actuator_states`).
The start (the window's channels at its first sample) is fitted too, window by window, for every
trial vehicle (`WindowProblem`: variable projection). The residuals are the simulated minus the
measured body velocities, attitude and (when logged) position at every sample, each channel divided
by its noise level, estimated from the log itself (the spread of its second differences). Every
fifth window is held out of the fit and scores it. optimistix's Levenberg-Marquardt minimises the
sum of squares; the Gauss-Newton curvature at the optimum gives each parameter's standard
deviation, and a parameter whose deviation is large (`is_excited` false) is one the log does not
excite.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import time
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from auvjax.dynamics import kinematics
from auvjax.dynamics import vehicle as dynamics
from auvjax.dynamics.vehicle import VehicleParams, VehicleState, integrate_step
from auvjax.identification.log import DiveLog
from auvjax.identification.parameters import FREE_SCALE, Parametrisation
from auvjax.types import Array

MAX_SUBSTEP_S = 0.05  # the RK4 substep's largest length [s] (the hull's modes: 0.2 s and slower; lag solved exactly)
INNER_STEPS = 2  # Gauss-Newton steps of each window's start state
HOLD_OUT_EVERY = 5  # every this many windows, one is held out of the fit
COVARIANCE_RIDGE = 1e-10  # of J^T J's largest diagonal entry, added to its diagonal before inverting
RELATIVE_STD_LIMIT = 0.3  # a positive parameter with std above this fraction of its value is not excited


@dataclasses.dataclass(frozen=True)
class Windows:
    """Windows of a log as stacked arrays (K windows of W samples)."""

    start_propeller: np.ndarray  # (K, n) the actuators' state at the window's start [their setpoints' units]
    commands: np.ndarray  # (K, W-1, n) as logged
    steps: np.ndarray  # (K, W-1) sample intervals [s]
    measured: np.ndarray  # (K, W, c) velocity (6), attitude (3), position (3, if logged) at each sample
    time: np.ndarray  # (K, W) sample times [s]


def noise_scale(values: np.ndarray) -> np.ndarray:
    """Each column's white-noise level, std(second difference) / sqrt(6), floored at a tiny share of its spread."""
    second = values[2:] - 2 * values[1:-1] + values[:-2]
    return np.maximum(np.std(second, axis=0) / math.sqrt(6.0), 1e-3 * np.std(values, axis=0) + 1e-6)


def channels(log: DiveLog) -> np.ndarray:
    """(T, c) the log's fitted channels: body velocity (6), attitude unwrapped (3), position (3, if logged)."""
    attitude = np.unwrap(log.attitude, axis=0)
    parts = [log.velocity, attitude] + ([log.position] if log.position is not None else [])
    return np.concatenate(parts, axis=1)


def actuator_states(log: DiveLog, params: VehicleParams) -> np.ndarray:
    """(T, n) the actuators' state at each sample [rad/s; a fin's rad]: the logged commands (held) through each
    actuator's first-order lag, solved exactly, from the first command at the log's start."""
    scale = np.asarray(dynamics.command_scale(params), np.float64)
    lags = np.asarray(dynamics.actuator_lags(params), np.float64)
    setpoints = log.commands * scale
    states = np.empty_like(setpoints)
    states[0] = setpoints[0]
    decay = np.exp(-np.diff(log.time)[:, None] / lags[None, :])
    for k in range(1, len(states)):
        states[k] = setpoints[k - 1] + (states[k - 1] - setpoints[k - 1]) * decay[k - 1]
    return states


def make_windows(log: DiveLog, window: int, params: VehicleParams | None = None) -> tuple[Windows, Windows]:
    """(fitted windows, held-out windows) of `window` samples each, end to end over the log; each starts from
    the actuators' state of `params`' lags (`actuator_states`), or without it the command held before."""
    if window < 3:
        raise ValueError(f"a window needs at least 3 samples, not {window}")
    count = (len(log.time) - 1) // (window - 1)
    if count < HOLD_OUT_EVERY:
        raise ValueError(f"the log's {len(log.time)} samples make {count} windows of {window}; a fit needs "
                         f"{HOLD_OUT_EVERY} (one held out): log longer or shorten the window")
    values = channels(log)
    firsts = np.arange(count) * (window - 1)
    rows = firsts[:, None] + np.arange(window)[None, :]
    start = log.commands[np.maximum(firsts - 1, 0)] if params is None else actuator_states(log, params)[firsts]
    stacked = {"start_propeller": start, "commands": log.commands[rows[:, :-1]],
               "steps": np.diff(log.time[rows], axis=1), "measured": values[rows], "time": log.time[rows]}
    held = np.arange(count) % HOLD_OUT_EVERY == HOLD_OUT_EVERY - 1
    pick = lambda mask: Windows(**{name: array[mask] for name, array in stacked.items()})
    return pick(~held), pick(held)


def simulate_window(params: VehicleParams, current: Array, start: Array, propeller: Array, commands: Array,
                    steps: Array, substeps: int) -> Array:
    """(W, c) the channels from `start` (c,) (the channels' values at the window's first sample) on."""
    num_channels = start.shape[-1]
    position = start[9:12] if num_channels == 12 else jnp.zeros(3, start.dtype)
    eta, nu = jnp.concatenate([position, start[6:9]]), start[:6]
    derivative, scale = dynamics.plain_derivative_of(params), dynamics.command_scale(params)

    def step(state, inputs):
        command, dt = inputs
        state = integrate_step(derivative, params, state, command * scale, current, dt, substeps, "rk4")
        eta_now, nu_now, _ = state.arrays()
        return state, jnp.concatenate([nu_now, eta_now[3:], eta_now[:3]])[:num_channels]

    _, out = jax.lax.scan(step, VehicleState.from_arrays(eta, nu, propeller), (commands, steps))
    return jnp.concatenate([start[None], out])


def errors(predicted: Array, measured: Array) -> Array:
    """predicted - measured, the attitude channels (6..8) wrapped to (-pi, pi]."""
    difference = jnp.asarray(predicted) - jnp.asarray(measured)
    return difference.at[..., 6:9].set(kinematics.wrap_angle(difference[..., 6:9]))


@dataclasses.dataclass(frozen=True)
class FitResult:
    parametrisation: Parametrisation
    theta: np.ndarray  # (p,) the optimum
    values: np.ndarray  # (p,) physical values at the optimum
    std: np.ndarray  # (p,) standard deviations (Gauss-Newton curvature)
    is_excited: np.ndarray  # (p,) bool
    rmse_before: np.ndarray  # (c,) held-out windows, the file's model, per channel [SI]
    rmse_after: np.ndarray  # (c,) held-out windows, the fitted model
    solver_steps: int
    seconds: float  # the whole fit, compile included
    compile_seconds: float  # of which compiling the solver and the held-out prediction
    held_out: Windows
    predicted_before: np.ndarray  # (K, W, c) held-out windows, each from its best start
    predicted_after: np.ndarray
    num_residuals: int


def _least_squares_step(jacobian: Array, residual: Array) -> Array:
    """The Gauss-Newton step -(J^T J)^-1 J^T r, slightly damped (Levenberg: a 1e-6 share of the diagonal)."""
    normal = jacobian.T @ jacobian
    damped = normal + jnp.diag(1e-6 * jnp.diag(normal) + 1e-12)
    return -jnp.linalg.solve(damped, jacobian.T @ residual)


class WindowProblem:
    """The windows' residuals at theta, each window from its best start (variable projection).

    A window's start (its channels at the first sample) is a nuisance parameter: the measured first
    sample is as noisy as any other, and a simulation started from it pushes the fit towards whatever
    forgets a wrong start fastest (more damping, less added mass). For the vehicle at theta each
    start takes `INNER_STEPS` Gauss-Newton steps from the measured first sample (the start enters
    almost linearly over a window of a few seconds). The derivative in theta is Golub and Pereyra's
    variable projection in Kaufman's form: the theta derivative with each window's start directions
    projected out (`value_and_jacobian`), handed to optimistix's solver by a custom JVP, so that it
    sees a problem in theta alone.
    """

    def __init__(self, parametrisation: Parametrisation, windows: Windows, scale: np.ndarray, substeps: int):
        f32 = lambda x: jnp.asarray(x, jnp.float32)
        self.parametrisation, self.substeps, self.scale = parametrisation, substeps, f32(scale)
        self.inputs = (f32(windows.start_propeller), f32(windows.commands), f32(windows.steps), f32(windows.measured))
        self.residuals = jax.jit(self._make_residuals())

    def _one(self, theta: Array, start: Array, propeller: Array, commands: Array, steps: Array,
             measured: Array) -> tuple[Array, Array]:
        params, current = self.parametrisation.vehicle(theta)
        simulated = simulate_window(params, current, start, propeller, commands, steps, self.substeps)
        return (errors(simulated, measured) / self.scale).reshape(-1), simulated

    def starts(self, theta: Array) -> Array:
        """(K, c) each window's best start for the vehicle at theta."""
        def solve(propeller, commands, steps, measured):
            residual = lambda start: (r := self._one(theta, start, propeller, commands, steps, measured)[0], r)
            step = lambda start, _: (start + _least_squares_step(*jax.jacfwd(residual, has_aux=True)(start)), None)
            return jax.lax.scan(step, measured[0], None, length=INNER_STEPS)[0]
        return jax.vmap(solve)(*self.inputs)

    def simulated(self, theta: Array) -> Array:
        """(K, W, c) every window simulated from its best start at theta."""
        one = lambda start, *inputs: self._one(theta, start, *inputs)[1]
        return jax.vmap(one)(self.starts(theta), *self.inputs)

    def _at(self, theta: Array, starts: Array) -> Array:
        """(K, m) the windows' residuals from the given starts."""
        return jax.vmap(lambda start, *inputs: self._one(theta, start, *inputs)[0])(starts, *self.inputs)

    def value_and_jacobian(self, theta: Array) -> tuple[Array, Array]:
        """(residuals (N,), their variable-projection Jacobian (N, p)) at theta, each window from its best start.

        Kaufman's form: the theta derivative at the fitted starts, with each window's start directions
        (its Jacobian in the start) projected out.
        """
        starts = self.starts(theta)
        with_value = lambda t: (r := self._at(t, starts), r)
        in_theta, value = jax.jacfwd(with_value, has_aux=True)(theta)  # (K, m, p), (K, m)
        in_start = jax.vmap(lambda start, *inputs: jax.jacfwd(
            lambda s: self._one(theta, s, *inputs)[0])(start))(starts, *self.inputs)  # (K, m, c)
        projected = jax.vmap(lambda js, jt: jt + js @ _least_squares_step(js, jt))(in_start, in_theta)
        return value.reshape(-1), projected.reshape(-1, theta.shape[0])

    def _make_residuals(self):
        @jax.custom_jvp
        def residuals(theta):
            return self._at(theta, self.starts(theta)).reshape(-1)

        @residuals.defjvp
        def _projected(primals, tangents):
            (theta,), (direction,) = primals, tangents
            value, jacobian = self.value_and_jacobian(jax.lax.stop_gradient(theta))
            return value, jacobian @ direction

        return lambda theta, _=None: residuals(theta)


def deviations(parametrisation: Parametrisation, theta: Array, jacobian: Array, residual: np.ndarray,
               num_start_values: int) -> np.ndarray:
    """(p,) each parameter's standard deviation from the Gauss-Newton curvature J^T J at the optimum theta.

    The residuals' variance is their sum of squares over the degrees of freedom left once theta and
    the windows' starts (`num_start_values`: c per fitted window) are fitted; theta's covariance maps
    to the physical values through the parametrisation's derivative.
    """
    matrix = np.asarray(jacobian, np.float64)
    dof = max(residual.size - theta.shape[0] - num_start_values, 1)
    normal = matrix.T @ matrix
    # A direction the residuals do not see (a positive parameter the fit drove towards 0, where exp(theta) is flat)
    # gets a huge variance from the ridge, not the zero a pseudo-inverse would give it.
    ridge = COVARIANCE_RIDGE * max(float(np.max(np.diag(normal), initial=0.0)), 1e-30)
    covariance_theta = np.linalg.pinv(normal + ridge * np.eye(normal.shape[0])) * float(residual @ residual) / dof
    to_values = np.asarray(jax.jacfwd(parametrisation.values)(theta), np.float64)
    return np.sqrt(np.maximum(np.diag(to_values @ covariance_theta @ to_values.T), 0.0))


def fit(log: DiveLog, parametrisation: Parametrisation, window: int = 21, max_steps: int = 100) -> FitResult:
    """Fit `parametrisation`'s free parameters to `log` (see the module's docstring)."""
    began = time.perf_counter()
    fitted, held_out = make_windows(log, window, parametrisation.base)
    substeps = max(1, math.ceil(float(np.max(np.diff(log.time))) / MAX_SUBSTEP_S - 1e-9))
    scale = noise_scale(channels(log))
    residuals = WindowProblem(parametrisation, fitted, scale, substeps).residuals
    theta0 = jnp.zeros(parametrisation.size, jnp.float32)
    solver: optx.AbstractLeastSquaresSolver = optx.LevenbergMarquardt(rtol=1e-4, atol=1e-5)

    def least_squares(start: Array) -> optx.Solution:
        return optx.least_squares(residuals, solver, start, max_steps=max_steps, throw=False)

    solve_jit: Any = eqx.filter_jit(least_squares)  # equinox's wrapper, typed as a plain callable, has .lower
    predict_jit = jax.jit(jax.vmap(WindowProblem(parametrisation, held_out, scale, substeps).simulated))
    compile_began = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(1) as pool:  # XLA compiles the solver while Python traces the prediction
        solve_compiled = pool.submit(solve_jit.lower(theta0).compile)
        predict = predict_jit.lower(jnp.stack([theta0, theta0])).compile()
        solve = solve_compiled.result()
    compile_seconds = time.perf_counter() - compile_began
    solution: optx.Solution = solve(theta0)
    theta = solution.value
    # The residuals and their Jacobian at the optimum, as the solver's state keeps them for its last accepted
    # step: the Jacobian is a linear operator whose matrix costs one product, not a second compile of the model.
    at_optimum = solution.state.f_info  # an optx.FunctionInfo.ResidualJac
    r = np.asarray(at_optimum.residual, np.float64)
    std = deviations(parametrisation, theta, at_optimum.jac.as_matrix(), r,
                     fitted.measured.shape[0] * fitted.measured.shape[-1])
    values = np.asarray(parametrisation.values(theta), np.float64)
    groups = [parameter.group for parameter in parametrisation.parameters]
    limit = np.asarray([FREE_SCALE[g] if g in FREE_SCALE else RELATIVE_STD_LIMIT * abs(v)
                        for g, v in zip(groups, values, strict=True)])
    before, after = np.asarray(predict(jnp.stack([theta0, theta])))
    measured = jnp.asarray(held_out.measured)
    rms = lambda predicted: np.sqrt(np.mean(np.asarray(errors(predicted, measured)) ** 2, axis=(0, 1)))
    return FitResult(parametrisation, np.asarray(theta), values, std, std < limit, rms(before), rms(after),
                     int(solution.stats["num_steps"]), time.perf_counter() - began, compile_seconds, held_out,
                     before, after, r.size)
