"""The task's and the PID's options: `EnvConfig` and `PidConfig` (docs/task.md §2-§5)."""

from __future__ import annotations

import dataclasses
from typing import Literal

from auvjax import vehicles
from auvjax.config.checks import ConfigError, check_types

# The observation variants by name (docs/task.md §4); auvjax.task.observations holds each one's parts.
OBSERVATION_NAMES: tuple[str, ...] = ("full", "no_position", "no_euler", "no_angular_speed", "distance_only",
                                      "no_linear_speed", "no_yaw_error", "no_prev_action", "pitch_instead_of_position",
                                      "full_sin_cos", "full_sin_cos_cross_track")

# The vehicles by name: the files of auvjax/vehicles/, <name>.json each (docs/vehicles.md).
VEHICLE_NAMES: tuple[str, ...] = vehicles.names()



def check_vehicle(name: str) -> None:
    """ConfigError naming the choices unless `name` is one of VEHICLE_NAMES or a vehicle file's path (.json)."""
    try:
        vehicles.check(name)
    except ValueError as error:
        raise _vehicle_error(name, error) from None


def config_vehicle(name: str) -> vehicles.Vehicle:
    """The `Vehicle` a config's `env.vehicle` names (`vehicles.load_vehicle`); `check_vehicle`'s ConfigError."""
    try:
        return vehicles.load_vehicle(name)
    except ValueError as error:
        raise _vehicle_error(name, error) from None


def _vehicle_error(name: str, error: ValueError) -> ConfigError:
    hint = "" if vehicles.is_path(name) else " or a vehicle file's path (.json)"
    return ConfigError(f"{error}{hint}")


