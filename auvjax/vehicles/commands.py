"""`CommandLabels`: how the layers above an actuator model name its commands, told by the model itself.

Every `Actuators` model (auvjax.vehicles.vehicle) gives its labels, so a figure, an error message
or the ONNX contract never asks which kind of vehicle it serves.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class CommandLabels:
    """The words the layers above use for an actuator model's commands (figures, error messages)."""

    ticks: tuple[str, ...]  # one short label per command, in the action's order, for a figure's axis
    group: str  # what one command drives, the axis's name ("thruster", "actuator")
    unit: str  # the unit of a command as the env takes it (the action times max_command_rad_s)
    action: str  # what the normalised action is, for a message about a bad one
    limit_key: str  # the `output_contract` entry that holds the clip limit
    output_name: str  # the exported actor's output tensor ("thruster_command")
