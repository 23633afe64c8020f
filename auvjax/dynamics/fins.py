"""A torpedo AUV steered by fins and driven by a propeller: its hydrodynamic terms and its state derivative.

The model of Fossen (2021), §8.4.2, for the REMUS 100 (Allen, Vorus and Prestero 2000;
Prestero 2001): a spheroid hull with diagonal added mass (Lamb's k-factors), linear damping from
time constants that fades with speed in surge and sway, the hull's lift and drag as a
low-aspect-ratio wing at the angle of attack, cross-flow drag by strip theory, a rudder and stern
planes whose lift and drag grow with the relative speed squared and with the deflection, and a
propeller whose thrust and torque follow its speed and the advance speed (linear K_T and K_Q in
the advance ratio). These terms are written in Fossen's body frame FRD, as the book writes them;
the state is the package's FLU, so nu_r goes in and the force comes out through T = diag(1, -1,
-1, 1, -1, -1) (`frd`). The rigid-body, restoring and current terms are the thruster vehicles'
own (auvjax.dynamics.rigid_body). The constants: `VehicleParams` with its `fins`
(auvjax.vehicles.fins.FinParams).

The actuator state is (rudder angle [rad], stern-plane angle [rad], propeller speed [rad/s]),
positive as Fossen's: a positive rudder pushes the tail to port (FRD sway force < 0) and turns
the vehicle to starboard, a positive stern plane lifts the tail and pitches the nose down.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp

from auvjax.dynamics import kinematics, rigid_body
from auvjax.dynamics.kinematics import Vec
from auvjax.types import Array
from auvjax.vehicles.fins import FinParams
from auvjax.vehicles.physics import VehicleParams

CROSSFLOW_STRIPS = 20  # strips along the hull for the cross-flow drag integral (midpoint rule)


def frd(x: Sequence) -> Vec:
    """A 6-vector between the body frames FLU and FRD (its own inverse): y, z and their moments flip."""
    return (x[0], -x[1], -x[2], x[3], -x[4], -x[5])


def physical_command(fins: FinParams, command: Vec) -> Vec:
    """The actuators' setpoints (rad, rad, rad/s) of a command of fractions of their full scale."""
    return tuple(c * fins.full_scale[i] for i, c in enumerate(command))


def munk_free_added_mass_coriolis(added_mass: Array, nu_r: Sequence) -> Vec:
    """C_A(nu_r) nu_r (6,) in FRD for a diagonal M_A, with the Munk moments left out (Fossen 2021, §8.4.2).

    C_A = [[0, -S(a1)], [-S(a1), -S(a2)]] with a1 = A11..A33 (u, v, w), a2 = A44..A66 (p, q, r);
    the entries that couple surge to pitch and yaw and the pitch and yaw moments of the linear
    velocities (C_A[0,4], C_A[0,5], C_A[1,5], C_A[2,4] and their transposes) are zero: without
    quadratic rotational damping they destabilise the model.
    """
    u, v, w, p, q, r = nu_r
    a1y, a1z = added_mass[1, 1] * v, added_mass[2, 2] * w  # a1x = A11 u enters only the zeroed entries
    a2x, a2y, a2z = added_mass[3, 3] * p, added_mass[4, 4] * q, added_mass[5, 5] * r
    zero = jnp.zeros_like(u)
    return (zero, -a1z * p, a1y * p, a1z * v - a1y * w + a2z * q - a2y * r, -a2z * p + a2x * r, a2y * p - a2x * q)


def faded_linear_damping(linear: Array, fade: Array, speed: Array, nu_r: Sequence) -> Vec:
    """D nu_r (6,): linear damping, surge and sway scaled by exp(-fade U_r) (quadratic drag takes over)."""
    factor = jnp.exp(-fade * speed)
    return tuple(linear[i] * (factor if i < 2 else 1.0) * x for i, x in enumerate(nu_r))


