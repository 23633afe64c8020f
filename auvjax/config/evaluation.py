"""`evaluate.py`'s options: `EvalConfig` (docs/task.md §6)."""

from __future__ import annotations

import dataclasses
from typing import Literal

from auvjax.config.checks import ConfigError, check_types
from auvjax.config.env import EnvConfig, PidConfig


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """`evaluate.py`: paired test episodes and their outputs."""

    policy: Literal["pid", "autopilot"] = "pid"
    """Baseline controller: pid = the thruster vehicles' MIMO PID; autopilot = a fin vehicle's line-of-sight guidance with its heading and depth autopilots (docs/vehicles.md §9)."""  # noqa: E501 (one-line --help text)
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
    animate: int = 0
    """Also write episode_N.gif for this many episodes from --example-episode on: each controller's 3D path, the line, the waypoint's sphere and the thrusters' commands (0: none)."""  # noqa: E501 (one-line --help text)
    model: str | None = None
    """SAC of a train.py run to compare with the PID: RUN_DIR (best validated model), RUN_DIR:N, RUN_DIR:latest."""
    member: int = 0
    """Which member of a multi-seed run --model loads (index into its seeds; with a grid, into its members; was --model-seed)."""  # noqa: E501 (one-line --help text)
    all_seeds: bool = False
    """With --model RUN_DIR: every member's model, one column each, and 95 % bootstrap intervals across seeds (per grid setting)."""  # noqa: E501 (one-line --help text)
    ensemble: bool = False
    """With --model RUN_DIR: one column "SAC ensemble", every seed's model (as --model selects each) acting as one controller that sends the mean of their commands (after the seeds' columns with --all-seeds)."""  # noqa: E501 (one-line --help text)
    stochastic: bool = False
    """The SAC samples its actions instead of acting with its mean action."""
    other_vehicle: bool = False
    """Fly --model's SAC on --vehicle although it was trained on another vehicle file with as many thrusters (a controller trained on a fitted or a nominal file, flown on the true vehicle); off: such a model is refused."""  # noqa: E501 (one-line --help text)
    mission: Literal["none", "fixed", "random", "decompose"] = "none"
    """Episodes as waypoint missions (auvjax.task.missions): none = the direct task; fixed = --mission-waypoints or --mission-file in every episode; random = --mission-legs waypoints drawn in the task box; decompose = each episode's own waypoint through intermediate ones every --leg-length m (thesis §6.5, docs/task.md §7)."""  # noqa: E501 (one-line --help text)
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
        check_types(self, "eval")
        if self.episodes < 1 or self.chunk < 1:
            raise ConfigError("eval.episodes and eval.chunk must be >= 1")
        if not 0 <= self.example_episode < self.episodes:
            raise ConfigError("eval.example_episode must be in [0, episodes)")
        if self.animate < 0 or self.example_episode + self.animate > self.episodes:
            raise ConfigError(f"eval.animate must be in [0, episodes - example_episode] = "
                              f"[0, {self.episodes - self.example_episode}], got {self.animate}")
        if self.member < 0:
            raise ConfigError("eval.member must be >= 0")
        if self.all_seeds and self.model is None:
            raise ConfigError("eval.all_seeds needs --model RUN_DIR (the run whose seeds are evaluated)")
        if self.ensemble and self.model is None:
            raise ConfigError("eval.ensemble needs --model RUN_DIR (the run whose seeds act together)")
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
