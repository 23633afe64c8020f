"""The learner's and the training run's options: `SacConfig`, `TrainConfig`, its members (docs/task.md §5-§6)."""

from __future__ import annotations

import dataclasses
import math
import types
from typing import Annotated, Literal

import tyro

from auvjax.config.checks import ConfigError, check_types
from auvjax.config.env import EnvConfig
from auvjax.config.grid import format_setting, grid_settings, parse_grid, with_values


@dataclasses.dataclass(frozen=True)
class SacConfig:
    """SAC v1 with a value network (Haarnoja et al. 2018; docs/task.md §5), or v2 / v3 (Haarnoja et al. 2018b)."""

    algorithm: Literal["v1", "v2", "v3"] = "v1"
    """v1: Q, V and target V (the study's); v2: twin Q and target Qs, no V; v3: v2 with a learned temperature."""
    target_entropy: float = -6.0
    """v3: the entropy the learned temperature steers the policy to [nats] (-action dim, the paper's choice)."""
    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layer widths of every network, each >= 1; none (`--hidden-sizes` with no values) makes every network linear."""  # noqa: E501 (one-line --help text)
    leaky_relu_slope: float = 0.01
    """Negative slope of the leaky ReLU activations."""
    init_scale: float = 3e-3
    """All weights and biases start uniform in [-init_scale, init_scale]."""
    learning_rate: float = 1e-3
    """Adam learning rate of the value, Q and policy networks (the study's: 3e-4)."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.02
    """Polyak rate of the target value network (the study's: 0.005)."""
    alpha: float = 0.025
    """Entropy temperature (1 / reward range = 1/40); v3: its initial value."""
    batch_size: int = 512
    """Minibatch size of one gradient update (the study's: 256, configs/thesis_protocol.yaml)."""
    buffer_size: int = 500_000
    """Replay capacity [transitions] (the study: up to 5e6); each checkpoint stores it (114 MiB/seed at obs_dim 26)."""
    log_std_min: float = -20.0
    """Lower clamp of the policy log standard deviation."""
    log_std_max: float = 2.0
    """Upper clamp of the policy log standard deviation."""
    batch_norm: bool = False
    """Batch normalisation in all three networks (thesis §6.4.3, docs/task.md §5: eps 1e-5, scale 1, offset 0)."""
    critic_layer_norm: bool = False
    """Layer normalisation of each hidden pre-activation of the Q and V nets (eps 1e-5, learnt scale and offset; the study's nets: none)."""  # noqa: E501 (one-line --help text)
    actor_average: float = 0.0
    """Polyak rate of an average of the actor's weights, updated after every update, that validation, the saved models and evaluation use (0: the last weights; exploration always uses them)."""  # noqa: E501 (one-line --help text)
    input_length_scale: float = 10.0
    """Every net divides the observation's positions, position errors and distance by this [m] (1: raw metres)."""
    policy_gradient: Literal["reparameterised", "likelihood_ratio"] = "reparameterised"
    """v1's estimator of J_pi's gradient: reparameterised = through dQ/da (the SAC paper's); likelihood_ratio = grad log pi x (alpha log pi - Q + V) on actions drawn without a gradient path (the published code's; docs/task.md §5)."""  # noqa: E501 (one-line --help text)
    policy_mean_penalty: float = 0.0
    """Adds this x the mean of the policy's squared pre-tanh means to J_pi (the published code's mean_lambda: 1e-3)."""
    policy_log_std_penalty: float = 0.0
    """Adds this x the mean of the policy's squared clamped log standard deviations to J_pi (the published code's std_lambda: 1e-3)."""  # noqa: E501 (one-line --help text)

    def __post_init__(self):
        check_types(self, "sac")
        if any(width < 1 for width in self.hidden_sizes):
            raise ConfigError(f"sac.hidden_sizes must all be >= 1 (a layer of width 0 holds no weights), got "
                              f"{list(self.hidden_sizes)}; give no values for linear networks")
        if self.batch_size < 1 or self.buffer_size < self.batch_size:
            raise ConfigError("sac.buffer_size must be >= sac.batch_size >= 1")
        if not 0 < self.tau <= 1 or not 0 <= self.gamma < 1:
            raise ConfigError("sac.tau must be in (0, 1] and sac.gamma in [0, 1)")
        if not 0 <= self.actor_average <= 1:
            raise ConfigError(f"sac.actor_average must be in [0, 1] (0: no average), got {self.actor_average}")
        if not self.input_length_scale > 0 or not math.isfinite(self.input_length_scale):
            raise ConfigError(f"sac.input_length_scale must be a finite number > 0 [m], got {self.input_length_scale}")
        if self.policy_gradient == "likelihood_ratio" and self.algorithm != "v1":
            raise ConfigError(f"sac.policy_gradient likelihood_ratio needs the value network of v1 (its baseline V), "
                              f"got sac.algorithm {self.algorithm}")
        for name in ("policy_mean_penalty", "policy_log_std_penalty"):
            if not 0 <= getattr(self, name) < math.inf:
                raise ConfigError(f"sac.{name} must be a finite number >= 0, got {getattr(self, name)}")
            if getattr(self, name) > 0 and self.algorithm != "v1":
                raise ConfigError(f"sac.{name} is a term of v1's policy loss (the published code's), got sac.algorithm "
                                  f"{self.algorithm}")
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
    num_envs: int = dataclasses.field(default=256, metadata=PROGRAM)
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
    """Learning from the PID (thesis §6.4.2/§6.4.4, docs/task.md §5): pid_only = the PID drives every training episode; bootstrap = the first demonstration_episodes."""  # noqa: E501 (one-line --help text)
    demonstration_episodes: int = dataclasses.field(default=600, metadata=PROGRAM)
    """bootstrap: PID episodes (per seed) before the buffer is emptied and the SAC drives, keeping its parameters."""
    demonstration_max_thrust: float = dataclasses.field(default=1540.0, metadata=PROGRAM)
    """The demonstrating PID's per-thruster clip [N]; the study's softer PID trains at 1000 (tests at 1540)."""
    stored_action: Literal["policy", "applied"] = dataclasses.field(default="policy", metadata=PROGRAM)
    """The action the replay buffer stores: policy = the one chosen, before the env's actuator noise; applied = the command the thrusters took after it, over max_command_rad_s (the published code's: it pushes the action after adding the noise)."""  # noqa: E501 (one-line --help text)
    edge_waypoint_fraction: float = dataclasses.field(default=0.0, metadata=PROGRAM)
    """Share of training episodes whose waypoint lies within success_radius of the box's top or bottom (half each), where the sphere crosses a collision plane; validation and tests keep the uniform box."""  # noqa: E501 (one-line --help text)
    grid: tuple[str, ...] = dataclasses.field(default=(), metadata=RUN)
    """Per-member hyperparameters, FIELD=V1,V2,... (GRID_FIELDS: sac.alpha, sac.learning_rate, sac.tau, sac.gamma, sac.target_entropy, env reward weights): every combination of the lists, each with all --seeds seeds, trains in the one program."""  # noqa: E501 (one-line --help text)
    checkpoint_episodes: tuple[int, ...] = dataclasses.field(default=DEFAULT_CHECKPOINTS, metadata=RESUMABLE)
    """Save "model N" at the first chunk boundary after N completed episodes."""
    validation_episodes: int = dataclasses.field(default=2000, metadata=RUN)
    """Held-out episodes on which every checkpoint is validated (mean action, all seeds) for model selection and the stop when done; 2000 see a failure rate of 1 in 1000 (the thesis presets: 200)."""  # noqa: E501 (one-line --help text)
    validation_seed: int = dataclasses.field(default=0, metadata=RUN)
    """Seed of the validation episodes (training.validation.validation_keys: disjoint from every test episode)."""
    max_minutes: float | None = dataclasses.field(default=None, metadata=RESUMABLE)
    """Stop (checkpoint, validation, summary) after this many minutes of this command's wall clock (None: no limit)."""
    stop_energy_ratio: float | None = dataclasses.field(default=0.75, metadata=RESUMABLE)
    """Stop when done: end the training once every member has had stop_patience validations in a row with no more failed validation episodes than the PID's and at most this fraction of its mean sum ||u|| (None: train all total_episodes) (auvjax.training.stopping)."""  # noqa: E501 (one-line --help text)
    stop_patience: int = dataclasses.field(default=2, metadata=RESUMABLE)
    """Stop when done: the validations in a row a member must pass (one per checkpoint)."""
    stop_on: Literal["members", "ensemble"] = dataclasses.field(default="members", metadata=RESUMABLE)
    """Stop when done on: members = every member alone; ensemble = the seeds as one controller (the mean of their commands, evaluate.py --ensemble), validated on the same episodes into validation_ensemble.csv at each checkpoint (not with a --grid)."""  # noqa: E501 (one-line --help text)
    out_dir: str = dataclasses.field(default="runs/train", metadata=RESUMABLE)
    """Run folder: config, versions, metrics, validation, figures, checkpoints."""
    resume: bool = dataclasses.field(default=False, metadata=RESUMABLE)
    """Continue the run in out_dir from its latest checkpoint."""
    check_resources: bool = dataclasses.field(default=True, metadata=RESUMABLE)
    """Before compiling, estimate the run's memory and checkpoint disk and refuse one that would not fit (auvjax.training.resources); --no-check-resources skips it."""  # noqa: E501 (one-line --help text)
    tensorboard: bool = dataclasses.field(default=False, metadata=RESUMABLE)
    """Also write TensorBoard event files to out_dir/tensorboard, one run per seed (extra [tensorboard])."""
    env: EnvConfig = dataclasses.field(default_factory=EnvConfig, metadata=PROGRAM)
    sac: SacConfig = dataclasses.field(default_factory=SacConfig, metadata=PROGRAM)

    def __post_init__(self):
        check_types(self, "train")
        if self.max_minutes is not None and not 0 < self.max_minutes < math.inf:
            raise ConfigError(f"train.max_minutes must be a finite number of minutes > 0 or null (no limit), "
                              f"got {self.max_minutes}")
        if self.stop_energy_ratio is not None and not 0 < self.stop_energy_ratio < math.inf:
            raise ConfigError(f"train.stop_energy_ratio must be a finite fraction > 0 of the PID's mean sum ||u|| "
                              f"(e.g. 0.75) or null (no stop), got {self.stop_energy_ratio}")
        for name in ("num_seeds", "num_envs", "updates_per_iteration", "total_episodes", "iterations_per_chunk",
                     "validation_episodes", "demonstration_episodes", "stop_patience"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"train.{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.edge_waypoint_fraction < 1:
            raise ConfigError(f"train.edge_waypoint_fraction must be in [0, 1), got {self.edge_waypoint_fraction}")
        if self.edge_waypoint_fraction > 0 and self.env.waypoint_box == "code":
            raise ConfigError("train.edge_waypoint_fraction weights the uniform box's depths; env.waypoint_box code "
                              "draws the published code's integer waypoints (use 0, or env.waypoint_box text)")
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