def hull_lift_drag(fins: FinParams, u: Array, w: Array, speed: Array) -> tuple[Array, Array]:
    """(X, Z) [N] in FRD of the hull as a wing at the angle of attack alpha = atan2(w, u) (Beard and McLain 2012).

    CL = CL_alpha alpha, CD = CD_0 + CL^2 / (pi e AR), forces 1/2 rho U_r^2 S C along the flow,
    turned into the body by alpha.
    """
    alpha = jnp.arctan2(w, u)
    lift_coefficient = fins.hull_lift_slope * alpha
    drag_coefficient = fins.hull_drag_coefficient + fins.hull_induced_drag * lift_coefficient**2
    pressure = 0.5 * fins.fluid_density * speed**2 * fins.hull_area
    drag, lift = pressure * drag_coefficient, pressure * lift_coefficient
    cos_a, sin_a = jnp.cos(alpha), jnp.sin(alpha)
    return -cos_a * drag + sin_a * lift, -sin_a * drag - cos_a * lift


def crossflow_drag(fins: FinParams, v: Array, r: Array) -> tuple[Array, Array]:
    """(Y, N) [N, N m] in FRD of the cross-flow drag, -1/2 rho T Cd_2D integral of |v + x r| (v + x r) (and x times it).

    Strip theory (Fossen 2021, §6.7) over the hull's length by the midpoint rule with
    `CROSSFLOW_STRIPS` strips.
    """
    dx = fins.length / CROSSFLOW_STRIPS
    scale = -0.5 * fins.fluid_density * fins.crossflow_draft * fins.crossflow_drag_coefficient * dx
    sway, yaw = jnp.zeros_like(v), jnp.zeros_like(v)
    for k in range(CROSSFLOW_STRIPS):
        x = -0.5 * fins.length + (k + 0.5) * dx
        flow = v + x * r
        sway, yaw = sway + scale * jnp.abs(flow) * flow, yaw + scale * x * jnp.abs(flow) * flow
    return sway, yaw


def propeller_thrust_torque(fins: FinParams, speed_rad_s: Array, water_speed: Array) -> tuple[Array, Array]:
    """(thrust T [N], shaft torque Q [N m]) of a propeller at speed n [rad/s] and the vehicle at U_r [m/s].

    T = rho D^4 K_T(J) |n| n and Q = rho D^5 K_Q(J) |n| n in revolutions per second, with K_T, K_Q
    linear in the advance ratio J = V_a / (n D), V_a = (1 - w) U_r, between J = 0 and
    advance_max (Allen, Vorus and Prestero 2000; Fossen 2021, §9.3); astern (n <= 0) the
    open-water J = 0 values.
    """
    rps = speed_rad_s / (2.0 * jnp.pi)
    advance = (1.0 - fins.wake_fraction) * water_speed / fins.propeller_diameter  # V_a / D [1/s]
    ahead = rps > 0
    kt_slope = jnp.where(ahead, (fins.kt_max - fins.kt_zero) / fins.advance_max, 0.0)
    kq_slope = jnp.where(ahead, (fins.kq_max - fins.kq_zero) / fins.advance_max, 0.0)
    d4 = fins.fluid_density * fins.propeller_diameter**4
    thrust = d4 * (fins.kt_zero * jnp.abs(rps) * rps + kt_slope * advance * jnp.abs(rps))
    torque = d4 * fins.propeller_diameter * (fins.kq_zero * jnp.abs(rps) * rps + kq_slope * advance * jnp.abs(rps))
    return thrust, torque


