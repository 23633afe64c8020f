"""What a trained SAC does in the episodes it times out: distance, approach fraction, reward per step.

    .venv/bin/python benchmarks/loitering.py --model runs/train_default:2252 --episodes 100 --seed 1

Rolls the model out (mean action) on `--episodes` test episodes of `--seed`, and over steps
`--from-step`..999 of the episodes that time out, prints the mean distance to the waypoint,
the fraction of steps that bring the vehicle closer, the mean reward per step, and the value of
keeping that reward up forever at the trained gamma, next to the +500 success bonus. The
README's reward v2 finding comes from this script. Never run by the tests.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from auvjax import checkpoints, evaluation, rollout  # noqa: E402
from auvjax.config import EvalConfig  # noqa: E402
from auvjax.env import make_env_params  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True,
                        help="RUN_DIR (its best validated model), RUN_DIR:N or RUN_DIR:latest of a train.py run")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--from-step", type=int, default=500, help="first step of the window looked at")
    args = parser.parse_args()
    run_dir, selector = evaluation.parse_model_spec(args.model)
    train_config = checkpoints.load_config(run_dir, evaluation.resolve_model(run_dir, selector, 0))
    config = EvalConfig(model=args.model, episodes=args.episodes, seed=args.seed, env=train_config.env)
    env_params = make_env_params(config.env)
    controller, source = evaluation.load_sac_controller(config, env_params)
    record = evaluation.evaluate_policy(env_params, controller.policy, controller.params,
                                        rollout.episode_keys(args.seed, args.episodes), min(args.episodes, 100))
    timeouts = np.asarray(record.truncated).any(axis=1)
    print(f"model {source['model']} of {run_dir}: {int(timeouts.sum())} of {args.episodes} episodes time out")
    if not timeouts.any():
        return
    window = slice(args.from_step, None)
    distance = np.asarray(record.distance)[timeouts]
    reward = np.asarray(record.reward)[timeouts][:, window]
    closer = (np.diff(distance, axis=1) < 0)[:, args.from_step - 1:]
    gamma = train_config.sac.gamma
    print(f"over steps {args.from_step}-{distance.shape[1] - 1} of those episodes:")
    print(f"  mean distance to the waypoint {distance[:, window].mean():.2f} m, "
          f"closer on {100 * closer.mean():.1f} % of the steps")
    print(f"  mean reward per step {reward.mean():+.2f}; kept up forever at gamma {gamma}: "
          f"{reward.mean() / (1 - gamma):.0f} (success bonus: +500)")


if __name__ == "__main__":
    main()
