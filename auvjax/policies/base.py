"""The Policy container: two pure functions and nothing else.

`init_carry(policy_params, obs) -> carry` and `act(policy_params, carry, obs, key) ->
(command, carry)`, where `obs` is an `auvjax.task.env.Observation` and `command` is the vehicle's
propeller-speed commands [rad/s], one per thruster, as the env expects. Deterministic policies ignore `key`.
`ticks_per_step` > 1: the policy acts that many times per env step, each time on a fresh
measurement (`auvjax.task.env.step_ticked`; the study's PID at 20 Hz).
`reads_sensors` False: the policy reads only `obs.vector` (the SAC), never `obs.sensors`, so the
rollout leaves out the controller's own odometry (`auvjax.task.env.without_unread_odometry`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any


@dataclasses.dataclass(frozen=True)
class Policy:
    """A policy as a pair of pure functions; the rollout never needs to know which one it runs."""

    init_carry: Callable[[Any, Any], Any]
    act: Callable[[Any, Any, Any, Any], tuple[Any, Any]]
    ticks_per_step: int = 1
    reads_sensors: bool = True  # the policy reads obs.sensors (the PID); False: obs.vector only (the SAC)
