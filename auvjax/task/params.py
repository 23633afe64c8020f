"""The task's parameters: `EnvParams`, built from an `EnvConfig` by `make_env_params` (docs/task.md §2).

Traced numbers (the waypoint box, noise ranges, currents, rewards' weights, the vehicle) and the
static, shape- or branch-changing choices (observation variant, reward, integrator, episode
length, noise and current models, which sensors the PID reads, the waypoint box's kind).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from flax import struct

from auvjax.config import RANDOMIZE_FIELDS, ConfigError, EnvConfig
from auvjax.task import observations
from auvjax.types import Array
from auvjax.vehicles import Vehicle, load_vehicle


@struct.dataclass
class EnvParams:
    """Task parameters: traced numbers plus the static (shape- or branch-changing) choices."""

    vehicle: Vehicle  # its physics traced (the randomisation replaces them per episode), the rest static
    start_position: Array  # (3,) world ENU [m]
    waypoint_low: Array  # (3,) lower corner of the waypoint box [m]
    waypoint_high: Array  # (3,) upper corner [m]
    waypoint_step: Array  # () the code box's grid [m] (the text box is continuous)
    waypoint_y_min_abs: Array  # () the code box's |y| >= this [m]
    z_min: Array  # () collision below this depth [m]
    z_max: Array  # () collision above this [m]
    xy_limit: Array  # () collision if |x| or |y| exceeds this (inf on the hard task) [m]
    success_radius: Array  # () [m]
    sensor_noise_low: Array  # () [channel unit]
    sensor_noise_high: Array
    action_noise_low: Array  # () fraction of max_command_rad_s
    action_noise_high: Array
    current_speed_max: Array  # () [m/s]
    current_angle_max: Array  # () [rad]
    gm_speed_mu: Array  # () Gauss-Markov decay [1/s]
    gm_speed_noise: Array  # () per control step [m/s]
    gm_angle_mu: Array
    gm_angle_noise: Array  # () per control step [rad]
    max_command_rad_s: Array  # () action scale [rad/s]
    max_speed: Array  # () divergence guard [m/s]
    potential_scale: Array  # () c of the potential reward's Phi = -c d [reward per m]
    shaping_gamma: Array  # () gamma of the potential reward's shaping (the learner's discount)
    energy_weight: Array  # () potential reward's cost per unit of ||u|| [reward per rad/s]
    failure_penalty: Array  # () potential reward's cost of a collision, divergence or invalid action
    boundary_scale: Array  # () k of the potential reward's depth potential -k max(0, m - h) [reward per m]
    boundary_margin: Array  # () m of the depth potential [m]
    vehicle_ranges: Array  # (7,) relative ranges of the domain randomisation (auvjax.task.randomization.GROUPS)
    edge_waypoint_fraction: Array  # () share of resets with the waypoint's z within success_radius of the box's top
    # or bottom (a training distribution, TrainConfig.edge_waypoint_fraction; 0: uniform in the box, the task's)
    observation: str = struct.field(pytree_node=False)
    reward: str = struct.field(pytree_node=False)
    control_dt: float = struct.field(pytree_node=False)
    substeps: int = struct.field(pytree_node=False)
    integrator: str = struct.field(pytree_node=False)
    max_steps: int = struct.field(pytree_node=False)
    noise_distribution: str = struct.field(pytree_node=False)
    noise_period: int = struct.field(pytree_node=False)
    current_model: str = struct.field(pytree_node=False)
    current_period: int = struct.field(pytree_node=False)
    randomize_vehicle: bool = struct.field(pytree_node=False)  # any range > 0: every episode draws its vehicle
    controller_sensors: str = struct.field(pytree_node=False, default="channels")  # "odometry" | "channels"
    waypoint_box: str = struct.field(pytree_node=False, default="code")  # EnvConfig.waypoint_box: "code" | "text"
    success_end: str = struct.field(pytree_node=False, default="terminal")  # EnvConfig.success_end
    reward_distance: str = struct.field(pytree_node=False, default="true")  # EnvConfig.reward_distance
    prev_action: str = struct.field(pytree_node=False, default="command")  # EnvConfig.prev_action

    @property
    def num_thrusters(self) -> int:
        """The vehicle's actuator count: the action dimension."""
        return self.vehicle.actuators.count

    @property
    def obs_dim(self) -> int:
        return observations.observation_size(self.observation, self.num_thrusters)


