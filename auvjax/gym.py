"""Gymnasium adapter: the waypoint task as a `gymnasium.Env` and a jitted `gymnasium.vector.VectorEnv`.

Install with `pip install -e ".[gym]"`; `import auvjax.gym` registers `auvjax/Waypoint-v0`, any
vehicle (`vehicle="bluerov2_heavy"`: a file of auvjax/vehicles/, the RexROV 2 by default), one id
per shipped vehicle, `auvjax/Waypoint-<name>-v0` (`env_id(name)`: `auvjax/Waypoint-remus100-v0`,
the same env with that vehicle and its defaults), and `auvjax/RexROV2Waypoint-v0`, the study's
vehicle (`gymnasium.make` for one env, `gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`
for N envs stepped by one jitted call). Keyword arguments are `EnvConfig` fields (`task`,
`observation`, `reward`, ...); an unknown one is a ConfigError naming it.

- Action: one normalised command in [-1, 1] per actuator, as the vehicle's actuator model says
  (`Actuators.command_labels`), times `max_command_rad_s` as the SAC's. A thruster vehicle's are
  propeller commands (the RexROV 2's 240 rad/s; the env clips every command to the thrusters'
  limit, the RexROV 2's 240.85 rad/s); a fin vehicle's (the REMUS 100) are the rudder, the stern
  planes and the propeller, each a fraction of its full scale (action scale 1).
- Observation: the chosen variant's vector (docs/task.md §4); its space is bounded where the
  quantity is (angles in [-pi, pi], their sines and cosines in [-1, 1], the previous action in
  the actuators' limit over the action scale, distance >= 0) and unbounded otherwise (noisy
  positions and velocities).
- terminated: success, collision, divergence or invalid action; truncated: the time limit.
- info: `is_success`, `is_collision`, `is_diverged` (a diverged state or an invalid action),
  `distance` (true, to the waypoint, after the step [m]) and `command_norm` (||u|| of the step
  as the actuators took it, in the command's unit: rad/s for thrusters, the fraction of full
  scale for fins).
- Seeding: `reset(seed=s)` makes episode i of the single env (and the first episode of the
  vector env's sub-env i) the episode `auvjax.rollout` runs from `episode_keys(s, N)[i]`, so
  the same actions give the same episode as auvjax's own rollout and `evaluate.py --seed s`
  (the same random numbers; results equal up to float32 rounding, two XLA programs). Later
  episodes continue the numbering (sub-env i's k-th episode is episode i + k N). `reset()`
  without a seed continues; a first reset without one draws a seed from Gymnasium's `np_random`.
- The vector env auto-resets in Gymnasium's SAME_STEP mode: where an episode ends, the returned
  observation is the next episode's first, and `info["final_obs"]` / `info["final_info"]` hold the
  finished episode's last observation and info (masks `_final_obs` / `_final_info`).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from auvjax.config import ConfigError, EnvConfig, TrainConfig, from_dict, with_vehicle_defaults
from auvjax.task import env as env_lib
from auvjax.task import random_numbers
from auvjax.task.observations import VARIANTS, part_entries
from auvjax.types import Array, Key
from auvjax.vehicles import Vehicle, names

ENV_ID = "auvjax/Waypoint-v0"  # any vehicle: gymnasium.make(ENV_ID, vehicle=NAME)
REXROV2_ENV_ID = "auvjax/RexROV2Waypoint-v0"  # the study's vehicle
INFO_KEYS = ("is_success", "is_collision", "is_diverged", "distance", "command_norm")


def make_env_config(config: EnvConfig | None, fields: dict[str, Any]) -> EnvConfig:
    """The EnvConfig of an adapter: `config` (default EnvConfig()) with `fields` (EnvConfig field names) replaced.

    Without `config`, a `vehicle` among `fields` brings that vehicle's env defaults under the other
    fields (its success radius, currents, action scale: docs/vehicles.md §1), as `--vehicle` does.
    """
    if config is not None:
        data = {**vars(config), **fields}
    else:
        data = with_vehicle_defaults(TrainConfig, {"env": dict(fields)})["env"]
    return from_dict(EnvConfig, data, where="auvjax.gym keyword arguments")


def observation_space(config: EnvConfig, vehicle: Vehicle) -> spaces.Box:
    """The Box of the observation vector of `config.observation` on `vehicle`, part by part (module docstring)."""
    pi = np.float32(np.pi)
    limit = vehicle.actuators.command_limit / config.max_command_rad_s
    actuators = vehicle.actuators.count
    bounds = {"euler": pi, "euler_sin_cos": np.float32(1.0), "pitch_error": pi, "yaw_error": pi,
              "prev_action": np.float32(limit)}
    low, high = [], []
    for part in VARIANTS[config.observation]:
        bound = bounds.get(part, np.inf)
        size = len(part_entries(part, actuators))
        low += [0.0 if part == "distance" else -bound] * size
        high += [bound] * size
    return spaces.Box(np.asarray(low, np.float32), np.asarray(high, np.float32), dtype=np.float32)


def action_space(vehicle: Vehicle) -> spaces.Box:
    """One normalised command per actuator of `vehicle`; times max_command_rad_s they are rad/s."""
    return spaces.Box(-1.0, 1.0, shape=(vehicle.actuators.count,), dtype=np.float32)


@struct.dataclass
class Envs:
    """A batch of N episodes in flight, all on device."""

    state: env_lib.EnvState  # (N, ...) env states
    vector: Array  # (N, obs_dim) current observation vectors
    episode: Array  # (N,) int32: index of each current episode among the seed's episodes
    step_keys: Key  # (N,) each episode's step key (auvjax.rollout's key_steps)
    base: Key  # () jax.random.key(seed)


def _episode_start(base: Key, episode: Array, params: env_lib.EnvParams) -> tuple[Array, env_lib.EnvState, Key]:
    """Episode `episode` of the seed: its first observation vector, state and step key, as `rollout` makes them."""
    key = jax.random.fold_in(base, episode)  # rollout.episode_keys
    # rollout: key_reset, key_steps = split(key)
    obs, state = env_lib.reset(random_numbers.split_element(key, 0, 2), params)
    return obs.vector, state, random_numbers.split_element(key, 1, 2)


def start_envs(num_envs: int, seed: Array, first_episode: Array, params: env_lib.EnvParams) -> Envs:
    """Episodes first_episode .. first_episode + N - 1 of `seed`, one per env."""
    base = jax.random.key(seed)
    episode = first_episode + jnp.arange(num_envs, dtype=jnp.int32)
    vector, state, step_keys = jax.vmap(_episode_start, in_axes=(None, 0, None))(base, episode, params)
    return Envs(state=state, vector=vector, episode=episode, step_keys=step_keys, base=base)


def step_envs(envs: Envs, action: Array, params: env_lib.EnvParams, autoreset: bool):
    """One step of every env: action (N, commands) in [-1, 1]; where an episode ends and `autoreset`, the next starts.

    Returns (envs, reward, terminated, truncated, info, final_vector): info holds INFO_KEYS of the
    step, final_vector the observation after the step before any reset.
    """
    num_envs = envs.episode.shape[0]
    num_keys = 2 * params.max_steps  # rollout: split(key_steps, (num_steps, 2)); the env's key of step t is [t, 1]
    keys = jax.vmap(lambda k, t: random_numbers.split_element(k, 2 * t + 1, num_keys))(envs.step_keys, envs.state.step)
    command = env_lib.scale_action(action.astype(jnp.float32), params.max_command_rad_s)
    stepped = jax.vmap(env_lib.step, in_axes=(0, 0, 0, None))(keys, envs.state, command, params)
    info = {"is_success": stepped.info.is_success, "is_collision": stepped.info.is_collision,
            "is_diverged": stepped.info.is_failed, "distance": stepped.state.distance,
            "command_norm": jnp.linalg.norm(stepped.info.command, axis=-1)}
    after = Envs(state=stepped.state, vector=stepped.obs.vector, episode=envs.episode, step_keys=envs.step_keys,
                 base=envs.base)
    if autoreset:
        done = stepped.terminated | stepped.truncated
        episode = jnp.where(done, envs.episode + num_envs, envs.episode)
        fresh_vector, fresh_state, fresh_keys = jax.vmap(_episode_start, in_axes=(None, 0, None))(
            envs.base, episode, params)
        pick = lambda new, old: jax.tree.map(
            lambda a, b: jnp.where(done.reshape(done.shape + (1,) * (a.ndim - 1)), a, b), new, old)
        after = Envs(state=pick(fresh_state, stepped.state), vector=pick(fresh_vector, stepped.obs.vector),
                     episode=episode, step_keys=pick(fresh_keys, envs.step_keys), base=envs.base)
    return after, stepped.reward, stepped.terminated, stepped.truncated, info, stepped.obs.vector


def _jitted(params: env_lib.EnvParams, num_envs: int, autoreset: bool) -> tuple[Any, Any]:
    """(start, step) of `start_envs` / `step_envs` jitted with the params as constants (less to dispatch per call)."""
    start = jax.jit(lambda seed, first: start_envs(num_envs, seed, first, params))
    step = jax.jit(lambda envs, action: step_envs(envs, action, params, autoreset), donate_argnums=(0,))
    return start, step


def env_id(vehicle: str) -> str:
    """The registered id of the waypoint env on shipped vehicle `vehicle` (`auvjax/Waypoint-remus100-v0`)."""
    return f"auvjax/Waypoint-{vehicle}-v0"


def _check_action(action: Any, batch: tuple[int, ...], vehicle: Vehicle) -> np.ndarray:
    """`action` as float32, ValueError unless its shape is `batch` + (one command per actuator,)."""
    shape = (*batch, vehicle.actuators.count)
    array = np.asarray(action, np.float32)
    if array.shape != shape:
        raise ValueError(f"action must have shape {shape} ({vehicle.actuators.command_labels.action}), "
                         f"got {array.shape}")
    return array


def _begin_reset(env: Any, base: type, seed: Any, options: dict[str, Any] | None) -> int | None:
    """Checks and Gymnasium's seeding of a reset; the seed it starts from (a first unseeded reset draws one),
    or None: continue the episode numbering of the current seed."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or not 0 <= int(seed) < 2**31):
        raise ValueError(f"seed must be None or an int in [0, 2**31) (jax.random.key), got {seed!r}")
    if options:
        raise ValueError(f"reset options are not supported, got {sorted(options)}")
    base.reset(env, seed=seed)  # type: ignore[attr-defined]  # Gymnasium's reset: seeds np_random
    if seed is not None:
        return int(seed)
    return None if env._seed is not None else int(env.np_random.integers(0, 2**31 - 1))


