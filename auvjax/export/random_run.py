"""A run folder of random weights, the cheapest one evaluate.py and export.py read, and its SAC's commands.

`make_run` writes a two-member train.py run folder: the trainer's state shape of a tiny config
(zeros), its policy network replaced by random weights (N(0, 2/fan_in): commands spread over tens of
rad/s, some near the limit) and, with batch norm, running statistics as training leaves them (each
norm's input mean and variance over the recorded observations, perturbed a little), saved by
`checkpoints.save` as models 4 and 8 with a validation.csv that makes model 4 member 0's best and
model 8 member 1's; `evaluate_commands` is what evaluate.py's SAC commands for each observation, the
reference an exported actor is checked against.
"""

from __future__ import annotations

import dataclasses
import operator
import os

import jax
import jax.numpy as jnp
import numpy as np

from auvjax.config import EnvConfig, EvalConfig, SacConfig, TrainConfig, to_dict
from auvjax.evaluation import controllers, selection
from auvjax.files import checkpoints, results
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.task import observations
from auvjax.task.env import make_env_params
from auvjax.task.observations import Observation

ENV = EnvConfig(max_steps=200)
MODELS = (4, 8)
def _random_policy(policy, rng):
    """Weights ~ N(0, 2/fan_in), biases ~ N(0, 0.01), batch-norm scales U[0.5, 2] (leading axis: the members)."""
    def fill(path, leaf):
        name = jax.tree_util.keystr(path)
        if "kernel" in name:
            value = rng.standard_normal(leaf.shape) * np.sqrt(2.0 / leaf.shape[1])
        elif "scale" in name:
            value = rng.uniform(0.5, 2.0, leaf.shape)
        else:
            value = 0.1 * rng.standard_normal(leaf.shape)
        return value.astype(np.float32)

    return jax.tree_util.tree_map_with_path(fill, policy)


def _running_statistics(policy, layers, slope, obs, rng):
    """Batch-norm statistics as training leaves them: each norm's input mean and variance over `obs` (float64
    forward pass of one member), each perturbed a little (mean + 0.1 std N(0, 1), var x U[0.8, 1.25])."""
    stats, x = {}, obs.astype(np.float64)

    def normalise(h, layer):
        mean, var = h.mean(axis=0), h.var(axis=0)
        stats[layer] = {"mean": (mean + 0.1 * np.sqrt(var) * rng.standard_normal(mean.shape)).astype(np.float32),
                        "var": (var * rng.uniform(0.8, 1.25, var.shape)).astype(np.float32)}
        return (h - mean) / np.sqrt(var + 1e-5) * policy[layer]["scale"] + policy[layer]["bias"]

    x = normalise(x, "input_norm")
    for i in range(layers):
        x = normalise(x @ policy[f"hidden_{i}"]["kernel"] + policy[f"hidden_{i}"]["bias"], f"hidden_norm_{i}")
        x = np.where(x >= 0, x, slope * x)
    return stats


def make_run(out: str | os.PathLike, sac: SacConfig, obs: np.ndarray | None = None, env: EnvConfig = ENV,
             seed: int = 0) -> TrainConfig:
    """A two-member run folder of random weights with models 4 and 8 (the module docstring); returns its TrainConfig.

    With batch norm the running statistics come from `obs` (observations of `env`).
    """
    config = TrainConfig(num_seeds=2, num_envs=2, updates_per_iteration=1, learning_starts=32, random_steps=32,
                         total_episodes=8, iterations_per_chunk=10, checkpoint_episodes=MODELS, validation_episodes=4,
                         env=env, sac=dataclasses.replace(sac, batch_size=32, buffer_size=512), out_dir=str(out))
    trainer = make_study_trainer(config)
    state = jax.tree.map(lambda s: np.zeros(s.shape, s.dtype), jax.eval_shape(jax.vmap(trainer.init), jnp.arange(2)))
    rng = np.random.default_rng(seed)
    thrusters = make_env_params(env).num_thrusters
    scale = np.asarray(observations.input_scale(env.observation, sac.input_length_scale, thrusters))
    for n in MODELS:
        policy = _random_policy(state.sac.params.policy, rng)
        stats = state.sac.batch_stats.policy
        if sac.batch_norm:
            members = [jax.tree.map(operator.itemgetter(m), policy) for m in range(2)]
            per_member = [_running_statistics(member, len(sac.hidden_sizes), sac.leaky_relu_slope, obs * scale, rng)
                          for member in members]
            stats = jax.tree.map(lambda *leaves: np.stack(leaves), *per_member)
        sac_state = state.sac.replace(params=state.sac.params.replace(policy=policy),
                                      batch_stats=state.sac.batch_stats.replace(policy=stats))
        checkpoints.save(str(out), state.replace(sac=sac_state), {"episodes_min": n, "seeds": [0, 1],
                                                                  "episodes": [n, n]}, to_dict(config))
    rows = [{"model": n, "member": m, "seed": m, "success": 100.0 if (n == 4) == (m == 0) else 50.0,
             "collision": 0.0, "diverged": 0.0, "timeout": 0.0, "mean_steps": 100.0, "mean_sum_u": 1.0,
             "env_steps": 0, "grad_steps": 0, "wall_time_s": 0.0} for n in MODELS for m in (0, 1)]
    results.write_csv_atomic(os.path.join(out, selection.VALIDATION_FILE), rows)
    return config


def evaluate_commands(model: str, member: int, obs: np.ndarray, env: EnvConfig = ENV,
                      ensemble: bool = False) -> np.ndarray:
    """What evaluate.py's SAC commands [rad/s] for each observation: its Controller's act, vmapped (with `ensemble`
    the run's seeds as one controller, `evaluate.py --ensemble`'s, and `member` not used)."""
    env_params = make_env_params(env)
    config = EvalConfig(model=model, member=member, env=env, ensemble=ensemble)
    load = controllers.load_ensemble_controller if ensemble else controllers.load_sac_controller
    sac, _ = load(config, env_params)
    # The SAC reads only the vector of an Observation (sac/actor.py): the other fields stay empty.
    observe = lambda vector: Observation(vector, None, None, None)  # type: ignore[arg-type]
    act = lambda vector: sac.policy.act(sac.params, None, observe(vector), jax.random.key(0))[0]
    return np.asarray(jax.jit(jax.vmap(act))(jnp.asarray(obs)))
