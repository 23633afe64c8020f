"""The random numbers of the task: how many one step and one reset draw, their layout, `uniform`.

All random numbers of one step are drawn by one `jax.random.uniform` call (cheap under vmap);
`uniform` computes that call's exact numbers with an unrolled Threefry (jax's CPU lowering runs
the rounds as a loop over memory, ~4x slower under vmap). Noise scales and currents are redrawn
every `noise_period` / `current_period` steps of the episode. Those redraws are made at the end
of a step, for the steps that follow; so when the episode ends at that step they are unused,
and the auto-reset (`auvjax.task.autoreset`) gives the same uniforms to the fresh episode as its
initial noise scales and current. Every number any one episode uses is then still a distinct
draw, at 43 + 2n uniforms per auto-reset step instead of 58 + 3n for n thrusters (the RexROV 2's six:
55 instead of 76).

Layout of the uniforms drawn per step / per reset, for a vehicle of n thrusters (`layout(n)`):
  step:  [sensor noise 12 | action noise n | noise scales 12 + n | current 3]
  reset:                                   [noise scales 12 + n | current 3 | waypoint 3 | yaw 1 | sensor noise 12]
An auto-reset step draws `layout(n).step + layout(n).reset_own` and the reset reads the tail from
`layout(n).fresh_start`: the redraws for the following steps double as the fresh episode's first draws.

With `env.controller_sensors = "odometry"` every measurement also draws the controller's
odometry noise, ODOMETRY_DRAWS uniforms (a noise scale and a noise value for each of its 13
channels), from counters of the same key far past the layout above (ODOMETRY_START on), so
that the task's own numbers are the same with and without it; `odometry_draws` appends them.
A step's odometry comes from its key's block 0, the fresh episode of an auto-reset step from
block 1, a plain reset (whose key is its own) from block 0.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from auvjax.materialize import materialize
from auvjax.types import Array, Key

NUM_SENSORS = 12  # position (3), Euler angles (3), body linear (3) and angular (3) velocity
ODOMETRY_CHANNELS = 13  # position (3), orientation quaternion x, y, z, w (4), world-frame twist (6)
ODOMETRY_DRAWS = 2 * ODOMETRY_CHANNELS  # [noise scales 13 | noise values 13]
ODOMETRY_START = 256  # first counter of a key's odometry draws, past every draw of the layout below
TICK_START = ODOMETRY_START + 2 * ODOMETRY_DRAWS


@dataclasses.dataclass(frozen=True)
class Layout:
    """How many uniforms a step and a reset draw, and where each consumer's are, on a vehicle of n thrusters.

    The action noise has one uniform per thruster (and one noise scale each), so the counts
    depend on n; `layout(n)` builds it from the vehicle's actuator count.
    """

    num_actions: int  # n, one per thruster

    @property
    def noise_scales(self) -> int:  # one noise scale per sensor channel and per thruster
        return NUM_SENSORS + self.num_actions

    @property
    def redraws(self) -> int:  # noise scales and current (speed, two angles)
        return self.noise_scales + 3

    @property
    def step(self) -> int:
        return NUM_SENSORS + self.num_actions + self.redraws

    @property
    def reset(self) -> int:
        return self.redraws + 3 + 1 + NUM_SENSORS

    @property
    def fresh_start(self) -> int:  # where a step's redraws start
        return NUM_SENSORS + self.num_actions

    @property
    def reset_own(self) -> int:  # what a reset after a step draws beyond the step's redraws
        return self.reset - self.redraws

    @property
    def autoreset(self) -> int:
        return self.step + self.reset_own

    @property
    def tick(self) -> int:
        # A controller that ticks more than once a step (env.step_ticked): for each tick after the first,
        # actuator noise (n) and a mid-step measurement (the odometry's 26 draws, or 12 channels), past
        # the odometry's two blocks.
        return self.num_actions + ODOMETRY_DRAWS


@functools.cache
def layout(num_actions: int) -> Layout:
    """The `Layout` of a vehicle of `num_actions` thrusters (its draws must end before ODOMETRY_START)."""
    if not 1 <= num_actions or Layout(num_actions).autoreset > ODOMETRY_START:
        raise ValueError(f"a vehicle of {num_actions} thrusters does not fit the random-number layout "
                         f"(at most {ODOMETRY_START} draws per auto-reset step)")
    return Layout(num_actions)


@struct.dataclass
class StepDraws:
    """The uniforms in [0, 1) of one step, by consumer."""

    sensor: Array  # (12,) measurement noise after the step
    action: Array  # (n,) actuator noise of the step
    noise_scales: Array  # (12 + n,) redrawn sensor and action noise scales
    current: Array  # (3,) redrawn (or Gauss-Markov increments of the) current


@struct.dataclass
class ResetDraws:
    """The uniforms in [0, 1) of one reset, by consumer."""

    noise_scales: Array  # (12 + n,) sensor and action noise scales
    current: Array  # (3,) current speed and angles
    waypoint: Array  # (3,) position in the waypoint box
    yaw: Array  # (1,) start yaw
    sensor: Array  # (12,) noise of the first measurement


def split_step_draws(uniforms: Array, num_actions: int) -> StepDraws:
    """The (layout(n).step,) uniforms of a step, by consumer."""
    n = NUM_SENSORS + num_actions
    sensor, action, scales, current = jnp.split(uniforms, [NUM_SENSORS, n, 2 * n])
    return StepDraws(sensor=sensor, action=action, noise_scales=scales, current=current)


def split_reset_draws(uniforms: Array, num_actions: int) -> ResetDraws:
    """The (layout(n).reset,) uniforms of a reset, by consumer."""
    scales, current, waypoint, yaw, sensor = jnp.split(uniforms, np.cumsum([layout(num_actions).noise_scales, 3, 3,
                                                                            1]))
    return ResetDraws(noise_scales=scales, current=current, waypoint=waypoint, yaw=yaw, sensor=sensor)


def odometry_draws(key: Key, uniforms: Array, is_odometry: bool, block: int = 0) -> Array:
    """`uniforms` of a step or reset, with the (ODOMETRY_DRAWS,) odometry draws of `key` appended if `is_odometry`."""
    if not is_odometry:
        return uniforms
    extra = uniform(key, ODOMETRY_DRAWS, ODOMETRY_START + block * ODOMETRY_DRAWS)
    return jnp.concatenate([uniforms, extra], axis=-1)


def step_uniforms(key: Key, is_odometry: bool, num_actions: int) -> Array:
    """The (layout(n).step,) uniforms of a step of `key`, with its odometry's if `is_odometry`."""
    return odometry_draws(key, uniform(key, layout(num_actions).step), is_odometry)


