"""The vehicle's state, its state derivative and one integration step.

The constants are a `VehicleParams` (auvjax.vehicles.physics), the physics of the `Vehicle` value
that `auvjax.vehicles.load_vehicle` builds from a vehicle file. The number of thrusters is the
TAM's column count (`num_thrusters`). Frames: world ENU (z up), body FLU, see `auvjax.dynamics`.
All constants are traced pytree fields so `vmap` over `VehicleParams` randomises the vehicle
without recompiling.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct

from auvjax.dynamics import actuators, fins, hydrodynamics, kinematics, rigid_body
from auvjax.dynamics.kinematics import Vec
from auvjax.materialize import materialize
from auvjax.types import Array
from auvjax.vehicles.physics import VehicleParams

__all__ = ["VehicleParams", "VehicleState", "derivative_of",
           "hull_derivative", "integrate_step", "kinetic_energy", "mass_matrix",
           "num_thrusters", "plain_hull_derivative", "state_derivative", "step_vehicle",
           "plain_derivative_of", "command_scale", "actuator_lags"]

# Explicit Runge-Kutta schemes whose Butcher matrix is sub-diagonal (stage i uses only
# slope i-1): (shift a_{i,i-1}, weight b_i, time c_i) per stage.
_TABLEAUS = {
    "euler": ((0.0,), (1.0,), (0.0,)),
    "rk2": ((0.0, 0.5), (0.0, 1.0), (0.0, 0.5)),  # explicit midpoint
    "rk4": ((0.0, 0.5, 0.5, 1.0), (1 / 6, 1 / 3, 1 / 3, 1 / 6), (0.0, 0.5, 0.5, 1.0)),  # classic
}


@struct.dataclass
class VehicleState:
    """Physical state of the vehicle, stored as components (tuples of scalars).

    Components keep every batch leaf a contiguous (B,) array under `vmap`, which lets XLA fuse
    a whole control step (see `kinematics`). `from_arrays` / `arrays` convert to (..., 6) and
    (..., n) for the n thrusters.
    """

    eta: Vec  # x, y, z [m] world ENU; roll, pitch, yaw [rad] (ZYX)
    nu: Vec  # u, v, w [m/s]; p, q, r [rad/s] in the body frame (FLU)
    propeller_speed: Vec  # the n actual propeller angular velocities [rad/s]

    @classmethod
    def from_arrays(cls, eta: Array, nu: Array, propeller_speed: Array) -> VehicleState:
        """Build from (6,), (6,) and (n,) arrays (or (..., 6) and (..., n) batches)."""
        split = lambda x: tuple(jnp.asarray(x, jnp.float32)[..., i] for i in range(jnp.shape(x)[-1]))
        return cls(eta=split(eta), nu=split(nu), propeller_speed=split(propeller_speed))

    def arrays(self) -> tuple[Array, Array, Array]:
        """(eta, nu, propeller_speed) stacked on a trailing axis (of sizes 6, 6 and n)."""
        return (jnp.stack(self.eta, axis=-1), jnp.stack(self.nu, axis=-1), jnp.stack(self.propeller_speed, axis=-1))


def num_thrusters(vehicle: VehicleParams) -> int:
    """The vehicle's thruster count n, the TAM's columns (the action dimension of every controller)."""
    return int(vehicle.tam.shape[-1])


def mass_matrix(params: VehicleParams) -> Array:
    """M = M_RB + M_A (6,6) in the body frame."""
    return jnp.asarray(rigid_body.rigid_body_mass_matrix(params.mass, params.inertia)) + params.added_mass


def hull_derivative(params: VehicleParams, eta: Vec, nu: Vec, propeller_speed: Vec,
                    current_world: Vec, keep: Callable[[tuple], tuple] = materialize) -> tuple[Vec, Vec]:
    """(eta_dot, nu_dot) as component tuples; the propeller speeds [rad/s] set the thrust.

    Solves M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta)
    - M_A [S(w) R^T v_c; 0], where the last term is d(nu_r)/dt - d(nu)/dt for a current that is
    constant in the world frame (docs/vehicle.md §2.2). `current_world` is ENU [m/s].
    The values many outputs read (angle sines/cosines, the right-hand side) are materialised:
    XLA would otherwise recompute them inside every output's fused loop (see `auvjax.materialize`);
    `keep` does it, and `plain_hull_derivative` leaves it to XLA (the same numbers, for transformations
    that nest vmap inside forward-mode derivatives, where materialize's batching rule recurses).
    """
    cos_r, cos_p, cos_y, sin_r, sin_p, sin_y = keep(
        tuple(jnp.cos(a) for a in eta[3:]) + tuple(jnp.sin(a) for a in eta[3:]))
    rotation = kinematics.rotation_rows_from_trig(cos_r, sin_r, cos_p, sin_p, cos_y, sin_y)
    current_body = kinematics.matvec(kinematics.transpose(rotation), current_world)
    v, omega = nu[:3], nu[3:]
    nu_r = kinematics.sub(v, current_body) + omega
    buoyancy = params.buoyancy * rigid_body.submerged_fraction(eta[2], params.buoyancy_box_height)

    thrusts = [actuators.thrust(params.rotor_constant, params.reverse_rotor_constant, x) for x in propeller_speed]
    tau = kinematics.matvec(params.tam, thrusts)
    c_rb = rigid_body.rigid_body_coriolis(params.mass, params.inertia, v, omega)
    c_a = hydrodynamics.added_mass_coriolis(params.added_mass, nu_r)
    d = hydrodynamics.damping(params.linear_damping, params.quadratic_damping, nu_r)
    g = rigid_body.restoring_forces(params.weight, buoyancy, params.center_of_buoyancy, rotation)
    current_turning = kinematics.matvec(params.added_mass[:, :3], kinematics.cross(omega, current_body))
    terms = zip(tau, c_rb, c_a, d, g, current_turning, strict=True)
    rhs = keep(tuple(t - a - b - c - e - f for t, a, b, c, e, f in terms))
    nu_dot = kinematics.matvec(params.mass_matrix_inv, rhs)
    eta_dot = kinematics.matvec(rotation, v) + kinematics.euler_rates_from_trig(cos_r, sin_r, cos_p, sin_p, omega)
    return eta_dot, nu_dot


def plain_hull_derivative(params: VehicleParams, eta: Vec, nu: Vec, propeller_speed: Vec,
                          current_world: Vec) -> tuple[Vec, Vec]:
    """`hull_derivative` without materialised intermediates (bit for bit the same derivative)."""
    return hull_derivative(params, eta, nu, propeller_speed, current_world, keep=lambda values: values)


def state_derivative(params: VehicleParams, state: VehicleState, current_world: Array) -> tuple[Array, Array]:
    """(eta_dot (6,), nu_dot (6,)) of `hull_derivative` as arrays; `current_world` (3,) [m/s]."""
    current = kinematics.components(current_world)
    eta_dot, nu_dot = derivative_of(params)(params, state.eta, state.nu, state.propeller_speed, current)
    return jnp.stack(eta_dot), jnp.stack(nu_dot)


DerivativeFn = Callable[[VehicleParams, Vec, Vec, Vec, Vec], tuple[Vec, Vec]]


def derivative_of(params: VehicleParams) -> DerivativeFn:
    """The state derivative of a vehicle's actuator model: thrusters (`hull_derivative`) or fins
    (`auvjax.dynamics.fins.fin_vehicle_derivative`), by whether its params carry fins."""
    return hull_derivative if params.fins is None else fins.fin_vehicle_derivative


def integrate_step(
    derivative_fn: DerivativeFn,
    params: VehicleParams,
    state: VehicleState,
    command: Array | Vec,
    current_world: Array | Vec,
    dt: float,
    substeps: int = 1,
    scheme: str = "rk4",
) -> VehicleState:
    """Advance the vehicle by dt [s] under a held propeller command (n,) [rad/s].

    The propeller lag, the fastest mode (0.05 s), is solved exactly at every stage time; the
    hull (modes of seconds) uses the explicit Runge-Kutta `scheme` with `substeps` substeps.
    `derivative_fn` works on component tuples, see `hull_derivative`; `command` and
    `current_world` (ENU [m/s]) may be arrays or component tuples.
    """
    if scheme not in _TABLEAUS:
        raise ValueError(f"unknown integrator {scheme!r}; choose one of {', '.join(_TABLEAUS)}")
    stage_shift, weights, stage_time = _TABLEAUS[scheme]
    h = dt / substeps
    as_components = lambda x: tuple(x) if isinstance(x, (tuple, list)) else kinematics.components(x)
    prop0, cmd, current = state.propeller_speed, as_components(command), as_components(current_world)

    lags = ((params.thruster_time_constant,) * len(cmd) if params.fins is None
            else kinematics.components(params.fins.time_constants))

    def prop_at(t):
        return tuple(actuators.propeller_speed_after(x_i, c_i, lag_i, t)
                     for x_i, c_i, lag_i in zip(prop0, cmd, lags, strict=True))

    # Each stage of these tableaus needs only the previous slope, so a loop over stages with
    # carry (y, previous slope, weighted sum) integrates. The loop is deliberate: its carry is
    # materialised, whereas XLA would fuse a straight-line RK chain into each of the 12 output
    # components and recompute it 12 times.
    coefficients = jnp.asarray([stage_shift, weights, stage_time], jnp.float32)
    num_stages = len(weights)

    def stage(i, carry):
        y, slope, total = carry
        k, j = i // num_stages, i % num_stages
        shift, weight, time = coefficients[0, j], coefficients[1, j], coefficients[2, j]
        y_stage = kinematics.add(y, kinematics.scale(shift * h, slope))
        eta_dot, nu_dot = derivative_fn(params, y_stage[:6], y_stage[6:], prop_at((k + time) * h), current)
        slope = eta_dot + nu_dot
        total = kinematics.add(total, kinematics.scale(weight * h, slope))
        is_last = j == num_stages - 1
        y_next = tuple(jnp.where(is_last, a + b, a) for a, b in zip(y, total, strict=True))
        total = tuple(jnp.where(is_last, jnp.zeros_like(t), t) for t in total)
        return y_next, slope, total

    y0 = tuple(state.eta) + tuple(state.nu)
    zeros = tuple(jnp.zeros_like(x) for x in y0)
    y, _, _ = jax.lax.fori_loop(0, substeps * num_stages, stage, (y0, zeros, zeros))
    eta = y[:3] + tuple(kinematics.wrap_angle(angle) for angle in y[3:6])
    return VehicleState(eta=eta, nu=y[6:], propeller_speed=prop_at(dt))


def step_vehicle(params: VehicleParams, state: VehicleState, command: Array | Vec, current_world: Array | Vec,
                 dt: float, substeps: int, scheme: str) -> VehicleState:
    """`integrate_step` with the vehicle's own derivative (`derivative_of`), the physics of the env.

    A fin vehicle's command is fractions of each actuator's full scale; its setpoints are those times the scale.
    """
    if params.fins is not None:
        as_components = command if isinstance(command, (tuple, list)) else kinematics.components(command)
        command = fins.physical_command(params.fins, as_components)
    return integrate_step(derivative_of(params), params, state, command, current_world, dt, substeps, scheme)


def kinetic_energy(params: VehicleParams, nu: Array) -> Array:
    """1/2 nu^T M nu [J] with the full mass matrix M = M_RB + M_A."""
    return 0.5 * jnp.dot(nu, mass_matrix(params) @ nu)


def plain_derivative_of(params: VehicleParams) -> DerivativeFn:
    """`derivative_of` with the thruster vehicles' derivative left unmaterialised (`plain_hull_derivative`),
    for transformations that nest vmap inside forward-mode derivatives (identification's fit)."""
    return plain_hull_derivative if params.fins is None else fins.fin_vehicle_derivative


def command_scale(params: VehicleParams) -> Array:
    """(n,) each command's setpoint per unit of command: 1 for a thruster (a command is its propeller speed
    [rad/s]), a fin vehicle's full scales (its commands are fractions, `step_vehicle`)."""
    return jnp.ones(num_thrusters(params), jnp.float32) if params.fins is None else params.fins.full_scale


def actuator_lags(params: VehicleParams) -> Array:
    """(n,) each actuator's first-order lag [s], as `integrate_step` solves it."""
    if params.fins is None:
        return jnp.full(num_thrusters(params), params.thruster_time_constant, jnp.float32)
    return params.fins.time_constants
