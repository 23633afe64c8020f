"""Frozen configuration dataclasses: the single source of truth for every option.

Each field's docstring (one line, with its unit) becomes the `--help` text of the
command-line tools through tyro. YAML presets in `configs/` map field-for-field onto
these classes; `load_yaml` rejects unknown keys with a message naming them.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import types
import typing
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import tyro
import yaml

from auvjax.dynamics.vehicle import max_propeller_command
from auvjax.observations import OBSERVATION_NAMES


class ConfigError(ValueError):
    """A configuration value or key is invalid."""


# EnvConfig's domain-randomisation ranges, in auvjax.randomization.GROUPS order.
RANDOMIZE_FIELDS = ("randomize_mass", "randomize_added_mass", "randomize_damping", "randomize_buoyancy",
                    "randomize_center_of_buoyancy", "randomize_thruster_gain", "randomize_thruster_lag")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """The waypoint task of the study (docs/task.md §2-§4)."""

    task: Literal["simple", "hard", "published_box"] = "simple"
    """Waypoint box: simple = x,y in [-20, 20] (plus |x|,|y| > 30 collision); hard = x,y in [-50, 50]; published_box = simple with the published code's integer waypoints (x -20..20, |y| 5..20, z -40..-10)."""  # noqa: E501 (one-line --help text)
    observation: str = "full_sin_cos"
    """Observation variant by name: one of auvjax.observations.OBSERVATION_NAMES (docs/task.md §4; full_sin_cos: full, angles as sin, cos)."""  # noqa: E501 (one-line --help text)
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
    the thrusters' limit (about 240.85 rad/s, the 1540 N of the thruster manager), to which the env
    clips every command, whoever sends it."""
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
        _check_types(self, "env")
        if self.observation not in OBSERVATION_NAMES:
            raise ConfigError(
                f"unknown observation variant {self.observation!r}; choose one of {', '.join(OBSERVATION_NAMES)}"
            )
        for name in ("control_dt", "success_radius", "max_command_rad_s", "max_speed"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"env.{name} must be > 0, got {getattr(self, name)}")
        limit = max_propeller_command()
        if self.max_command_rad_s > limit:
            raise ConfigError(f"env.max_command_rad_s must be at most the thrusters' limit {limit:.2f} rad/s "
                              f"(1540 N), got {self.max_command_rad_s}")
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
                              "must be < 500: arriving must stay worth more than never arriving (auvjax.rewards)")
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
        _check_types(self, "pid")
        if not self.max_thrust > 0 or not self.wrench_saturation > 0:
            raise ConfigError("pid.max_thrust and pid.wrench_saturation must be > 0")
        if not self.max_forward_speed > 0:
            raise ConfigError(f"pid.max_forward_speed must be > 0 [m/s], got {self.max_forward_speed}")
        if not 1 <= self.ticks_per_step <= 10:
            raise ConfigError(f"pid.ticks_per_step must be in 1..10 (controller ticks per env step), got "
                              f"{self.ticks_per_step}")


@dataclasses.dataclass(frozen=True)
class SacConfig:
    """SAC v1 with a value network (Haarnoja et al. 2018; docs/task.md §5), or v2 / v3 (Haarnoja et al. 2018b)."""

    algorithm: Literal["v1", "v2", "v3"] = "v1"
    """v1: Q, V and target V (the study's); v2: twin Q and target Qs, no V; v3: v2 with a learned temperature."""
    target_entropy: float = -6.0
    """v3: the entropy the learned temperature steers the policy to [nats] (-action dim, the paper's choice)."""
    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layer widths of every network."""
    leaky_relu_slope: float = 0.01
    """Negative slope of the leaky ReLU activations."""
    init_scale: float = 3e-3
    """All weights and biases start uniform in [-init_scale, init_scale]."""
    learning_rate: float = 3e-4
    """Adam learning rate of the value, Q and policy networks."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.005
    """Polyak rate of the target value network."""
    alpha: float = 0.025
    """Entropy temperature (1 / reward range = 1/40); v3: its initial value."""
    batch_size: int = 512
    """Minibatch size of one gradient update (the study's: 256, configs/study_sac_v1.yaml)."""
    buffer_size: int = 500_000
    """Replay capacity [transitions] (the study: up to 5e6); each checkpoint stores it (114 MiB/seed at obs_dim 26)."""
    log_std_min: float = -20.0
    """Lower clamp of the policy log standard deviation."""
    log_std_max: float = 2.0
    """Upper clamp of the policy log standard deviation."""
    batch_norm: bool = False
    """Batch normalisation in all three networks (study §6.4.3: eps 1e-5, scale 1, offset 0)."""
    input_length_scale: float = 10.0
    """Every net divides the observation's positions, position errors and distance by this [m] (1: raw metres)."""

    def __post_init__(self):
        _check_types(self, "sac")
        if self.batch_size < 1 or self.buffer_size < self.batch_size:
            raise ConfigError("sac.buffer_size must be >= sac.batch_size >= 1")
        if not 0 < self.tau <= 1 or not 0 <= self.gamma < 1:
            raise ConfigError("sac.tau must be in (0, 1] and sac.gamma in [0, 1)")
        if not self.input_length_scale > 0 or not math.isfinite(self.input_length_scale):
            raise ConfigError(f"sac.input_length_scale must be a finite number > 0 [m], got {self.input_length_scale}")
        if not self.learning_rate > 0 or not math.isfinite(self.learning_rate):
            raise ConfigError(f"sac.learning_rate must be a finite number > 0, got {self.learning_rate}")
        if not (self.alpha > 0 if self.algorithm == "v3" else self.alpha >= 0) or not math.isfinite(self.alpha):
            raise ConfigError(f"sac.alpha must be {'> 0 (v3 learns log alpha)' if self.algorithm == 'v3' else '>= 0'}"
                              f", got {self.alpha}")


# train.py's default: a validated model every 100 episodes.
DEFAULT_CHECKPOINTS = tuple(range(100, 5001, 100))


# Role of each TrainConfig field, declared on the field (metadata "role"); `program_key` and
# `resumable_fields` are derived from it.
PROGRAM = types.MappingProxyType({"role": "program"})
"""Shapes the compiled trainer: part of the compile-cache key (`program_key`); a resume keeps it."""
RUN = types.MappingProxyType({"role": "run"})
"""A value of this run only (seeds, sweeps, validation episodes): not in the compile-cache key; a resume keeps it."""
RESUMABLE = types.MappingProxyType({"role": "resumable"})
"""Like RUN, and a resumed run may change it (length, schedule, time limit, folder)."""
FIELD_ROLES = ("program", "run", "resumable")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """`train.py`: batched SAC v1 training on CPU (docs/task.md §5-§6)."""

    seed: int = dataclasses.field(default=0, metadata=RUN)
    """Seed of the first training run; run i of --num-seeds uses seed + i."""
    num_seeds: Annotated[int, tyro.conf.arg(aliases=("--seeds",))] = dataclasses.field(default=1, metadata=RUN)
    """Independent seeds trained at once in one compiled program (vmap); also --seeds."""
    num_envs: int = dataclasses.field(default=128, metadata=PROGRAM)
    """Environments stepped in parallel per seed."""
    updates_per_iteration: int = dataclasses.field(default=4, metadata=PROGRAM)
    """Gradient updates after each vector step (num_envs transitions)."""
    learning_starts: int = dataclasses.field(default=5000, metadata=PROGRAM)
    """Transitions in the buffer before the first gradient update."""
    random_steps: int = dataclasses.field(default=5000, metadata=PROGRAM)
    """Transitions collected with uniform random actions before the policy acts."""
    total_episodes: int = dataclasses.field(default=5000, metadata=RESUMABLE)
    """Stop after this many completed episodes (per seed)."""
    iterations_per_chunk: int = dataclasses.field(default=250, metadata=PROGRAM)
    """Iterations per jitted chunk; the Python loop logs and checkpoints between chunks."""
    demonstrations: Literal["none", "pid_only", "bootstrap"] = dataclasses.field(default="none", metadata=PROGRAM)
    """Learning from the PID (study §6.4.2/§6.4.4): pid_only = the PID drives every training episode; bootstrap = the first demonstration_episodes."""  # noqa: E501 (one-line --help text)
    demonstration_episodes: int = dataclasses.field(default=600, metadata=PROGRAM)
    """bootstrap: PID episodes (per seed) before the buffer is emptied and the SAC drives, keeping its parameters."""
    demonstration_max_thrust: float = dataclasses.field(default=1540.0, metadata=PROGRAM)
    """The demonstrating PID's per-thruster clip [N]; the study's softer PID trains at 1000 (tests at 1540)."""
    edge_waypoint_fraction: float = dataclasses.field(default=0.0, metadata=PROGRAM)
    """Share of training episodes whose waypoint lies within success_radius of the box's top or bottom (half each), where the sphere crosses a collision plane; validation and tests keep the uniform box."""  # noqa: E501 (one-line --help text)
    grid: tuple[str, ...] = dataclasses.field(default=(), metadata=RUN)
    """Per-member hyperparameters, FIELD=V1,V2,... (GRID_FIELDS: sac.alpha, sac.learning_rate, sac.tau, sac.gamma, sac.target_entropy, env reward weights): every combination of the lists, each with all --seeds seeds, trains in the one program."""  # noqa: E501 (one-line --help text)
    checkpoint_episodes: tuple[int, ...] = dataclasses.field(default=DEFAULT_CHECKPOINTS, metadata=RESUMABLE)
    """Save "model N" at the first chunk boundary after N completed episodes."""
    validation_episodes: int = dataclasses.field(default=200, metadata=RUN)
    """Held-out episodes on which every checkpoint is validated (mean action, all seeds) for model selection."""
    validation_seed: int = dataclasses.field(default=0, metadata=RUN)
    """Seed of the validation episodes (auvjax.validation.validation_keys: disjoint from every test episode)."""
    max_minutes: float | None = dataclasses.field(default=None, metadata=RESUMABLE)
    """Stop (checkpoint, validation, summary) after this many minutes of this command's wall clock (None: no limit)."""
    out_dir: str = dataclasses.field(default="runs/train", metadata=RESUMABLE)
    """Run folder: config, versions, metrics, validation, figures, checkpoints."""
    resume: bool = dataclasses.field(default=False, metadata=RESUMABLE)
    """Continue the run in out_dir from its latest checkpoint."""
    tensorboard: bool = dataclasses.field(default=False, metadata=RESUMABLE)
    """Also write TensorBoard event files to out_dir/tensorboard, one run per seed (extra [tensorboard])."""
    env: EnvConfig = dataclasses.field(default_factory=EnvConfig, metadata=PROGRAM)
    sac: SacConfig = dataclasses.field(default_factory=SacConfig, metadata=PROGRAM)

    def __post_init__(self):
        _check_types(self, "train")
        if self.max_minutes is not None and not 0 < self.max_minutes < math.inf:
            raise ConfigError(f"train.max_minutes must be a finite number of minutes > 0 or null (no limit), "
                              f"got {self.max_minutes}")
        for name in ("num_seeds", "num_envs", "updates_per_iteration", "total_episodes", "iterations_per_chunk",
                     "validation_episodes", "demonstration_episodes"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"train.{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.edge_waypoint_fraction < 1:
            raise ConfigError(f"train.edge_waypoint_fraction must be in [0, 1), got {self.edge_waypoint_fraction}")
        if self.edge_waypoint_fraction > 0 and self.env.task == "published_box":
            raise ConfigError("train.edge_waypoint_fraction weights the uniform box's depths; the published_box task "
                              "draws its own integer waypoints (use 0)")
        if not self.demonstration_max_thrust > 0:
            raise ConfigError(f"train.demonstration_max_thrust must be > 0 [N], got {self.demonstration_max_thrust}")
        if self.learning_starts < self.sac.batch_size:
            raise ConfigError("train.learning_starts must be >= sac.batch_size")
        if self.env.reward == "potential" and not self.sac.gamma <= self.env.shaping_gamma <= 1:
            raise ConfigError(f"env.shaping_gamma ({self.env.shaping_gamma}) must lie in [sac.gamma, 1] = "
                              f"[{self.sac.gamma}, 1]: sac.gamma is exact potential-based shaping; a larger value "
                              "adds a cost per step for the distance left (it can only make arriving pay more); "
                              "a smaller one would pay the learner for staying away")
        if self.num_envs > self.sac.buffer_size:
            raise ConfigError("train.num_envs must be <= sac.buffer_size")
        if any(n < 1 for n in self.checkpoint_episodes):
            raise ConfigError(f"train.checkpoint_episodes must all be >= 1 (episodes completed), "
                              f"got {list(self.checkpoint_episodes)}")
        if self.sac.algorithm == "v3" and "sac.alpha" in dict(parse_grid(self.grid)):
            raise ConfigError("train.grid: v3 learns its temperature (sac.alpha is only its start, fixed at init); "
                              "vary sac.target_entropy instead")
        for setting in grid_settings(self):  # each setting must make a valid config (e.g. shaping_gamma >= gamma)
            if setting:
                try:
                    with_values(self, setting)
                except ConfigError as error:
                    raise ConfigError(f"train.grid setting {format_setting(setting)}: {error}") from None


# The float fields a member of one program may set apart from the others (`TrainConfig.grid`):
# none changes a shape or a branch of the compiled trainer, so all are traced inputs of its chunk
# (`auvjax.sac.trainer.MemberParams`). The env fields are the potential reward's weights; they
# shape training only (validation and tests measure success and energy, not reward).
GRID_FIELDS = ("sac.alpha", "sac.learning_rate", "sac.tau", "sac.gamma", "sac.target_entropy",
               "env.potential_scale", "env.shaping_gamma", "env.energy_weight", "env.failure_penalty",
               "env.boundary_scale", "env.boundary_margin")


def parse_grid(entries: tuple[str, ...]) -> tuple[tuple[str, tuple[float, ...]], ...]:
    """((field, values), ...) of TrainConfig.grid's `FIELD=V1,V2,...` entries; ConfigError naming a bad one."""
    parsed: list[tuple[str, tuple[float, ...]]] = []
    for entry in entries:
        name, sep, text = (part.strip() for part in str(entry).partition("="))
        if not sep or not name:
            raise ConfigError(f"train.grid entry {entry!r} must read FIELD=V1,V2,... (e.g. sac.alpha=0.01,0.1)")
        if name not in GRID_FIELDS:
            raise ConfigError(f"train.grid: {name!r} cannot differ between the members of one program; "
                              f"choose from {', '.join(GRID_FIELDS)}")
        if name in dict(parsed):
            raise ConfigError(f"train.grid names {name} twice; give all its values in one entry")
        try:
            values = tuple(float(value) for value in text.split(","))
        except ValueError:
            raise ConfigError(f"train.grid: the values of {name} must be numbers separated by commas, "
                              f"got {text!r}") from None
        if not all(math.isfinite(value) for value in values):
            raise ConfigError(f"train.grid: the values of {name} must be finite, got {text!r}")
        parsed.append((name, values))
    return tuple(parsed)


def grid_settings(config: TrainConfig) -> list[dict[str, float]]:
    """The settings of config.grid: every combination of its lists, the last varying fastest ([{}] without one)."""
    grid = parse_grid(config.grid)
    names = [name for name, _ in grid]
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*(values for _, values in grid))]