class WaypointEnv(gymnasium.Env):
    """One waypoint episode at a time through the Gymnasium API (module docstring)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, **fields: Any):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (evaluate.py draws the figures)")
        self.config = make_env_config(config, fields)
        self.params = env_lib.make_env_params(self.config)
        self.observation_space = observation_space(self.config, self.params.vehicle)
        self.action_space = action_space(self.params.vehicle)
        self._start, self._step = _jitted(self.params, 1, autoreset=False)
        self._envs: Envs | None = None
        self._episode = -1
        self._seed: int | None = None
        self._done = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        new_seed = _begin_reset(self, gymnasium.Env, seed, options)
        if new_seed is not None:
            self._seed, self._episode = new_seed, 0
        else:
            self._episode += 1
        self._envs = self._start(jnp.int32(self._seed), jnp.int32(self._episode))
        self._done = False
        return np.asarray(self._envs.vector[0]), {}

    def step(self, action: Any):
        if self._envs is None or self._done:
            raise RuntimeError("the episode has ended (or never started): call reset() first")
        array = _check_action(action, (), self.params.vehicle)
        self._envs, *outputs = self._step(self._envs, array[None])
        obs, reward, terminated, truncated, info = jax.device_get((self._envs.vector, *outputs[:4]))
        terminated, truncated = bool(terminated[0]), bool(truncated[0])
        self._done = terminated or truncated
        return obs[0], float(reward[0]), terminated, truncated, {key: value[0].item() for key, value in info.items()}


class WaypointVectorEnv(VectorEnv):
    """N waypoint episodes stepped by one jitted call, auto-reset in SAME_STEP mode (module docstring)."""

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int, config: EnvConfig | None = None, render_mode: str | None = None,
                 **fields: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ConfigError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported (evaluate.py draws the figures)")
        self.num_envs = int(num_envs)
        self.config = make_env_config(config, fields)
        self.params = env_lib.make_env_params(self.config)
        self.single_observation_space = observation_space(self.config, self.params.vehicle)
        self.single_action_space = action_space(self.params.vehicle)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._start, self._step = _jitted(self.params, self.num_envs, autoreset=True)
        self._envs: Envs | None = None
        self._seed: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        new_seed = _begin_reset(self, VectorEnv, seed, options)
        if new_seed is not None:
            self._seed, first = new_seed, 0
        else:  # continue the numbering after the highest episode in flight
            assert self._envs is not None
            first = int(np.max(np.asarray(self._envs.episode))) + 1
        self._envs = self._start(jnp.int32(self._seed), jnp.int32(first))
        return np.asarray(self._envs.vector), {}

    def step(self, actions: Any):
        if self._envs is None:
            raise RuntimeError("call reset() before step()")
        array = _check_action(actions, (self.num_envs,), self.params.vehicle)
        self._envs, *outputs = self._step(self._envs, array)
        obs, reward, terminated, truncated, info, final = jax.device_get((self._envs.vector, *outputs))
        done = terminated | truncated
        infos: dict[str, Any] = {}
        for key in INFO_KEYS:  # a finished env's info of this step is its final_info (Gymnasium's SAME_STEP)
            infos[key], infos["_" + key] = info[key], ~done
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(done):
                final_obs[i] = final[i]
            final_info: dict[str, Any] = {}
            for key in INFO_KEYS:
                final_info[key], final_info["_" + key] = info[key], done.copy()
            infos.update(final_obs=final_obs, _final_obs=done.copy(), final_info=final_info, _final_info=done.copy())
        return obs, reward, terminated, truncated, infos


_IDS = ((ENV_ID, {}), (REXROV2_ENV_ID, {"vehicle": "rexrov2"}),
        *((env_id(name), {"vehicle": name}) for name in names()))
for _id, _fields in _IDS:
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point="auvjax.gym:WaypointEnv",
                           vector_entry_point="auvjax.gym:WaypointVectorEnv", kwargs=_fields)