# EnvConfig's domain-randomisation ranges, in auvjax.task.randomization.GROUPS order.
RANDOMIZE_FIELDS = ("randomize_mass", "randomize_added_mass", "randomize_damping", "randomize_buoyancy",
                    "randomize_center_of_buoyancy", "randomize_thruster_gain", "randomize_thruster_lag")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """The waypoint task of the study (docs/task.md §2-§4)."""

    vehicle: str = "rexrov2"
    """Vehicle by name, one of auvjax.config.VEHICLE_NAMES, or a vehicle file's path ending in .json (rexrov2: the study's; bluerov2_heavy: docs/vehicles.md); its file sets the task's geometry, and on the command line its other defaults (success radius, currents, PID limits)."""  # noqa: E501 (one-line --help text)
    task: Literal["simple", "hard"] = "simple"
    """Task: simple = waypoints within 20 m in x and y, |x| or |y| > 30 m a collision; hard = within 50 m, collisions on depth only (the RexROV 2's lengths; docs/task.md §2)."""  # noqa: E501 (one-line --help text)
    waypoint_box: Literal["code", "text"] = "code"
    """How the task draws its waypoints: code = the published code's box, the one the thesis's tables came from (integer x, |y| at least 5 m, z -40..-10 m); text = the thesis text's (uniform x, y, z in -60..-1 m); docs/task.md §2."""  # noqa: E501 (one-line --help text)
    observation: str = "full_sin_cos"
    """Observation variant by name: one of auvjax.task.observations.OBSERVATION_NAMES (docs/task.md §4; full_sin_cos: full, angles as sin, cos)."""  # noqa: E501 (one-line --help text)
    reward: Literal["v1", "v2", "potential"] = "potential"
    """Reward: potential = +500/-550 plus shaping by Phi = -c d (arrives; docs/rewards.md); the study's v1, v2 (v2 pays loitering)."""  # noqa: E501 (one-line --help text)
    potential_scale: float = 50.0
    """Potential reward: c of the potential Phi = -c d [reward per m of distance to the waypoint]."""
    shaping_gamma: float = 1.0
    """Potential reward: g of the shaping g Phi(s') - Phi(s), in [sac.gamma, 1]; sac.gamma: exact Ng shaping; 1: plus a cost (1 - gamma) c d per step."""  # noqa: E501 (one-line --help text)
    energy_weight: float = 0.003
    """Potential reward: cost w ||u|| per step [reward per rad/s of commanded propeller speed]; 0 = none."""
    failure_penalty: float = 550.0
    """Potential reward: what a collision, divergence or invalid action costs (the study's 550; v1, v2 keep 550)."""
    boundary_scale: float = 0.0
    """Potential reward: k of a depth potential -k max(0, m - h), h the distance to the surface or bottom plane [reward per m]; 0 = none."""  # noqa: E501 (one-line --help text)
    boundary_margin: float = 5.0
    """Potential reward: m, the clearance from the surface and bottom planes below which the depth potential acts [m]."""  # noqa: E501 (one-line --help text)
    control_dt: float = 0.1
    """Duration of one environment step [s]; the controller acts once per step."""
    substeps: int = 1
    """Integrator substeps inside one control step (rk4 x 1 meets the 1 cm accuracy test)."""
    integrator: Literal["euler", "rk2", "rk4"] = "rk4"
    """Integration scheme for the hull; propeller lag is always solved exactly."""
    max_steps: int = 1000
    """Timeout (truncation) after this many steps [steps]."""
    success_radius: float = 3.0
    """Success when the distance to the waypoint is below this [m]."""
    success_end: Literal["terminal", "second_arrival"] = "terminal"
    """How an arrival ends the episode: terminal = its first step inside the success sphere, +500 once, no bootstrap (the thesis text); second_arrival = every step inside pays +500 and bootstraps, the second one ends the episode (the published code; docs/task.md §3)."""  # noqa: E501 (one-line --help text)
    reward_distance: Literal["true", "observed"] = "true"
    """The distance the reward is computed from: true = the vehicle's; observed = the norm of the observation's noisy position error (the published code's setReward); the arrival test always uses the true one (docs/task.md §3)."""  # noqa: E501 (one-line --help text)
    prev_action: Literal["command", "delayed_applied"] = "command"
    """The observation's previous action: command = the last command over max_command_rad_s, before noise (the text); delayed_applied = (a + 1) / 2 of the applied command a (after noise) of the step before it (the published code: its state holds a(t-1); docs/task.md §5)."""  # noqa: E501 (one-line --help text)
    xy_collisions: bool = True
    """Simple task: |x| or |y| beyond the vehicle's x/y limit is a collision (the thesis text); false = depth only (the published code comments its x/y test out; docs/task.md §2)."""  # noqa: E501 (one-line --help text)
    sensor_noise_low: float = 0.05
    """Lower bound of each sensor channel's noise scale [SI unit of the channel]."""
    sensor_noise_high: float = 0.1
    """Upper bound of each sensor channel's noise scale [SI unit of the channel]."""
    action_noise_low: float = 0.01
    """Lower bound of the action noise scale, as a fraction of max_command_rad_s [-]."""
    action_noise_high: float = 0.05
    """Upper bound of the action noise scale, as a fraction of max_command_rad_s [-]."""
    noise_distribution: Literal["uniform", "gaussian"] = "gaussian"
    """Channel and action noise: Gaussian with sigma = scale (the study's code), or uniform in [-scale, scale]."""
    noise_period: int = 1
    """Channel and action noise scales are redrawn every this many steps (1: for every sample, the study's code) [steps]."""  # noqa: E501 (one-line --help text)
    controller_sensors: Literal["odometry", "channels"] = "odometry"
    """What the PID reads: odometry = the study's PID odometry (position, raw quaternion, world twist, each + N(0, s^2), s ~ U[sensor noise low, high] per sample); channels = the observation's sensors."""  # noqa: E501 (one-line --help text)
    current_model: Literal["piecewise", "gauss_markov", "none"] = "piecewise"
    """Ocean current: redrawn every current_period steps, UUV Simulator Gauss-Markov, or none."""
    current_period: int = 100
    """Piecewise current: a new current every this many steps [steps]."""
    current_speed_max: float = 1.0
    """Piecewise current: speed uniform in [0, this] [m/s]."""
    current_angle_max: float = 0.5
    """Piecewise current: horizontal and vertical angles uniform in [-this, this] [rad]."""
    gm_speed_mu: float = 0.0
    """Gauss-Markov speed decay rate mu [1/s] (UUV Simulator default 0)."""
    gm_speed_noise: float = 0.1
    """Gauss-Markov speed noise amplitude per control step [m/s]."""
    gm_angle_mu: float = 0.0
    """Gauss-Markov angle decay rate mu [1/s]."""
    gm_angle_noise: float = 0.02
    """Gauss-Markov horizontal/vertical angle noise amplitude per control step [rad]."""
    max_command_rad_s: float = 240.0
    """SAC action scale: its tanh actions times this are its propeller-speed commands [rad/s]; at most
    the thrusters' limit (the RexROV 2's about 240.85 rad/s, the 1540 N of the thruster manager), to
    which the env clips every command, whoever sends it."""
    max_speed: float = 20.0
    """A body speed above this (or a non-finite state) ends the episode as diverged [m/s]."""
    randomize_mass: float = 0.0
    """Domain randomisation: rigid-body mass and inertia x U[1 - r, 1 + r] per episode (weight nominal) [-]; 0 = nominal."""  # noqa: E501 (one-line --help text)
    randomize_added_mass: float = 0.0
    """Domain randomisation: added mass M_A x U[1 - r, 1 + r] per episode [-]."""
    randomize_damping: float = 0.0
    """Domain randomisation: linear and quadratic damping x U[1 - r, 1 + r] per episode [-]."""
    randomize_buoyancy: float = 0.0
    """Domain randomisation: buoyancy B x U[1 - r, 1 + r] per episode (0.01 of B is about 180 N) [-]."""
    randomize_center_of_buoyancy: float = 0.0
    """Domain randomisation: centre of buoyancy r_b x U[1 - r, 1 + r] per episode [-]."""
    randomize_thruster_gain: float = 0.0
    """Domain randomisation: rotor constant k_r x U[1 - r, 1 + r] per episode [-]."""
    randomize_thruster_lag: float = 0.0
    """Domain randomisation: propeller time constant x U[1 - r, 1 + r] per episode [-]."""

    def __post_init__(self):
        check_types(self, "env")
        check_vehicle(self.vehicle)
        if self.observation not in OBSERVATION_NAMES:
            raise ConfigError(
                f"unknown observation variant {self.observation!r}; choose one of {', '.join(OBSERVATION_NAMES)}"
            )
        for name in ("control_dt", "success_radius", "max_command_rad_s", "max_speed"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"env.{name} must be > 0, got {getattr(self, name)}")
        for name in ("substeps", "max_steps", "noise_period", "current_period"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"env.{name} must be >= 1, got {getattr(self, name)}")
        if not self.potential_scale >= 0 or not self.energy_weight >= 0 or not 0 <= self.shaping_gamma <= 1:
            raise ConfigError("env.potential_scale and env.energy_weight must be >= 0 and env.shaping_gamma in [0, 1]")
        if not self.failure_penalty >= 0:
            raise ConfigError(f"env.failure_penalty must be >= 0 (a cost), got {self.failure_penalty}")
        if not self.boundary_scale >= 0 or not self.boundary_margin >= 0:
            raise ConfigError("env.boundary_scale and env.boundary_margin must be >= 0")
        worst_arrival = self.potential_scale * self.success_radius + self.boundary_scale * self.boundary_margin
        if worst_arrival >= 500.0:
            raise ConfigError(f"env.potential_scale {self.potential_scale} x env.success_radius {self.success_radius} "
                              f"+ env.boundary_scale {self.boundary_scale} x env.boundary_margin "
                              f"{self.boundary_margin} "
                              "must be < 500: arriving must stay worth more than never arriving (auvjax.task.rewards)")
        for name in RANDOMIZE_FIELDS:
            if not 0 <= getattr(self, name) < 1:
                raise ConfigError(f"env.{name} is a relative range r (factors in [1 - r, 1 + r]): it must lie in "
                                  f"[0, 1), got {getattr(self, name)}")
        if not 0 <= self.sensor_noise_low <= self.sensor_noise_high:
            raise ConfigError("env.sensor_noise_low must satisfy 0 <= low <= high")
        if not 0 <= self.action_noise_low <= self.action_noise_high:
            raise ConfigError("env.action_noise_low must satisfy 0 <= low <= high")