def format_setting(setting: Mapping[str, float]) -> str:
    """`sac.alpha=0.01 env.energy_weight=0.003` ('' for the config's own values)."""
    return " ".join(f"{name}={value:g}" for name, value in setting.items())


def with_values(config: TrainConfig, setting: Mapping[str, float]) -> TrainConfig:
    """`config` with a grid setting's values in place ({"sac.alpha": 0.1} sets config.sac.alpha) and no grid."""
    groups: dict[str, dict[str, float]] = {}
    for name, value in setting.items():
        group, field = name.split(".")
        groups.setdefault(group, {})[field] = value
    nested = {group: dataclasses.replace(getattr(config, group), **fields) for group, fields in groups.items()}
    return dataclasses.replace(config, grid=(), **nested)


@dataclasses.dataclass(frozen=True)
class Member:
    """One member of a training program: a grid setting and a seed (members = settings x seeds)."""

    index: int  # position on the program's member axis
    seed: int
    setting: dict[str, float]  # {} without a grid
    config: TrainConfig  # the single-seed config the member trains as (its values in place, no grid)

    @property
    def label(self) -> str:
        """`seed 3` or `seed 3, sac.alpha=0.1` (figures, logs, evaluation columns)."""
        return f"seed {self.seed}" + (f", {format_setting(self.setting)}" if self.setting else "")


