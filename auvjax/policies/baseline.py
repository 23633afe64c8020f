"""A vehicle's classical controller, the reference every SAC is trained and tested against.

A vehicle file with PID gains (the ROVs) is flown by the study's PID at those gains; one without
(a fin vehicle: docs/vehicles.md §9) by its line-of-sight autopilot. Which one follows from the
`Vehicle` value alone, never from its name.
"""

from __future__ import annotations

from typing import Any

from auvjax.policies.autopilot import AUTOPILOT_POLICY, make_autopilot_params
from auvjax.policies.base import Policy
from auvjax.policies.pid import PID_POLICY, env_pid_params
from auvjax.task.params import EnvParams
from auvjax.vehicles import Vehicle


def baseline_label(vehicle: Vehicle) -> str:
    """The name of `vehicle`'s classical controller in tables and logs: "PID" or "autopilot"."""
    return "autopilot" if vehicle.pid_gains is None else "PID"


def vehicle_baseline(env_params: EnvParams) -> tuple[Policy, Any]:
    """(policy, policy params) of the env's vehicle's classical controller at its file's gains."""
    if baseline_label(env_params.vehicle) == "autopilot":
        return AUTOPILOT_POLICY, make_autopilot_params(env_params.vehicle, env_params.control_dt)
    return PID_POLICY, env_pid_params(env_params)