def reset_uniforms(key: Key, is_odometry: bool, num_actions: int) -> Array:
    """The (layout(n).reset,) uniforms of a reset of `key`, with its odometry's if `is_odometry`."""
    return odometry_draws(key, uniform(key, layout(num_actions).reset), is_odometry)


def tick_uniforms(key: Key, tick: int, num_actions: int) -> Array:
    """The (layout(n).tick,) uniforms of a step's controller tick `tick` >= 1 (env.step_ticked)."""
    draws = layout(num_actions).tick
    return uniform(key, draws, TICK_START + (tick - 1) * draws)


def autoreset_step_part(uniforms: Array, num_actions: int) -> Array:
    """The step's (layout(n).step,) uniforms of an auto-reset step's (layout(n).autoreset,) draw."""
    return uniforms[..., :layout(num_actions).step]


def autoreset_reset_part(uniforms: Array, num_actions: int) -> Array:
    """The fresh episode's (layout(n).reset,) uniforms of an auto-reset step's draw: the step's redraws, then its
    own."""
    return uniforms[..., layout(num_actions).fresh_start:]


_THREEFRY_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _rotate_left(x: Array, bits: int) -> Array:
    return (x << np.uint32(bits)) | (x >> np.uint32(32 - bits))


def _is_partitionable_threefry(key: Key) -> bool:
    typed = jnp.issubdtype(key.dtype, jax.dtypes.prng_key)
    impl = str(jax.random.key_impl(key)) if typed else jax.config.jax_default_prng_impl  # type: ignore[attr-defined]
    return "threefry2x32" in impl and bool(jax.config.jax_threefry_partitionable)  # type: ignore[attr-defined]


def _threefry_2x32(key: Key, counter: Array) -> tuple[Array, Array]:
    """Threefry-2x32 (20 rounds, unrolled) of the 64-bit counters (0, counter) under `key`: the two output words."""
    data = jax.random.key_data(key) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else key
    k1, k2 = data[0], data[1]
    ks = (k1, k2, k1 ^ k2 ^ np.uint32(0x1BD11BDA))
    x0 = jnp.zeros(counter.shape, jnp.uint32) + ks[0]
    x1 = counter.astype(jnp.uint32) + ks[1]
    for block in range(5):
        for rotation in _THREEFRY_ROTATIONS[block % 2]:
            x0 = x0 + x1
            x1 = _rotate_left(x1, rotation) ^ x0
        x0 = x0 + ks[(block + 1) % 3]
        x1 = x1 + ks[(block + 2) % 3] + np.uint32(block + 1)
    return x0, x1


def uniform(key: Key, n: int, start: int = 0) -> Array:
    """`jax.random.uniform(key, (start + n,))[start:]`, bit for bit, with the Threefry-2x32 rounds unrolled.

    jax lowers Threefry on CPU as a rolled loop whose (batch, n) state round-trips memory every
    round; unrolled, XLA fuses the 20 rounds and the float conversion into one loop. `start`
    computes only the tail of a longer draw (each output is its own counter). Keys of
    another PRNG implementation, or jax_threefry_partitionable off, use jax.random.uniform.
    """
    if not _is_partitionable_threefry(key):
        return jax.random.uniform(key, (start + n,))[start:]
    # Counter i of a flat (m,) draw is the 64-bit pair (0, i) (jax's partitionable layout).
    x0, x1 = _threefry_2x32(key, jnp.arange(start, start + n, dtype=jnp.uint32))
    mantissa = ((x0 ^ x1) >> np.uint32(9)) | np.uint32(0x3F800000)  # 23 random bits in [1, 2)
    # Many outputs read the draws: computed once, not inside each output's fused loop.
    return materialize((jax.lax.bitcast_convert_type(mantissa, jnp.float32) - 1.0,))[0]


def split_element(key: Key, index: Array | int, num: int) -> Key:
    """`jax.random.split(key, num)[index]` (flat index of a split of any shape), without the other keys.

    Under jax's partitionable Threefry the i-th key of a split is the Threefry of counter (0, i),
    so a stepper that needs the t-th step key of `auvjax.rollout`'s split computes only that one
    (auvjax.gym). Other PRNG implementations compute the whole split of `num` keys.
    """
    if not _is_partitionable_threefry(key):
        return jax.random.split(key, num)[index]
    x0, x1 = _threefry_2x32(key, jnp.asarray(index, jnp.uint32))
    data = jnp.stack([x0, x1])
    return jax.random.wrap_key_data(data) if jnp.issubdtype(key.dtype, jax.dtypes.prng_key) else data