def members(config: TrainConfig) -> list[Member]:
    """The program's members, setting-major: member m trains setting m // num_seeds with seed seed + m % num_seeds.

    Every setting sees the same seeds, so settings are compared on the same initial networks and
    the same training episodes (seed and setting vary independently).
    """
    return [Member(index=s * config.num_seeds + k, seed=config.seed + k, setting=setting,
                   config=dataclasses.replace(with_values(config, setting), seed=config.seed + k, num_seeds=1))
            for s, setting in enumerate(grid_settings(config)) for k in range(config.num_seeds)]


def resumable_fields() -> tuple[str, ...]:
    """Names of the TrainConfig fields a resumed run may change (role "resumable"), in declaration order."""
    return tuple(f.name for f in dataclasses.fields(TrainConfig) if f.metadata["role"] == "resumable")


def program_key(config: TrainConfig) -> TrainConfig:
    """`config` with every field that does not shape the compiled trainer (role "run" or "resumable") at its default.

    Two configs with the same key compile to the same programs: the key of the compile cache.
    """
    defaults = TrainConfig()
    return dataclasses.replace(config, **{f.name: getattr(defaults, f.name) for f in dataclasses.fields(TrainConfig)
                                          if f.metadata["role"] != "program"})


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """`evaluate.py`: paired test episodes and their outputs."""

    policy: Literal["pid"] = "pid"
    """Controller to evaluate."""
    episodes: int = 500
    """Number of test episodes (paired across controllers)."""
    seed: int = 0
    """Seed of the test episodes (waypoints, start yaws, currents, noise)."""
    out_dir: str = "runs/eval"
    """Run folder for the table (JSON, CSV) and figures."""
    chunk: int = 100
    """Episodes simulated per jitted call (memory vs progress granularity)."""
    example_episode: int = 0
    """Index of the episode drawn in the figures."""
    model: str | None = None
    """SAC of a train.py run to compare with the PID: RUN_DIR (best validated model), RUN_DIR:N, RUN_DIR:latest."""
    model_seed: int = 0
    """Which member of a multi-seed run --model loads (index into its seeds; with a grid, into its members)."""
    all_seeds: bool = False
    """With --model RUN_DIR: every member's model, one column each, and 95 % bootstrap intervals across seeds (per grid setting)."""  # noqa: E501 (one-line --help text)
    stochastic: bool = False
    """The SAC samples its actions instead of acting with its mean action."""
    mission: Literal["none", "fixed", "random", "decompose"] = "none"
    """Episodes as waypoint missions (auvjax.missions): none = the direct task; fixed = --mission-waypoints or --mission-file in every episode; random = --mission-legs waypoints drawn in the task box; decompose = each episode's own waypoint through intermediate ones every --leg-length m (study §6.5)."""  # noqa: E501 (one-line --help text)
    mission_waypoints: tuple[float, ...] = ()
    """fixed: x y z of each waypoint in order, world ENU [m] (z up, negative below the surface)."""
    mission_file: str | None = None
    """fixed: a YAML file `waypoints: [[x, y, z], ...]` [m] (instead of --mission-waypoints)."""
    mission_legs: int = 3
    """random: waypoints per mission."""
    leg_length: float = 25.0
    """decompose: spacing of the intermediate waypoints along the straight line [m]."""
    mission_max_steps: int = 0
    """Time limit of a whole mission [steps] (a timeout at that step, whatever leg is flown); 0 = none, each leg keeps env.max_steps."""  # noqa: E501 (one-line --help text)
    env: EnvConfig = dataclasses.field(default_factory=EnvConfig)
    pid: PidConfig = dataclasses.field(default_factory=PidConfig)

    def __post_init__(self):
        _check_types(self, "eval")
        if self.episodes < 1 or self.chunk < 1:
            raise ConfigError("eval.episodes and eval.chunk must be >= 1")
        if not 0 <= self.example_episode < self.episodes:
            raise ConfigError("eval.example_episode must be in [0, episodes)")
        if self.model_seed < 0:
            raise ConfigError("eval.model_seed must be >= 0")
        if self.all_seeds and self.model is None:
            raise ConfigError("eval.all_seeds needs --model RUN_DIR (the run whose seeds are evaluated)")
        given = (self.mission_waypoints != (), self.mission_file is not None)
        if self.mission == "fixed" and sum(given) != 1:
            raise ConfigError("eval.mission fixed needs exactly one of --mission-waypoints X Y Z ... "
                              "and --mission-file FILE.yaml")
        if self.mission != "fixed" and any(given):
            raise ConfigError("--mission-waypoints and --mission-file need --mission fixed")
        if len(self.mission_waypoints) % 3:
            raise ConfigError(f"eval.mission_waypoints must be x y z triples, got {len(self.mission_waypoints)} "
                              "numbers")
        if self.mission_legs < 1 or not self.leg_length > 0:
            raise ConfigError("eval.mission_legs must be >= 1 and eval.leg_length > 0")
        if self.mission_max_steps < 0 or (self.mission_max_steps and self.mission == "none"):
            raise ConfigError(f"eval.mission_max_steps must be >= 0 and needs a --mission, got "
                              f"{self.mission_max_steps} with mission {self.mission!r}")