def make_env_params(config: EnvConfig) -> EnvParams:
    """EnvParams of a config, with the `Vehicle` its `vehicle` names (`auvjax.vehicles.load_vehicle`, built once).

    The task's geometry is the vehicle's (`Vehicle.task`): the start, the waypoint box's half
    width (simple, hard) and depth range (also the collision planes), the simple task's x/y
    collision limit (the hard task has none) and the published code's box, which
    `config.waypoint_box` picks ("code") over the thesis text's uniform box ("text").
    """
    f32 = lambda x: jnp.asarray(x, jnp.float32)
    vehicle = load_vehicle(config.vehicle)
    limit = vehicle.actuators.command_limit
    if config.max_command_rad_s > limit * (1 + 1e-6):
        raise ConfigError(f"env.max_command_rad_s must be at most the thrusters' limit {limit:.2f} rad/s "
                          f"(the {vehicle.name}'s max_thrust), got {config.max_command_rad_s}")
    task = vehicle.task
    half = task.half_width(config.task)
    z_min, z_max = task.depth_range
    if config.waypoint_box == "code":  # the published code's box (docs/task.md §2): the tables' box
        low, high = [-half, -half, task.code_box_z_range[0]], [half, half, task.code_box_z_range[1]]
    else:  # the thesis text's: uniform in x, y and the whole depth range
        low, high = [-half, -half, z_min], [half, half, z_max]
    return EnvParams(
        vehicle=vehicle,
        start_position=f32(task.start_position),
        waypoint_low=f32(low),
        waypoint_high=f32(high),
        waypoint_step=f32(task.code_box_step),
        waypoint_y_min_abs=f32(task.code_box_y_min_abs),
        z_min=f32(z_min),
        z_max=f32(z_max),
        xy_limit=f32(math.inf if config.task == "hard" or not config.xy_collisions else task.xy_limit_simple),
        success_radius=f32(config.success_radius),
        sensor_noise_low=f32(config.sensor_noise_low),
        sensor_noise_high=f32(config.sensor_noise_high),
        action_noise_low=f32(config.action_noise_low),
        action_noise_high=f32(config.action_noise_high),
        current_speed_max=f32(config.current_speed_max if config.current_model != "none" else 0.0),
        current_angle_max=f32(config.current_angle_max),
        gm_speed_mu=f32(config.gm_speed_mu),
        gm_speed_noise=f32(config.gm_speed_noise),
        gm_angle_mu=f32(config.gm_angle_mu),
        gm_angle_noise=f32(config.gm_angle_noise),
        max_command_rad_s=f32(config.max_command_rad_s),
        max_speed=f32(config.max_speed),
        potential_scale=f32(config.potential_scale),
        shaping_gamma=f32(config.shaping_gamma),
        energy_weight=f32(config.energy_weight),
        failure_penalty=f32(config.failure_penalty),
        boundary_scale=f32(config.boundary_scale),
        boundary_margin=f32(config.boundary_margin),
        vehicle_ranges=f32([getattr(config, name) for name in RANDOMIZE_FIELDS]),
        edge_waypoint_fraction=f32(0.0),
        observation=config.observation,
        reward=config.reward,
        control_dt=float(config.control_dt),
        substeps=int(config.substeps),
        integrator=config.integrator,
        max_steps=int(config.max_steps),
        noise_distribution=config.noise_distribution,
        noise_period=int(config.noise_period),
        current_model=config.current_model,
        current_period=int(config.current_period),
        randomize_vehicle=any(getattr(config, name) > 0 for name in RANDOMIZE_FIELDS),
        controller_sensors=config.controller_sensors,
        waypoint_box=config.waypoint_box,
        success_end=config.success_end,
        reward_distance=config.reward_distance,
        prev_action=config.prev_action,
    )

