"""Waypoint missions (thesis §6.5, docs/task.md §7): a sequence of waypoints, each active until it is reached.

A mission runs through the one rollout (`rollout.rollout(..., mission=spec)`) with any policy,
SAC or PID. Each leg follows the env's own episode rules: the leg is reached when the vehicle
is within `success_radius` of its waypoint, and the next waypoint becomes active at once (the
observation of that step already shows it); a collision or a divergence ends the mission; the
time limit (`max_steps`) counts per leg (the env's step counter restarts at each leg, so the
noise and current periods restart with it); `MissionSpec.max_steps` adds a limit on the whole
mission (a timeout at that many steps, whatever leg is flown), so a decomposed path can get the
same time as the direct episode. The mission succeeds when its last waypoint is reached. A
policy's carry (the PID's integrators) runs on across legs, as a waypoint follower's does.
A step that reaches a waypoint as it leaves the envelope counts as reaching it (the env's order:
success first); the next leg then ends in a collision at its first step.

Three kinds of mission (`MissionSpec.kind`):
- "fixed": the same waypoints in every episode (a list from the command line or a YAML file);
- "random": `legs` waypoints drawn uniformly in the task's waypoint box per episode;
- "decompose": the episode's own waypoint (the one the direct task would fly to) reached
  through intermediate waypoints every `leg_length` metres along the straight line from the
  start: 50 m at 25 m gives two legs of 25 m (thesis §6.5, docs/task.md §7; "reach 2 x 25 m instead of 50 m").
Missions are padded to `max_legs` waypoints (the last repeated) so that one program runs all.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from auvjax.task import env as env_lib
from auvjax.types import Array, Key

MISSION_STREAM = 0x6D697373  # fold_in tag of a random mission's waypoints, apart from the reset's draws


@dataclasses.dataclass(frozen=True)
class MissionSpec:
    """How each episode's mission is made; static (hashable), so a jitted rollout closes over it."""

    kind: Literal["fixed", "random", "decompose"]
    max_legs: int  # waypoints per mission after padding (the largest number of legs any episode has)
    waypoints: tuple[tuple[float, float, float], ...] = ()  # fixed: world ENU [m]
    leg_length: float = 0.0  # decompose: spacing of the intermediate waypoints [m]
    max_steps: int = 0  # time limit of the whole mission [steps]; 0 = none (each leg keeps the env's max_steps)

    def __post_init__(self):
        if self.kind not in ("fixed", "random", "decompose"):
            raise ValueError(f"unknown mission kind {self.kind!r}; choose fixed, random or decompose")
        if self.max_legs < 1:
            raise ValueError(f"a mission needs at least one leg, got max_legs {self.max_legs}")
        if self.kind == "fixed" and len(self.waypoints) != self.max_legs:
            raise ValueError(f"a fixed mission has max_legs = its {len(self.waypoints)} waypoints, got {self.max_legs}")
        if self.kind == "decompose" and not self.leg_length > 0:
            raise ValueError(f"decompose needs leg_length > 0 [m], got {self.leg_length}")
        if self.max_steps < 0:
            raise ValueError(f"a mission's max_steps must be >= 0 (0 = no mission time limit), got {self.max_steps}")


@struct.dataclass
class Mission:
    """One episode's mission."""

    waypoints: Array  # (max_legs, 3) world ENU [m], padded with the last waypoint
    num_legs: Array  # () int32, in 1..max_legs


def single(waypoint: Array) -> Mission:
    """The direct task as a one-leg mission."""
    return Mission(waypoints=waypoint[None], num_legs=jnp.ones((), jnp.int32))


def fixed(waypoints: Array) -> Mission:
    """The same waypoints (M, 3) [m] in order."""
    return Mission(waypoints=jnp.asarray(waypoints, jnp.float32), num_legs=jnp.asarray(waypoints.shape[0], jnp.int32))


def decompose(start: Array, goal: Array, leg_length: float, max_legs: int) -> Mission:
    """Waypoints every `leg_length` m on the segment start -> goal (3,) [m], the goal last.

    n = max(1, ceil(|goal - start| / leg_length)) legs: waypoints k * leg_length along the line
    for k = 1..n-1, then the goal; so every leg is leg_length long except the last (at most as long).
    """
    delta = goal - start
    distance = jnp.linalg.norm(delta)
    num_legs = jnp.clip(jnp.ceil(distance / leg_length), 1, max_legs).astype(jnp.int32)
    along = jnp.arange(1, max_legs + 1, dtype=jnp.float32) * leg_length  # (max_legs,) [m] from the start
    points = start + (along / jnp.maximum(distance, 1e-9))[:, None] * delta
    is_goal = jnp.arange(max_legs) >= num_legs - 1
    return Mission(waypoints=jnp.where(is_goal[:, None], goal, points), num_legs=num_legs)