def _describe(hint: Any) -> str:
    """What a value of type `hint` must be, in words (for error messages)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:
        return f"a list of {_describe(args[0]).removeprefix('a ').removeprefix('an ')}s"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(arg) if arg is not type(None) else "null" for arg in args)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return f"a mapping of {hint.__name__} fields"
    return {bool: "true or false", int: "an integer", float: "a finite number", str: "a string"}[hint]


def _fits(value: Any, hint: Any) -> bool:
    """Whether `value` is of the config type `hint` (bool is not an int; floats must be finite)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:  # tuple[X, ...]
        return isinstance(value, tuple) and all(_fits(item, args[0]) for item in value)
    if origin in (typing.Union, types.UnionType):
        return any(value is None if arg is type(None) else _fits(value, arg) for arg in args)
    if origin is Literal:
        return True  # the value itself is checked by _check_choices (from _check_types), which lists the choices
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint)


def _check_types(config: Any, prefix: str) -> None:
    """Raise ConfigError naming the first field of `config` whose value is not of its declared type or choices."""
    hints = _type_hints(type(config))  # type: ignore[arg-type]  # a class is hashable
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        if not _fits(value, hints[field.name]):
            raise ConfigError(f"{prefix}.{field.name} must be {_describe(hints[field.name])}, "
                              f"got {value!r} ({type(value).__name__})")
    _check_choices(config)


