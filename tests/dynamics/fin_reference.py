"""A test oracle: the fin vehicle's model written again in NumPy (float64), from the equations, as matrices.

Independent of auvjax.dynamics: Fossen's matrix form in the FRD body frame (C_A from the
mass matrix by Fossen 2021 eq. 6.43 with the Munk entries zeroed, D a diagonal matrix, g(eta) by
the closed form of eq. 4.6, the strip sum for cross-flow drag), the actuators' lags as ODE
states integrated with the hull by classic RK4 on a fine step (the package solves them exactly).
It reads only the vehicle file's numbers (`auvjax.vehicles.load`). The state it steps is the
package's: eta (x, y, z ENU; roll, pitch, yaw ZYX of the FLU body), nu (FLU), the actuators.
"""

from __future__ import annotations

import numpy as np

T = np.diag([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])  # FLU <-> FRD


def skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class FinReference:
    """The model of a fin vehicle file's numbers `data`, stepped in NumPy."""

    def __init__(self, data):
        value = lambda group, key: np.asarray(group[key]["value"], np.float64)
        fins = data["fins"]
        self.f = {key: float(value(fins, key)) for key in fins if isinstance(fins[key], dict)}
        self.rho = float(value(data, "fluid_density"))
        mass, inertia = float(value(data, "mass")), value(data, "inertia")
        self.m_rb = np.block([[mass * np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), inertia]])
        self.m_a = value(data, "added_mass")  # FRD
        self.m = self.m_rb + self.m_a  # FRD; the rigid body's is diagonal, the same in both frames
        self.d = -np.diag(value(data, "linear_damping"))  # FRD, positive
        self.weight = mass * float(value(data, "gravity"))
        self.buoyancy = self.rho * float(value(data, "gravity")) * float(value(data, "volume"))
        self.r_b = T[:3, :3] @ value(data, "center_of_buoyancy")  # FRD
        self.scale = np.array([self.f["rudder_max"], self.f["stern_max"], self.f["propeller_max"]])
        self.lags = np.array([self.f["fin_time_constant"]] * 2 + [self.f["propeller_time_constant"]])

    def restoring(self, roll, pitch_frd):
        """g(eta) (6,) in FRD, Fossen 2021 eq. 4.6 with r_g = 0."""
        w, b, (xb, yb, zb) = self.weight, self.buoyancy, self.r_b
        sp, cp, sr, cr = np.sin(pitch_frd), np.cos(pitch_frd), np.sin(roll), np.cos(roll)
        return np.array([(w - b) * sp, -(w - b) * cp * sr, -(w - b) * cp * cr,
                         yb * b * cp * cr - zb * b * cp * sr, -zb * b * sp - xb * b * cp * cr,
                         xb * b * cp * sr + yb * b * sp])

    def coriolis_added(self, nu_r):
        a = self.m_a @ nu_r
        c = np.zeros((6, 6))
        c[:3, 3:], c[3:, :3], c[3:, 3:] = -skew(a[:3]), -skew(a[:3]), -skew(a[3:])
        for i, j in ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5)):
            c[i, j] = 0.0
        return c

    def water_forces(self, nu_r, actuators):
        """Hull lift and drag, cross-flow drag, fins and propeller (6,) in FRD."""
        f, rho = self.f, self.rho
        u, v, w, _, _, r = nu_r
        speed = np.linalg.norm(nu_r[:3])
        alpha = np.arctan2(w, u)
        cl = f["hull_lift_slope"] * alpha
        cd = f["hull_drag_coefficient"] + f["hull_induced_drag"] * cl**2
        q = 0.5 * rho * speed**2 * f["hull_area"]
        hull = np.array([-np.cos(alpha) * q * cd + np.sin(alpha) * q * cl, 0, -np.sin(alpha) * q * cd
                         - np.cos(alpha) * q * cl, 0, 0, 0])
        n = 20
        dx = f["length"] / n
        xs = -f["length"] / 2 + (np.arange(n) + 0.5) * dx
        flow = v + xs * r
        k = -0.5 * rho * f["crossflow_draft"] * f["crossflow_drag_coefficient"] * dx
        cross = np.array([0, k * np.sum(np.abs(flow) * flow), 0, 0, 0, k * np.sum(xs * np.abs(flow) * flow)])
        delta_r, delta_s, omega = actuators
        qr = 0.5 * rho * (u**2 + v**2) * f["rudder_area"] * f["rudder_lift_slope"]
        qs = 0.5 * rho * (u**2 + w**2) * f["stern_area"] * f["stern_lift_slope"]
        y_r, z_s = -qr * delta_r, -qs * delta_s
        n_rps = omega / (2 * np.pi)
        j_over = (1 - f["wake_fraction"]) * speed / f["propeller_diameter"]
        if n_rps > 0:
            kt = f["kt_zero"] * n_rps**2 + (f["kt_max"] - f["kt_zero"]) / f["advance_max"] * j_over * n_rps
            kq = f["kq_zero"] * n_rps**2 + (f["kq_max"] - f["kq_zero"]) / f["advance_max"] * j_over * n_rps
        else:
            kt, kq = f["kt_zero"] * abs(n_rps) * n_rps, f["kq_zero"] * abs(n_rps) * n_rps
        thrust, torque = rho * f["propeller_diameter"] ** 4 * kt, rho * f["propeller_diameter"] ** 5 * kq
        tau = np.array([(1 - f["thrust_deduction"]) * thrust - qr * delta_r**2 - qs * delta_s**2, y_r, z_s,
                        f["roll_torque_fraction"] * torque, -f["stern_x"] * z_s, f["rudder_x"] * y_r])
        return tau + hull + cross

    def derivative(self, y, setpoint, current_world):
        eta, nu, act = y[:6], y[6:12], y[12:]
        roll, pitch, yaw = eta[3:]
        rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
        rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
        rot = rz @ ry @ rx
        t_rates = np.array([[1, np.sin(roll) * np.tan(pitch), np.cos(roll) * np.tan(pitch)],
                            [0, np.cos(roll), -np.sin(roll)],
                            [0, np.sin(roll) / np.cos(pitch), np.cos(roll) / np.cos(pitch)]])
        nu_f = T @ nu  # FRD
        current_b = T[:3, :3] @ rot.T @ current_world  # FRD
        nu_r = nu_f - np.concatenate([current_b, np.zeros(3)])
        speed = np.linalg.norm(nu_r[:3])
        d = self.d.copy()
        d[0, 0] *= np.exp(-self.f["damping_fade"] * speed)
        d[1, 1] *= np.exp(-self.f["damping_fade"] * speed)
        m_rb, omega = self.m_rb, nu_f[3:]
        c_rb_nu = np.concatenate([m_rb[0, 0] * np.cross(omega, nu_f[:3]), np.cross(omega, m_rb[3:, 3:] @ omega)])
        turning = self.m_a[:, :3] @ np.cross(omega, current_b)
        rhs = (self.water_forces(nu_r, act) - self.coriolis_added(nu_r) @ nu_r - d @ nu_r - c_rb_nu
               - self.restoring(roll, -pitch) - turning)
        nu_dot = T @ np.linalg.solve(self.m, rhs)
        eta_dot = np.concatenate([rot @ nu[:3], t_rates @ nu[3:]])
        return np.concatenate([eta_dot, nu_dot, (setpoint - act) / self.lags])

    def run(self, eta, nu, commands, current_world, dt, substeps):
        """The state (eta, nu, actuators) after each held command of `commands` (k, 3) of full-scale fractions."""
        y = np.concatenate([eta, nu, np.zeros(3)]).astype(np.float64)
        h, out = dt / substeps, []
        for command in commands:
            setpoint = np.clip(command, -1.0, 1.0) * self.scale
            for _ in range(substeps):
                k1 = self.derivative(y, setpoint, current_world)
                k2 = self.derivative(y + 0.5 * h * k1, setpoint, current_world)
                k3 = self.derivative(y + 0.5 * h * k2, setpoint, current_world)
                k4 = self.derivative(y + h * k3, setpoint, current_world)
                y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out.append(y.copy())
        return np.asarray(out)
