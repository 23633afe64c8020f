"""The rewards of the waypoint task: the study's v1 and v2 (docs/task.md §3) and the potential-shaped one.

Every reward pays +500 on arrival (distance below the success radius) and -550 on a failure
(collision, divergence, invalid action; the potential reward's `failure_penalty`, 550 by default,
may set another cost). Between them:

- v1 (study): 200 (d_{t-1} - d_t) - 10 ||omega|| on a step that brings the vehicle closer, else -10.
- v2 (study): 40 exp(-d_t / 20) on a step that brings the vehicle closer, else -10. Its
  return-maximising policy never arrives (creeping in outside the sphere pays 34.4 per step; docs/rewards.md).
- potential (auvjax's default): the sparse task (+500 / -550, 0 otherwise) plus the potential-based
  shaping F = gamma Phi(s') - Phi(s) with Phi(s) = -c d(s) (Ng, Harada & Russell 1999), minus an
  optional energy cost w ||u||. The shaping is applied on every step, the last one included, so
  over an episode it sums to -Phi(s_0) + gamma^T Phi(s_T): up to a constant the learner maximises
  the sparse task with a terminal reward of 500 - c d_T on arrival (d_T < 3 m) and -550 - c d_T
  on a failure. A behaviour that never ends (loitering, creeping, oscillating; timeouts are
  bootstrapped) is worth nothing in that task, arriving at least 500 - 3c > 0 (c < 500/3, checked
  by the config). Phi keeps its value at terminal states on purpose: with Phi = 0 there (the other
  textbook choice, equally policy-invariant) every collision step pays +c d, which a critic that
  starts near zero reads as a windfall (it trained to 17 % success where this form reached 45 %
  in the same budget: docs/rewards.md).
  The shaping's own discount g (`shaping_gamma`) may lie in [gamma, 1]: g = gamma is the exact
  shaping above; g > gamma adds -(g - gamma) c d' per step, a cost for the distance still to go,
  which only makes arriving pay more. The default g = 1 (F = c (d - d'), progress in metres)
  trains much faster: at g = gamma staying at distance d forever is worth c d, within a few per
  cent of arriving, so the critic must resolve a small difference of large values (docs/rewards.md).
  An optional depth potential adds -k max(0, m - h) to Phi, h the vehicle's clearance from the
  nearer of the two depth collision planes (surface z_max, bottom z_min): entering the band of
  width m next to a plane costs k per metre, leaving it refunds that, so the learner feels the
  plane before it hits it (most of the SAC's failures are overshoots there; docs/rewards.md). Phi keeps
  its value at a terminal state here too, so an arrival inside the band pays at least
  500 - c r - k m (the config keeps that > 0).
"""

from __future__ import annotations

import jax.numpy as jnp

from auvjax import config
from auvjax.types import Array

SUCCESS_REWARD = 500.0
FAILURE_REWARD = -550.0


def distance_potential(distance: Array, potential_scale: Array) -> Array:
    """Phi(s) = -c d(s) of the potential reward; distance [m], c [reward per m]; Phi <= 0."""
    return -potential_scale * distance


def depth_potential(depth: Array, params) -> Array:
    """-k max(0, m - h) of the potential reward, h = the clearance of `depth` z [m] from the nearer depth plane."""
    clearance = jnp.minimum(depth - params.z_min, params.z_max - depth)
    return -params.boundary_scale * jnp.maximum(0.0, params.boundary_margin - clearance)


def reward_distances(distance: Array, prev_distance: Array, position: Array, prev_position: Array, waypoint: Array,
                     step: Array, params) -> tuple[Array, Array]:
    """(after, before) the step: the distances the reward reads [m]: true (the vehicle's) or observed.

    observed: the norms of waypoint minus the measured `position` and `prev_position`, as the published
    code's `setReward` reads `state[-3:]`; at `step` 0 it holds the reset's true distance, as that code does.
    """
    if params.reward_distance == "true":
        return distance, prev_distance
    observed_prev = jnp.where(step == 0, prev_distance, jnp.linalg.norm(waypoint - prev_position))
    return jnp.linalg.norm(waypoint - position), observed_prev


def compute_reward(distance: Array, prev_distance: Array, angular_velocity: Array, command: Array,
                   is_success: Array, is_failure: Array, params, *, depth: Array, prev_depth: Array) -> Array:
    """The reward `params.reward` names for one step.

    distance, prev_distance: () distance to the waypoint after and before the step (`reward_distances`) [m];
    depth, prev_depth: () true z after and before the step [m, up positive] (the depth potential);
    angular_velocity: (3,) body angular velocity after the step [rad/s] (v1);
    command: (n,) commanded propeller speeds of the step, one per thruster [rad/s] (the potential reward's energy cost);
    is_success: () bool, the step ended inside the success sphere (+500; it ends the episode unless
    success_end is second_arrival); is_failure: () bool, the step ended the episode that way;
    params: EnvParams (reward, potential_scale, shaping_gamma, energy_weight, failure_penalty,
    boundary_scale, boundary_margin, z_min, z_max).
    """
    failure = -params.failure_penalty if params.reward == "potential" else FAILURE_REWARD
    sparse = jnp.where(is_success, SUCCESS_REWARD, jnp.where(is_failure, failure, 0.0))
    if params.reward == "potential":
        potential = lambda d, z: distance_potential(d, params.potential_scale) + depth_potential(z, params)
        shaping = params.shaping_gamma * potential(distance, depth) - potential(prev_distance, prev_depth)
        return sparse + shaping - params.energy_weight * jnp.linalg.norm(command)
    approached = distance < prev_distance
    if params.reward == "v1":
        progress = 200.0 * (prev_distance - distance) - 10.0 * jnp.linalg.norm(angular_velocity)
    elif params.reward == "v2":
        progress = 40.0 * jnp.exp(-distance / 20.0)
    else:
        choices = config.choice_fields(config.EnvConfig)["reward"]  # the one list: EnvConfig.reward's Literal
        raise ValueError(f"unknown reward {params.reward!r}; choose one of {', '.join(choices)}")
    shaping = jnp.where(approached, progress, -10.0)
    return jnp.where(is_success | is_failure, sparse, shaping)