def control_forces(fins: FinParams, nu_r: Sequence, actuator_state: Sequence, water_speed: Array) -> Vec:
    """tau (6,) in FRD of the rudder, the stern planes and the propeller (Fossen 2021, §8.4.2).

    Rudder: Y = -1/2 rho U_rh^2 A_r CL_dr delta_r, drag X = -1/2 rho U_rh^2 A_r CL_dr delta_r^2,
    yaw moment x_r Y; stern planes the same in the vertical plane with U_rv, pitch moment -x_s Z.
    At zero relative speed the fins give nothing. The propeller pushes (1 - t) T and rolls the hull
    by a fraction of its torque.
    """
    u, v, w = nu_r[0], nu_r[1], nu_r[2]
    rudder, stern, shaft = actuator_state
    rudder_pressure = 0.5 * fins.fluid_density * (u**2 + v**2) * fins.rudder_area * fins.rudder_lift_slope
    stern_pressure = 0.5 * fins.fluid_density * (u**2 + w**2) * fins.stern_area * fins.stern_lift_slope
    sway, heave = -rudder_pressure * rudder, -stern_pressure * stern
    thrust, torque = propeller_thrust_torque(fins, shaft, water_speed)
    surge = (1.0 - fins.thrust_deduction) * thrust - rudder_pressure * rudder**2 - stern_pressure * stern**2
    return (surge, sway, heave, fins.roll_torque_fraction * torque, -fins.stern_x * heave, fins.rudder_x * sway)


def hydrodynamic_forces(params: VehicleParams, nu_r_frd: Sequence, actuator_state: Sequence) -> Vec:
    """Every force of the water on the hull and its actuators (6,) in FRD: tau - C_A nu_r - D nu_r + lift and drag."""
    fins = params.fins
    assert fins is not None
    u, v, w, _, _, r = nu_r_frd
    speed = jnp.sqrt(u**2 + v**2 + w**2)
    tau = control_forces(fins, nu_r_frd, actuator_state, speed)
    c_a = munk_free_added_mass_coriolis(params.added_mass, nu_r_frd)
    d = faded_linear_damping(params.linear_damping, fins.damping_fade, speed, nu_r_frd)
    lift_x, lift_z = hull_lift_drag(fins, u, w, speed)
    cross_y, cross_n = crossflow_drag(fins, v, r)
    hull = (lift_x, cross_y, lift_z, 0.0, 0.0, cross_n)
    return tuple(t - c - e + h for t, c, e, h in zip(tau, c_a, d, hull, strict=True))


def fin_vehicle_derivative(params: VehicleParams, eta: Vec, nu: Vec, actuator_state: Vec,
                           current_world: Vec) -> tuple[Vec, Vec]:
    """(eta_dot, nu_dot) of a fin vehicle as component tuples; the actuator state [rad, rad, rad/s] sets its forces.

    M nu_dot = [water's forces] - C_RB(nu) nu - g(eta) - M_A [S(w) R^T v_c; 0] with the water's
    forces on nu_r (`hydrodynamic_forces`), the same equation as the thruster vehicles'
    (auvjax.dynamics.vehicle.hull_derivative) with the fins' terms in place of thrust and damping.
    """
    cos_r, cos_p, cos_y = (jnp.cos(a) for a in eta[3:])
    sin_r, sin_p, sin_y = (jnp.sin(a) for a in eta[3:])
    rotation = kinematics.rotation_rows_from_trig(cos_r, sin_r, cos_p, sin_p, cos_y, sin_y)
    current_body = kinematics.matvec(kinematics.transpose(rotation), current_world)
    v, omega = nu[:3], nu[3:]
    nu_r = kinematics.sub(v, current_body) + omega
    buoyancy = params.buoyancy * rigid_body.submerged_fraction(eta[2], params.buoyancy_box_height)
    water = frd(hydrodynamic_forces(params, frd(nu_r), actuator_state))
    c_rb = rigid_body.rigid_body_coriolis(params.mass, params.inertia, v, omega)
    g = rigid_body.restoring_forces(params.weight, buoyancy, params.center_of_buoyancy, rotation)
    current_turning = kinematics.matvec(params.added_mass[:, :3], kinematics.cross(omega, current_body))
    rhs = tuple(f - a - b - c for f, a, b, c in zip(water, c_rb, g, current_turning, strict=True))
    nu_dot = kinematics.matvec(params.mass_matrix_inv, rhs)
    eta_dot = kinematics.matvec(rotation, v) + kinematics.euler_rates_from_trig(cos_r, sin_r, cos_p, sin_p, omega)
    return eta_dot, nu_dot
