"""A plain NumPy re-implementation of the RexROV 2 control step, one vehicle at a time.

Two uses: an independent cross-check of `auvjax.dynamics.vehicle.step_vehicle`
(tests/dynamics/test_numpy_reference.py), and the baseline of `benchmarks/env_throughput.py`, which
runs `python tests/oracles/numpy_reference.py --steps N` beside its own measurements (how fast the
same physics runs as straightforward float64 NumPy in a Python loop, one vehicle per iteration:
one JSON row on stdout). It is written from the equations, not from the
JAX code: matrices and `@` instead of component tuples, a straight-line RK4.

Same model as `auvjax.dynamics.vehicle.hull_derivative`:
    M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) - M_A [S(w) R^T v_c; 0]
    eta_dot = [R v ; T(Theta) omega]
with tau = TAM k_r |x| x, and each propeller speed x following its command through the exact
first-order lag x(t) = c + (x0 - c) exp(-t / T_p) at every RK stage time.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np


def skew(a: np.ndarray) -> np.ndarray:
    """S(a) with S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation(rpy: np.ndarray) -> np.ndarray:
    """R body -> world = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(rpy[0]), np.sin(rpy[0])
    cp, sp = np.cos(rpy[1]), np.sin(rpy[1])
    cy, sy = np.cos(rpy[2]), np.sin(rpy[2])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def euler_rate_matrix(rpy: np.ndarray) -> np.ndarray:
    """T(Theta) with Theta_dot = T omega (ZYX)."""
    cr, sr = np.cos(rpy[0]), np.sin(rpy[0])
    cp, tp = np.cos(rpy[1]), np.tan(rpy[1])
    return np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])


class NumpyVehicle:
    """Constants of one vehicle as float64 NumPy arrays (from `VehicleParams`)."""

    def __init__(self, params):
        f64 = lambda x: np.asarray(x, dtype=np.float64)
        self.mass = float(params.mass)
        self.inertia = f64(params.inertia)
        self.added_mass = f64(params.added_mass)
        m_rb = np.zeros((6, 6))
        m_rb[:3, :3] = self.mass * np.eye(3)
        m_rb[3:, 3:] = self.inertia
        self.mass_matrix_inv = np.linalg.inv(m_rb + self.added_mass)
        self.linear_damping = f64(params.linear_damping)
        self.quadratic_damping = f64(params.quadratic_damping)
        self.weight = float(params.weight)
        self.buoyancy = float(params.buoyancy)
        self.center_of_buoyancy = f64(params.center_of_buoyancy)
        self.box_height = float(params.buoyancy_box_height)
        self.tam = f64(params.tam)
        self.rotor_constant = float(params.rotor_constant)
        self.reverse_rotor_constant = float(params.reverse_rotor_constant)
        self.time_constant = float(params.thruster_time_constant)

    def derivative(self, eta, nu, propeller_speed, current_world):
        """(eta_dot, nu_dot), each (6,)."""
        r = rotation(eta[3:])
        current_body = r.T @ current_world
        v, w = nu[:3], nu[3:]
        nu_r = nu - np.concatenate([current_body, np.zeros(3)])
        k = np.where(propeller_speed >= 0, self.rotor_constant, self.reverse_rotor_constant)
        tau = self.tam @ (k * np.abs(propeller_speed) * propeller_speed)
        c_rb = np.concatenate([self.mass * np.cross(w, v), np.cross(w, self.inertia @ w)])
        a = self.added_mass @ nu_r
        c_a = np.concatenate([np.cross(nu_r[3:], a[:3]), np.cross(nu_r[:3], a[:3]) + np.cross(nu_r[3:], a[3:])])
        d = (self.linear_damping + self.quadratic_damping * np.abs(nu_r)) * nu_r
        z = eta[2]
        fraction = 0.0 if z >= 0.0 else np.clip((0.5 * self.box_height - z) / self.box_height, 0.0, 1.0)
        buoyancy = self.buoyancy * fraction
        up_body = r.T @ np.array([0.0, 0.0, 1.0])
        g = np.concatenate([-(buoyancy - self.weight) * up_body,
                            np.cross(self.center_of_buoyancy, -buoyancy * up_body)])
        turning = self.added_mass[:, :3] @ (skew(w) @ current_body)
        nu_dot = self.mass_matrix_inv @ (tau - c_rb - c_a - d - g - turning)
        eta_dot = np.concatenate([r @ v, euler_rate_matrix(eta[3:]) @ w])
        return eta_dot, nu_dot

    def step(self, eta, nu, propeller_speed, command, current_world, dt=0.1):
        """One classic RK4 step of the hull with the exact propeller lag -> (eta, nu, propeller_speed)."""
        prop_at = lambda t: command + (propeller_speed - command) * np.exp(-t / self.time_constant)
        y = np.concatenate([eta, nu])
        f = lambda t, y: np.concatenate(self.derivative(y[:6], y[6:], prop_at(t), current_world))
        k1 = f(0.0, y)
        k2 = f(0.5 * dt, y + 0.5 * dt * k1)
        k3 = f(0.5 * dt, y + 0.5 * dt * k2)
        k4 = f(dt, y + dt * k3)
        y = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        y[3:6] = np.mod(y[3:6] + np.pi, 2.0 * np.pi) - np.pi
        return y[:6], y[6:], prop_at(dt)


def time_steps(steps: int, repeats: int = 3) -> dict:
    """The RexROV 2's physics in plain float64 NumPy, one vehicle per Python iteration: env_throughput's row."""
    from auvjax.vehicles import load_vehicle

    reference = NumpyVehicle(load_vehicle("rexrov2").physics)
    rng = np.random.default_rng(0)
    commands = rng.uniform(-240.0, 240.0, (steps, 6))
    current = np.array([0.3, 0.1, 0.0])
    times = []
    for _ in range(repeats):
        eta, nu, prop = np.array([0, 0, -20.0, 0, 0, 0]), np.zeros(6), np.zeros(6)
        start = time.perf_counter()
        for command in commands:
            eta, nu, prop = reference.step(eta, nu, prop, command, current)
        times.append(time.perf_counter() - start)
    median = statistics.median(times)
    return {"what": "numpy_physics", "num_envs": 1, "steps": steps, "median_s": median, "times_s": times,
            "env_steps_per_s": steps / median, "dtype": "float64"}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="time the NumPy control step (one JSON row on stdout)")
    parser.add_argument("--steps", type=int, default=300, help="control steps per timed run")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs (median reported)")
    arguments = parser.parse_args()
    print(json.dumps(time_steps(arguments.steps, arguments.repeats)))
