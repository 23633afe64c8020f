"""A run's saved models scored again, on episodes of the caller's choosing (another validation stream, the test set).

Each model is restored from its checkpoint (the actor alone) and rolled out by the training's own
validator (`validation.make_sac_validate`), so its rows have validation.csv's columns.
"""

from __future__ import annotations

from collections.abc import Callable

import jax

from auvjax.files import checkpoints
from auvjax.learning.demonstrations import make_study_trainer
from auvjax.sac.update import acting_params
from auvjax.task.env import make_env_params
from auvjax.training import validation


def score_models(run_dir: str, models: list[int], keys_by_set: dict[str, jax.Array],
                 last_weights: bool = False, log: Callable[[str], None] = print) -> dict[str, list[dict]]:
    """{set name: validation-style rows (model, member, seed, success, ..., mean_sum_u)} of every model and member.

    Each model acts as the run validated it (its actor's average with sac.actor_average), or with the
    actor's last weights if `last_weights`. `log` receives one line per model scored."""
    config = checkpoints.load_config(run_dir)
    trainer = make_study_trainer(config)
    env_params = make_env_params(config.env)
    seeds = checkpoints.load_meta(run_dir)[1]["seeds"]
    template = jax.eval_shape(jax.vmap(trainer.init), jax.numpy.asarray(seeds))
    validators = {name: jax.jit(validation.make_sac_validate(env_params, trainer.networks, keys))
                  for name, keys in keys_by_set.items()}
    rows: dict[str, list[dict]] = {name: [] for name in keys_by_set}
    for model in models:
        state, _ = checkpoints.restore_part(run_dir, model, template,
                                            (".sac.params.policy", ".sac.batch_stats.policy", ".sac.policy_average"))
        params = state.sac.params if last_weights else acting_params(state.sac)
        for name, validate in validators.items():
            stats = validation.stats_rows(validate(params, state.sac.batch_stats))
            for member, (seed, row) in enumerate(zip(seeds, stats, strict=True)):
                rows[name].append({"model": model, "member": member, "seed": seed, **row})
        log(f"model {model}: " + "; ".join(
            f"{name} " + ", ".join(f"{r['success']:.1f}%" for r in rows[name][-len(seeds):]) for name in rows))
    return rows
