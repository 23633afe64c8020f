"""The validation episodes stepped through the Gymnasium adapter's step, for a policy outside the project.

`GymPathValidation` rolls the validation episodes of `auvjax.training.validation` (`validation_keys(N,
seed)`) through `auvjax.gym.start_envs` / `step_envs` (the gym episode numbered -1 - i as int32 is the
fold-in of 2**32 - 1 - i, validation episode i), one jitted step per call, with an actor's normalised
actions, and reduces the first episode of each env as `validation.episode_stats` does (outcomes in
metrics.OUTCOMES order, mean steps, mean sum ||u||), so a peer trained on the gym adapter is scored on
the project's validation episodes. `PidActor` is the vehicle's default PID on that path; `input_scale`
the factor the project's nets apply to the observation vector, for a peer that should see the same.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from auvjax import gym as gym_lib
from auvjax import metrics
from auvjax.config import EnvConfig, TrainConfig
from auvjax.policies.pid import PID_POLICY, env_pid_params
from auvjax.task import env as env_lib
from auvjax.task import observations


def input_scale(config: TrainConfig) -> np.ndarray:
    """(obs_dim,) the factor auvjax's nets apply to the observation vector (1 / input_length_scale on the lengths)."""
    params = env_lib.make_env_params(config.env)
    return np.asarray(observations.input_scale(config.env.observation, config.sac.input_length_scale,
                                               params.num_thrusters), np.float32)


class GymPathValidation:
    """The validation episodes of `training.validation` stepped through the gym adapter's step (module docstring)."""

    def __init__(self, config: EnvConfig, num_episodes: int, seed: int = 0):
        params = env_lib.make_env_params(config)
        self.params, self.num_episodes, self.seed = params, num_episodes, seed
        # Env j runs gym episode j - N of `seed`: fold_in data 2**32 - N + j, validation episode N - 1 - j.
        self._start = jax.jit(lambda: gym_lib.start_envs(num_episodes, jnp.int32(seed), jnp.int32(-num_episodes),
                                                         params))
        self._step = jax.jit(lambda envs, action: gym_lib.step_envs(envs, action, params, autoreset=False)[:5])

    def run(self, actor: Any) -> tuple[dict[str, float], dict[str, np.ndarray]]:
        """(row as `validation.stats_rows` makes it, per-episode arrays in validation-episode order) of `actor`.

        `actor.start(envs)` is called once, then `actor(envs) -> (N, 6)` normalised actions each step.
        """
        n = self.num_episodes
        envs = self._start()
        actor.start(envs)
        alive = np.ones(n, bool)
        flags = {name: np.zeros(n, bool) for name in metrics.OUTCOMES}
        steps = np.zeros(n, np.int64)
        sum_u = np.zeros(n, np.float64)
        for _ in range(int(self.params.max_steps)):
            envs, _, terminated, truncated, info = self._step(envs, np.asarray(actor(envs), np.float32))
            terminated, truncated, info = jax.device_get((terminated, truncated, info))
            steps += alive
            sum_u += np.where(alive, info["command_norm"], 0.0)
            for name, flag in (("success", info["is_success"]), ("collision", info["is_collision"]),
                               ("diverged", info["is_diverged"]), ("timeout", truncated)):
                flags[name] |= alive & flag
            alive &= ~(terminated | truncated)
            if not alive.any():
                break
        taken = np.zeros(n, bool)
        per_episode: dict[str, np.ndarray] = {"steps": steps[::-1], "sum_u": sum_u[::-1]}
        for name in metrics.OUTCOMES:  # one outcome per episode, the first in this order (metrics.episode_outcomes)
            per_episode[name] = (flags[name] & ~taken)[::-1]
            taken |= flags[name]
        row = {name: 100.0 * int(per_episode[name].sum()) / n for name in metrics.OUTCOMES}
        row.update(mean_steps=int(steps.sum()) / n, mean_sum_u=round(float(sum_u.mean()), 3))
        return row, per_episode


class PidActor:
    """The vehicle's default PID (`env_pid_params`, as `validation.baseline_stats_row`) on the gym path's env states."""

    def __init__(self, params: env_lib.EnvParams):
        pid = env_pid_params(params)
        observe = jax.vmap(env_lib.observe, in_axes=(0, None))
        init = jax.vmap(PID_POLICY.init_carry, in_axes=(None, 0))
        self._init = jax.jit(lambda state: init(pid, observe(state, params)))

        def act(carry: Any, state: Any) -> tuple[Any, Any]:
            command, carry = jax.vmap(PID_POLICY.act, in_axes=(None, 0, 0, None))(
                pid, carry, observe(state, params), jax.random.key(0))  # deterministic: the key is unused
            return command / params.max_command_rad_s, carry  # normalised; the env scales it back

        self._act = jax.jit(act)
        self._carry: Any = None

    def start(self, envs: gym_lib.Envs) -> None:
        self._carry = self._init(envs.state)

    def __call__(self, envs: gym_lib.Envs) -> Any:
        action, self._carry = self._act(self._carry, envs.state)
        return action
