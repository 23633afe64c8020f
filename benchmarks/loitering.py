"""Can a reward be gamed by loitering or creeping? Analytic values of four behaviours, and a trained SAC's timeouts.

    .venv/bin/python benchmarks/loitering.py --strategies --reward v1 v2 potential
    .venv/bin/python benchmarks/loitering.py --model runs/train_default:2252 --episodes 100 --seed 1

`--strategies` evaluates the reward functions themselves (`auvjax.task.rewards.compute_reward`) on
constructed distance sequences and prints each behaviour's discounted return at gamma (timeouts
bootstrapped, so a behaviour that never ends is summed over 5000 steps, i.e. forever): arriving
straight from 20 m at 1 m/s; and, after the same approach, loitering at 6 m (closer on half the
steps, +-0.1 m), creeping in towards the 3 m sphere without entering it (from 3.5 m), and
oscillating between 9 and 11 m at 1 m/s. A reward
cannot be gamed this way when "arrive" is the largest. The energy cost of the potential reward is
charged at the PID's mean ||u|| (543 rad/s) on every step of every behaviour.

Rolls the model out (mean action) on `--episodes` test episodes of `--seed`, and over steps
`--from-step`..999 of the episodes that time out, prints the mean distance to the waypoint,
the fraction of steps that bring the vehicle closer, the mean reward per step, and the value of
keeping that reward up forever at the trained gamma, next to the +500 success bonus. The
README's reward v2 finding comes from this script.
"""

from __future__ import annotations

import argparse

import numpy as np

from auvjax import rollout
from auvjax.config import EvalConfig
from auvjax.evaluation import controllers, episodes
from auvjax.files import checkpoints
from auvjax.task.env import make_env_params

BEHAVIOURS = ("arrive", "loiter", "creep", "oscillate")


def behaviour_distances(name: str, horizon: int = 5000, dt: float = 0.1, start: float = 20.0) -> np.ndarray:
    """Distance to the waypoint [m] at steps 0..T of one constructed behaviour, from `start` at 1 m/s."""
    approach = lambda to: np.arange(start, to, -1.0 * dt)
    if name == "arrive":
        return np.append(approach(3.0), 2.95)
    if name == "loiter":
        return np.append(approach(6.0), np.where(np.arange(horizon) % 2 == 0, 6.1, 5.9))
    if name == "creep":
        return np.append(approach(3.5), 3.0 + 3e-4 + 0.5 * np.exp(-np.arange(horizon) * dt / 20.0))
    if name == "oscillate":
        return np.append(approach(9.0), 10.0 - np.abs((np.arange(horizon) * dt) % 4.0 - 2.0) + 1.0)
    raise ValueError(f"unknown behaviour {name!r}")


def behaviour_return(env_params, distances: np.ndarray, gamma: float, command_norm: float = 543.0) -> float:
    """Discounted return of the reward `env_params.reward` along `distances` (arrival where it ends below 3 m)."""
    import jax
    import jax.numpy as jnp

    from auvjax.task import rewards

    distances = jnp.asarray(distances, jnp.float32)
    steps = distances.shape[0] - 1
    success = (jnp.arange(1, steps + 1) == steps) & (distances[-1] < env_params.success_radius)
    command = jnp.zeros(6).at[0].set(command_norm)
    depth = jnp.float32(-30.0)  # mid-box, clear of the depth potential's bands
    step_rewards = jax.vmap(lambda d, prev, s: rewards.compute_reward(
        d, prev, jnp.zeros(3), command, s, jnp.asarray(False), env_params, depth=depth, prev_depth=depth))(
        distances[1:], distances[:-1], success)
    return float(np.sum(gamma ** np.arange(steps) * np.asarray(step_rewards)))


def print_strategies(reward_names: list[str], gamma: float, overrides: dict) -> None:
    from auvjax.config import EnvConfig

    print(f"discounted return at gamma {gamma} (never-ending behaviours: 5000 steps)")
    print(f"{'reward':<34}" + "".join(f"{name:>12}" for name in BEHAVIOURS))
    for name in reward_names:
        extra = {"shaping_gamma": gamma, **overrides} if name == "potential" else {}
        params = make_env_params(EnvConfig(reward=name, **extra))
        values = [behaviour_return(params, behaviour_distances(b), gamma) for b in BEHAVIOURS]
        label = name + (" " + ", ".join(f"{k}={v}" for k, v in overrides.items()) if extra and overrides else "")
        print(f"{label:<34}" + "".join(f"{v:12.1f}" for v in values)
              + ("   arrives" if values[0] == max(values) else "   gamed"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategies", action="store_true", help="print the analytic behaviour values and exit")
    parser.add_argument("--reward", nargs="+", default=["v1", "v2", "potential"], help="rewards for --strategies")
    parser.add_argument("--gamma", type=float, default=0.99, help="discount for --strategies")
    parser.add_argument("--potential-scale", type=float, default=None)
    parser.add_argument("--energy-weight", type=float, default=None)
    parser.add_argument("--shaping-gamma", type=float, default=None, help="potential reward (default: --gamma)")
    parser.add_argument("--model",
                        help="RUN_DIR (its best validated model), RUN_DIR:N or RUN_DIR:latest of a train.py run")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--from-step", type=int, default=500, help="first step of the window looked at")
    args = parser.parse_args()
    if args.strategies:
        overrides = {k: v for k, v in (("potential_scale", args.potential_scale),
                                       ("energy_weight", args.energy_weight),
                                       ("shaping_gamma", args.shaping_gamma)) if v is not None}
        print_strategies(args.reward, args.gamma, overrides)
        return
    if args.model is None:
        parser.error("give --model RUN_DIR[:N] or --strategies")
    run_dir, selector = controllers.parse_model_spec(args.model)
    train_config = checkpoints.load_config(run_dir, controllers.resolve_model(run_dir, selector, 0))
    config = EvalConfig(model=args.model, episodes=args.episodes, seed=args.seed, env=train_config.env)
    env_params = make_env_params(config.env)
    controller, source = controllers.load_sac_controller(config, env_params)
    record = episodes.evaluate_policy(env_params, controller.policy, controller.params,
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