@functools.cache
def _type_hints(cls: Any) -> dict[str, Any]:  # cached: every config built checks its types
    return typing.get_type_hints(cls)


@functools.cache
def choice_fields(cls: Any) -> dict[str, tuple[Any, ...]]:
    """{field name: allowed values} of a config class's `Literal` fields, read from the annotations."""
    hints = _type_hints(cls)
    return {f.name: typing.get_args(hints[f.name]) for f in dataclasses.fields(cls)
            if typing.get_origin(hints[f.name]) is Literal}


def _check_choices(config: Any) -> None:
    for name, choices in choice_fields(type(config)).items():  # type: ignore[arg-type]
        value = getattr(config, name)
        if value not in choices:
            raise ConfigError(f"unknown {name} {value!r}; choose one of {', '.join(map(str, choices))}")


def from_dict(cls: type, data: dict[str, Any], where: str = "config"):
    """Build a (nested) config dataclass from a dict, rejecting unknown keys by name."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    data = _without_retired_fields(cls, data, where)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"unknown key(s) in {where}: {', '.join(unknown)}; valid keys: {', '.join(fields)}")
    kwargs = {}
    hints = _type_hints(cls)
    for name, value in data.items():
        factory = fields[name].default_factory
        default = factory() if callable(factory) else None
        if dataclasses.is_dataclass(default):
            kwargs[name] = from_dict(type(default), value, f"{where}.{name}")
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        elif isinstance(value, str) and float in (hints[name], *typing.get_args(hints[name])):
            kwargs[name] = _number(value)  # YAML 1.1 reads 3e-4 (no dot) as a string
        else:
            kwargs[name] = value
    return cls(**kwargs)


# Fields older run folders' config.json may hold: read while at their default (empty), else a
# clear error. Their values varied with the seed (member i: seed + i and value i); TrainConfig.grid
# replaced them with settings x seeds.
_RETIRED_FIELDS = {"TrainConfig": {"alpha_per_seed": "sac.alpha", "learning_rate_per_seed": "sac.learning_rate"}}


# Fields added after run folders were first written, with the value the older runs trained with:
# a run's config.json without one reads as that value, not today's default (a preset reads the default).
_ADDED_FIELDS: dict[str, dict[str, Any]] = {"sac": {"input_length_scale": 1.0},
                                            "env": {"controller_sensors": "channels"}}


def run_config_from_dict(data: dict[str, Any], where: str) -> TrainConfig:
    """The TrainConfig of a run folder's config.json; fields it predates take the value it trained with."""
    if isinstance(data, dict):
        data = dict(data)
        for section, added in _ADDED_FIELDS.items():
            stored = data.get(section, {})
            if isinstance(stored, dict):  # anything else: from_dict names the problem
                data[section] = {**added, **stored}
    return from_dict(TrainConfig, data, where=where)


def _without_retired_fields(cls: type, data: dict[str, Any], where: str) -> dict[str, Any]:
    retired = _RETIRED_FIELDS.get(cls.__name__, {})
    for name in sorted(set(data) & set(retired)):
        if data[name]:
            raise ConfigError(f"{where}: {name} (one value per seed) is no longer supported; the grid "
                              f"`grid: [{retired[name]}=V1,V2,...]` trains every value with every seed")
    return {key: value for key, value in data.items() if key not in retired}


def _number(text: str) -> float | str:
    """float(text) where it is one, else text unchanged (the type check then names the field)."""
    try:
        return float(text)
    except ValueError:
        return text


def read_yaml(path: str) -> dict[str, Any]:
    """The mapping in a YAML preset file (empty file: {}); OSError / yaml.YAMLError if unreadable."""
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path} must be a mapping, got {type(data).__name__}")
    return dict(data)


def load_yaml(cls: type, path: str):
    """Load a YAML preset into `cls`; unknown keys are an error."""
    return from_dict(cls, read_yaml(path), where=path)


def to_dict(config) -> dict[str, Any]:
    """Plain-dict form of a config, for writing the resolved config of a run."""
    return dataclasses.asdict(config)
