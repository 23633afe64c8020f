"""The task: the study's waypoint task as pure functions over the physics (layer 2).

`env` (EnvParams, EnvState, reset, step, the two measurements), `sampling` (the waypoint in its
box, the current), `observations` (the observation variants), `rewards`, `random_numbers` (how
many uniforms a step and a reset draw, their layout, the unrolled Threefry), `autoreset`,
`randomization` (a vehicle drawn per episode), `missions` (several waypoints per episode). It
imports only `auvjax.dynamics`, the config schema and the shared types.
"""