@dataclasses.dataclass(frozen=True)
class PidConfig:
    """The UUV Simulator MIMO PID and thruster manager (docs/task.md §5, docs/vehicle.md §4-§5)."""

    max_thrust: float = 1540.0
    """Thruster-manager per-thruster clip [N]; the study's softer PID uses 1000."""
    wrench_saturation: float = 5000.0
    """Per-component clip of the PID wrench [N, N m] (hard-coded 5000 in the UUV Simulator)."""
    pitch_error: Literal["faithful", "corrected"] = "faithful"
    """Pitch-error formula: the UUV Simulator's (uses R32, a quirk) or the corrected one (R31)."""
    point_pitch: bool = False
    """If true the pitch reference also points the vehicle at the waypoint (trajectory: along the line); default 0 as in the planner."""  # noqa: E501 (one-line --help text)
    guidance: Literal["trajectory", "setpoint"] = "trajectory"
    """trajectory = the study's: a point moving along the start-to-waypoint line at max_forward_speed (go_to, lipb); setpoint = the waypoint itself."""  # noqa: E501 (one-line --help text)
    max_forward_speed: float = 1.0
    """trajectory: speed of the reference point along the line [m/s] (the local planner's ~max_forward_speed default)."""  # noqa: E501 (one-line --help text)
    ticks_per_step: int = 1
    """Controller ticks per env step, each on a fresh measurement: 1 = 10 Hz at the 0.1 s step; 2 = 20 Hz, the rate of the study's PID (its pose callback)."""  # noqa: E501 (one-line --help text)

    def __post_init__(self):
        check_types(self, "pid")
        if not self.max_thrust > 0 or not self.wrench_saturation > 0:
            raise ConfigError("pid.max_thrust and pid.wrench_saturation must be > 0")
        if not self.max_forward_speed > 0:
            raise ConfigError(f"pid.max_forward_speed must be > 0 [m/s], got {self.max_forward_speed}")
        if not 1 <= self.ticks_per_step <= 10:
            raise ConfigError(f"pid.ticks_per_step must be in 1..10 (controller ticks per env step), got "
                              f"{self.ticks_per_step}")