def random_mission(key: Key, params: env_lib.EnvParams, legs: int) -> Mission:
    """`legs` waypoints uniform in the task's waypoint box."""
    unit = jax.random.uniform(key, (legs, 3), jnp.float32)
    return fixed(params.waypoint_low + (params.waypoint_high - params.waypoint_low) * unit)


def build(spec: MissionSpec, key_reset: Key, state: env_lib.EnvState, params: env_lib.EnvParams) -> Mission:
    """The mission of an episode from its reset key and reset state."""
    if spec.kind == "fixed":
        return fixed(jnp.asarray(spec.waypoints, jnp.float32))
    if spec.kind == "random":
        return random_mission(jax.random.fold_in(key_reset, MISSION_STREAM), params, spec.max_legs)
    return decompose(state.start_position, state.waypoint, spec.leg_length, spec.max_legs)


def _with_waypoint(state: env_lib.EnvState, waypoint: Array) -> env_lib.EnvState:
    """`state` heading for `waypoint`: true distance from the vehicle, the leg's step counter at zero."""
    position = jnp.stack(state.vehicle.eta[:3])
    return dataclasses.replace(state, waypoint=waypoint, distance=jnp.linalg.norm(waypoint - position),
                               step=jnp.zeros_like(state.step))


def start(state: env_lib.EnvState, mission: Mission) -> env_lib.EnvState:
    """A reset state flying the mission's first leg."""
    return _with_waypoint(state, mission.waypoints[0])


def advance(result: env_lib.StepResult, leg: Array, mission: Mission,
            params: env_lib.EnvParams) -> tuple[env_lib.StepResult, Array]:
    """After a step of leg `leg`: on reaching a waypoint that is not the last, make the next one active.

    Returns the step's result with the next leg's state and observation (and not terminated)
    where a leg was reached, and the leg index the next step flies.
    """
    reached = result.info.is_success & (leg + 1 < mission.num_legs)
    next_leg = jnp.where(reached, leg + 1, leg)
    switched = _with_waypoint(result.state, mission.waypoints[next_leg])
    pick = lambda new, old: jax.tree.map(lambda a, b: jnp.where(reached, a, b), new, old)
    state = pick(switched, result.state)
    obs = pick(env_lib.observe(switched, params), result.obs)
    return dataclasses.replace(result, state=state, obs=obs, terminated=result.terminated & ~reached), next_leg


def rollout_steps(spec: MissionSpec | None, leg_max_steps: int) -> int:
    """Steps a rollout needs to end every episode: each leg's limit times the legs, at most the mission's."""
    if spec is None:
        return leg_max_steps
    steps = leg_max_steps * spec.max_legs
    return min(steps, spec.max_steps) if spec.max_steps else steps


def out_of_time(result: env_lib.StepResult, step: Array, spec: MissionSpec) -> env_lib.StepResult:
    """`result` of the mission's step `step` (0-based), truncated if it used the mission's last step."""
    if spec.max_steps == 0:
        return result
    late = (step + 1 >= spec.max_steps) & ~result.terminated
    return dataclasses.replace(result, truncated=result.truncated | late)


def max_distance_from_start(params: env_lib.EnvParams) -> float:
    """Largest distance [m] from the start to any point of the waypoint box (at a corner); host-side."""
    low, high = np.asarray(params.waypoint_low), np.asarray(params.waypoint_high)
    start_position = np.asarray(params.start_position)
    corners = np.array(list(itertools.product(*zip(low, high, strict=True))))
    return float(np.max(np.linalg.norm(corners - start_position, axis=-1)))


def check_waypoints(waypoints: np.ndarray, params: env_lib.EnvParams) -> None:
    """Raise ValueError naming the first waypoint (M, 3) [m] a vehicle could not reach without a collision."""
    if waypoints.ndim != 2 or waypoints.shape[0] < 1 or waypoints.shape[1] != 3:
        raise ValueError(f"mission waypoints must be a list of x, y, z triples [m], got shape {waypoints.shape}")
    z_min, z_max, xy_limit = (float(np.asarray(x)) for x in (params.z_min, params.z_max, params.xy_limit))
    for i, (x, y, z) in enumerate(waypoints):
        if not all(math.isfinite(v) for v in (x, y, z)):
            raise ValueError(f"mission waypoint {i} ({x}, {y}, {z}) is not finite")
        if not z_min < z < z_max or abs(x) > xy_limit or abs(y) > xy_limit:
            raise ValueError(f"mission waypoint {i} ({x:g}, {y:g}, {z:g}) m is outside the task's collision "
                             f"envelope (z in ({z_min:g}, {z_max:g}), |x|, |y| <= {xy_limit:g})")
