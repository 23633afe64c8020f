"""Peer SAC: Stable-Baselines3's SAC (PyTorch) and SBX (its JAX port) against auvjax's trainer, to PID parity.

    .venv/bin/pip install torch==2.13.0   # CPU-only: first, from PyTorch's CPU wheel index (PyPI's is the CUDA build)
    .venv/bin/pip install -e ".[gym,peer]"
    .venv/bin/python benchmarks/peer_sac.py --max-minutes 10 --sbx

What a user with a Gymnasium environment would pick instead of auvjax's trainer, trained in this
process on the same task, observation, reward and number of envs, and validated on the same
episodes. Each learner stops at parity (the first validated model whose success is at least the
PID's and whose mean sum ||u|| is lower, `auvjax.evaluation.parity.first_row`) or after --max-minutes;
"-25 %" is the first model at <= 0.75 x the PID's sum ||u||. For each it reports the env steps,
gradient updates and seconds to parity (or "not reached" and its best validation row), its steady
updates/s and env steps/s, and the ratio of its seconds to the project's. Writes
benchmarks/results/peer_sac.json.

The peers (`sb3`, and `sbx` with --sbx):
- Env: `auvjax.gym.WaypointVectorEnv` (train.py's defaults: `TrainConfig().env`, 256 envs) behind an
  SB3 `VecEnv` (`make_vec_env`): SAME_STEP auto-reset as SB3 wants it, `final_obs` ->
  `infos[i]["terminal_observation"]`, truncated and not terminated -> `"TimeLimit.truncated"` (SB3
  then bootstraps a time-out, as auvjax does). Training episodes: the gym env's of `reset(seed=--seed)`
  (`evaluate.py --seed`'s test episodes; disjoint from the validation episodes).
- Observation: the env's vector times `observations.input_scale` (positions, position errors and
  distance divided by sac.input_length_scale = 10 m), so the peer sees exactly what auvjax's nets
  see after their own input scaling.
- SAC: auvjax's values wherever SB3 has the knob: hidden 256 x 256, leaky ReLU 0.01 (`--activation
  relu`: SB3's default), batch 512, Adam 1e-3, gamma 0.99, tau 0.02, SBX's critics layer-normalised
  when the project's are (its `layer_norm`; SB3's SAC has no such knob), fixed entropy coefficient
  0.025 (auvjax's alpha; `--ent-coef auto`: SB3's learned one, target entropy -6), uniform random
  actions and no update for the first 5000 transitions, 500 000 transitions of replay, 4 gradient
  updates per vector step (train_freq 1, gradient_steps 4), torch threads = os.cpu_count()
  (--torch-threads; on cores another process keeps busy, 2 threads ran 15x slower than 1 here).
  What remains different: SB3's and SBX's SAC is the 2018b one (twin Q and target Qs, no V net;
  auvjax's default is v1: one Q, V and target V), their own initialisation (torch's and flax's
  defaults; auvjax: uniform +-3e-3) and their own replay buffer (per-env rings of buffer_size /
  num_envs).
- Timing: "train s" is the wall clock inside `model.learn` (env steps, updates and SB3's own work;
  the gym env's jit compile is done before and reported apart; SBX's own jit compiles fall in its
  first learn and count), without the validations. The
  project's "train s" is its wall clock at the validated model without the compile and without
  the validations before it (its checkpoint writes stay in). --max-minutes bounds the peers'
  train s (a callback ends `learn` there) and the project's whole command (train.py --max-minutes).

Validation: `auvjax.gym_validation.GymPathValidation` rolls the validation episodes of `auvjax.training.validation`
(`validation_keys(--validation-episodes, 0)`, 200 by default) through the gym adapter's own step
(`auvjax.gym.start_envs` / `step_envs`: the gym episode numbered -1 - i as int32 is the fold-in of
2**32 - 1 - i, validation episode i) with the policy's deterministic action and reduces the first
episode of each env as `validation.episode_stats` does: success, collision, divergence, time-out
(first in metrics.OUTCOMES order), mean steps, and mean over episodes of the sum of
info["command_norm"] (||u|| of the command as the thrusters took it: `metrics.command_norm`, the
project's mean_sum_u). The PID on this path matches `validation.baseline_stats_row` up to float32
rounding (this run's "pid_gym_path"; tests/training/test_peer_validation.py): the same outcome in every
episode, but the gym path is another XLA program (one jitted step per call, not the rollout's
scan), and the rounding, grown over hundreds of steps, moves a few episodes' arrival by a step or
three (200 default episodes: 100 % both, mean sum ||u|| 158807.844 against 158861.587, +3.4e-4).
A peer whose mean sum ||u|| comes within ~0.1 % of the PID's is at parity or not by that rounding.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import importlib.util
import math
import os
import shutil
import time
from typing import Any

import numpy as np

from auvjax import gym as gym_lib
from auvjax.config import EnvConfig, TrainConfig
from auvjax.evaluation import selection
from auvjax.evaluation.parity import STOP_RATIOS, first_row, reached
from auvjax.files import provenance, results
from auvjax.gym_validation import GymPathValidation, PidActor, input_scale
from auvjax.task import env as env_lib
from auvjax.training import validation

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")


class ModelActor:
    """An SB3 / SBX model's deterministic action on the scaled observation vector."""

    def __init__(self, model: Any, scale: np.ndarray):
        self.model, self.scale = model, scale

    def start(self, envs: gym_lib.Envs) -> None:
        del envs

    def __call__(self, envs: gym_lib.Envs) -> np.ndarray:
        action, _ = self.model.predict(np.asarray(envs.vector) * self.scale, deterministic=True)
        return action


def make_vec_env(num_envs: int, config: EnvConfig, seed: int, scale: np.ndarray) -> Any:
    """An SB3 VecEnv over `WaypointVectorEnv` with scaled observations (module docstring); its jit compiled."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    class WaypointSb3VecEnv(VecEnv):
        def __init__(self) -> None:
            self.gym_env = gym_lib.WaypointVectorEnv(num_envs, config)
            single = gym_lib.observation_space(self.gym_env.config, self.gym_env.params.vehicle)
            space = spaces.Box(single.low * scale, single.high * scale, dtype=np.float32)
            super().__init__(num_envs, space, self.gym_env.single_action_space)
            tic = time.perf_counter()  # compile the gym env's reset and step; the seeded reset below starts over
            self.gym_env.reset(seed=seed)
            self.gym_env.step(np.zeros(self.gym_env.action_space.shape, np.float32))
            self.compile_s = time.perf_counter() - tic
            self._seeded = False
            self._actions: np.ndarray | None = None

        def reset(self) -> np.ndarray:
            obs, _ = self.gym_env.reset(seed=None if self._seeded else seed)
            self._seeded = True
            return obs * scale

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = actions

        def step_wait(self) -> Any:
            obs, reward, terminated, truncated, infos = self.gym_env.step(self._actions)
            done = terminated | truncated
            out: list[dict[str, Any]] = [{} for _ in range(num_envs)]
            for i in np.flatnonzero(done):  # SAME_STEP: obs[i] is already the next episode's first
                out[i] = {"terminal_observation": infos["final_obs"][i] * scale,
                          "is_success": bool(infos["final_info"]["is_success"][i]),
                          "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
            return obs * scale, reward.astype(np.float32), done, out

        def close(self) -> None:
            self.gym_env.close()

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            value = None if attr_name == "render_mode" else getattr(self.gym_env, attr_name)
            return [value] * len(list(self._get_indices(indices)))

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            raise NotImplementedError("the waypoint VecEnv has no per-env attributes to set")

        def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list:
            raise NotImplementedError("the waypoint VecEnv has no per-env methods")

        def env_is_wrapped(self, wrapper_class: Any, indices: Any = None) -> list[bool]:
            return [False] * len(list(self._get_indices(indices)))

    return WaypointSb3VecEnv()


def deadline_callback(deadline: float) -> Any:
    """An SB3 callback that ends `learn` at the first vector step after time.perf_counter() `deadline`."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Deadline(BaseCallback):
        def _on_step(self) -> bool:
            return time.perf_counter() < deadline

    return Deadline()


def make_model(kind: str, env: Any, config: TrainConfig, args: argparse.Namespace) -> Any:
    """SB3's or SBX's SAC with auvjax's hyperparameters (module docstring)."""
    sac = config.sac
    ent_coef: str | float = args.ent_coef if args.ent_coef == "auto" else float(args.ent_coef or sac.alpha)
    kwargs: dict[str, Any] = dict(
        learning_rate=sac.learning_rate, buffer_size=sac.buffer_size, learning_starts=config.learning_starts,
        batch_size=sac.batch_size, tau=sac.tau, gamma=sac.gamma, train_freq=1,
        gradient_steps=config.updates_per_iteration, ent_coef=ent_coef, target_entropy=sac.target_entropy,
        seed=args.seed, verbose=0)
    slope = sac.leaky_relu_slope
    if kind == "sb3":
        import functools

        import torch
        from stable_baselines3 import SAC

        torch.set_num_threads(args.torch_threads)
        activation = torch.nn.ReLU if args.activation == "relu" else functools.partial(torch.nn.LeakyReLU, slope)
        return SAC("MlpPolicy", env, device="cpu", **kwargs,
                   policy_kwargs={"net_arch": list(sac.hidden_sizes), "activation_fn": activation})
    import flax.linen as nn
    from sbx import SAC as SbxSAC

    jax_activation = nn.relu if args.activation == "relu" else (lambda x: nn.leaky_relu(x, slope))
    return SbxSAC("MlpPolicy", env, **kwargs,
                  policy_kwargs={"net_arch": list(sac.hidden_sizes), "activation_fn": jax_activation,
                                 "layer_norm": sac.critic_layer_norm})


def summarize(name: str, rows: list[dict], pid: dict, train_s: float, extra: dict) -> dict:
    """A learner's entry: parity, -25 %, best row, steady rates, curve."""
    last = rows[-1] if rows else {"env_steps": 0, "grad_steps": 0}
    show = lambda row: None if row is None else {k: row[k] for k in (
        "model", "env_steps", "grad_steps", "train_s", "wall_s", "success", "mean_sum_u")}
    for row in rows:
        row.setdefault("member", 0)
    return {"name": name, "parity": show(first_row(rows, pid, 1.0)), "minus_25": show(first_row(rows, pid, 0.75)),
            "best": show(selection.best_model(rows)) if rows else None, "train_s": train_s,
            "env_steps": last["env_steps"], "grad_steps": last["grad_steps"],
            "updates_per_s": last["grad_steps"] / train_s if train_s else math.nan,
            "env_steps_per_s": last["env_steps"] / train_s if train_s else math.nan, **extra, "curve": rows}


def train_peer(kind: str, config: TrainConfig, args: argparse.Namespace, check: GymPathValidation,
               pid: dict) -> dict:
    """Train `kind` in blocks of --every-env-steps, validating after each, until the stop condition or the time."""
    started = time.perf_counter()
    scale = input_scale(config)
    env = make_vec_env(config.num_envs, config.env, args.seed, scale)
    model = make_model(kind, env, config, args)
    setup_s = time.perf_counter() - started
    block = -(-args.every_env_steps // config.num_envs) * config.num_envs
    budget, ratio = args.max_minutes * 60.0, STOP_RATIOS.get(args.stop_at)
    rows: list[dict] = []
    train_s = validation_s = 0.0
    while train_s < budget:
        tic = time.perf_counter()
        model.learn(total_timesteps=block, reset_num_timesteps=False, log_interval=None,
                    callback=deadline_callback(tic + budget - train_s))
        train_s += time.perf_counter() - tic
        tic = time.perf_counter()
        row, _ = check.run(ModelActor(model, scale))
        validation_s += time.perf_counter() - tic
        row.update(model=len(rows) + 1, env_steps=int(model.num_timesteps), grad_steps=int(model._n_updates),
                   train_s=round(train_s, 3), wall_s=round(time.perf_counter() - started, 3))
        rows.append(row)
        print(f"  [{kind}] {row['env_steps']} env steps, {row['grad_steps']} updates, {train_s:.1f} s: "
              f"{selection.format_row(row)}", flush=True)
        if ratio is not None and first_row(rows, pid, ratio) is not None:
            break
    env.close()
    return summarize(kind, rows, pid, train_s, {
        "setup_s": setup_s, "env_compile_s": env.compile_s, "validation_s": validation_s,
        "wall_s": time.perf_counter() - started, "ent_coef": str(model.ent_coef)})


def train_project(config: TrainConfig, args: argparse.Namespace, pid: dict) -> dict:
    """train.py's default trainer, 1 seed, as time_to_parity.measure runs it, stopped like the peers."""
    from auvjax.training.loop import run_training

    out_dir = os.path.join(args.out_dir, "project")
    shutil.rmtree(out_dir, ignore_errors=True)
    episodes = config.total_episodes
    config = dataclasses.replace(config, num_seeds=1, seed=args.seed, out_dir=out_dir, resume=False,
                                 max_minutes=args.max_minutes, validation_seed=0, stop_energy_ratio=None,
                                 checkpoint_episodes=tuple(range(args.project_every, episodes + 1, args.project_every)))
    ratio = STOP_RATIOS.get(args.stop_at)
    validated_at: dict[int, float] = {}  # model -> seconds since the start when its validation ended
    started = time.perf_counter()

    def on_validation(rows: list[dict]) -> bool:
        validated_at[rows[0]["model"]] = time.perf_counter() - started
        return ratio is not None and first_row(rows, pid, ratio) is not None

    summary = run_training(config, progress=False, log=lambda line: print(f"  [project] {line}", flush=True),
                           on_validation=on_validation)
    rows = sorted(selection.read_rows(os.path.join(out_dir, selection.VALIDATION_FILE)), key=lambda r: r["model"])
    compile_s = summary["compile_s"] + summary["validation_compile_s"]
    took = [validated_at[r["model"]] - r["wall_time_s"] for r in rows if r["model"] in validated_at]
    mean_validation = sum(took) / len(took) if took else 0.0
    validated = 0.0
    for row in rows:  # train s: wall clock at the model without the compile and the validations before it
        row.update(train_s=round(row["wall_time_s"] - compile_s - validated, 3), wall_s=row["wall_time_s"])
        validated += (validated_at[row["model"]] - row["wall_time_s"] if row["model"] in validated_at
                      else mean_validation)
    steady_s = summary["wall_time_s"] - compile_s - summary["validation_s"]
    entry = summarize("project", rows, summary["validation"]["pid"], steady_s, {
        "compile_s": compile_s, "validation_s": summary["validation_s"], "wall_s": summary["wall_time_s"],
        "pid_as_the_run_has_it": summary["validation"]["pid"],
        "time_to_parity_style": {"parity": reached(first_row(rows, pid, 1.0), compile_s),
                                 "minus_25": reached(first_row(rows, pid, 0.75), compile_s)}})
    entry.update(env_steps=sum(summary["env_steps"]), grad_steps=sum(summary["grad_steps"]),
                 updates_per_s=sum(summary["grad_steps"]) / steady_s,
                 env_steps_per_s=sum(summary["env_steps"]) / steady_s)
    return entry


def ratios(peer: dict, project: dict) -> dict:
    """The peer's env steps, updates and train s to parity over the project's (a lower bound if it never got there)."""
    mine, theirs = peer["parity"], project["parity"]
    if theirs is None:
        return {"note": "the project did not reach parity: no ratio"}
    if mine is None:
        return {"seconds_at_least": peer["train_s"] / theirs["train_s"], "lower_bound": True}
    return {name: mine[key] / theirs[key] for name, key in (("seconds", "train_s"), ("env_steps", "env_steps"),
                                                             ("updates", "grad_steps"))} | {"lower_bound": False}


def print_table(learners: list[dict]) -> None:
    print(f"{'learner':<8} {'parity: env steps':>17} {'updates':>9} {'train s':>8}  {'-25 %: train s':>14}  "
          f"{'updates/s':>9} {'env steps/s':>11}  best validation")
    for m in learners:
        p, q = m["parity"], m["minus_25"]
        parity = (f"{p['env_steps']:>17} {p['grad_steps']:>9} {p['train_s']:>8.1f}" if p else f"{'not reached':>36}")
        minus = f"{q['train_s']:>14.1f}" if q else f"{'not reached':>14}"
        best = m["best"]
        shown = f"{best['success']:.1f} %, {best['mean_sum_u']:.4g} at {best['train_s']:.0f} s" if best else "-"
        print(f"{m['name']:<8} {parity}  {minus}  {m['updates_per_s']:>9.0f} {m['env_steps_per_s']:>11.0f}  {shown}")


def peer_versions() -> dict[str, str | None]:
    found: dict[str, str | None] = {}
    for name in ("torch", "stable-baselines3", "sbx-rl"):
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            found[name] = None
    return found


def main(argv: list[str] | None = None) -> None:
    default = TrainConfig()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-minutes", type=float, default=10.0,
                        help="per learner: the peers' train s, the project's whole run (train.py --max-minutes)")
    parser.add_argument("--every-env-steps", type=int, default=64_000,
                        help="peers: validate after every this many env steps (rounded up to vector steps)")
    parser.add_argument("--project-every", type=int, default=100, help="project: validate every this many episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sbx", action="store_true", help="also train SBX's SAC (sbx-rl)")
    parser.add_argument("--no-sb3", dest="sb3", action="store_false", help="skip SB3's SAC")
    parser.add_argument("--project", action=argparse.BooleanOptionalAction, default=True,
                        help="also train the project's default (1 seed); --no-project skips it")
    parser.add_argument("--ent-coef", default=None, help=f"peers' entropy coefficient: a number or auto "
                        f"(default: auvjax's alpha, {default.sac.alpha})")
    parser.add_argument("--activation", choices=("leaky_relu", "relu"), default="leaky_relu")
    parser.add_argument("--torch-threads", type=int, default=os.cpu_count() or 1,
                        help="SB3's torch threads (default: every core; 1 on a busy machine, see the docstring)")
    parser.add_argument("--num-envs", type=int, default=default.num_envs)
    parser.add_argument("--validation-episodes", type=int, default=default.validation_episodes)
    parser.add_argument("--stop-at", choices=("never", *STOP_RATIOS), default="parity",
                        help="stop a learner at its first parity (or -25 %%) model; never: run the time out")
    parser.add_argument("--json", default=os.path.join(RESULTS, "peer_sac.json"))
    parser.add_argument("--out-dir", default="runs/peer_sac", help="the project's run folder goes in OUT_DIR/project")
    args = parser.parse_args(argv)
    for wanted, module, package in ((args.sb3, "stable_baselines3", "stable-baselines3"), (args.sbx, "sbx", "sbx-rl")):
        if wanted and importlib.util.find_spec(module) is None:
            parser.error(f"{package} is not installed: pip install -e '.[peer]' (CPU torch first, module docstring)")
    config = dataclasses.replace(TrainConfig(), num_envs=args.num_envs,
                                 validation_episodes=args.validation_episodes)
    env_params = env_lib.make_env_params(config.env)
    pid = validation.baseline_stats_row(env_params, validation.validation_keys(args.validation_episodes, 0))
    check = GymPathValidation(config.env, args.validation_episodes)
    pid_gym, _ = check.run(PidActor(env_params))
    print(f"PID on {args.validation_episodes} validation episodes: {selection.format_row(pid)}; "
          f"through the gym adapter: {selection.format_row(pid_gym)}", flush=True)
    out: dict[str, Any] = {"args": vars(args), "config": dataclasses.asdict(config), "pid": pid,
                           "pid_gym_path": pid_gym, "learners": [], "cpu": provenance.cpu_info(),
                           "versions": provenance.package_versions() | peer_versions()}
    for name in (["sb3"] if args.sb3 else []) + (["sbx"] if args.sbx else []) + (["project"] if args.project else []):
        print(f"{name}: {args.num_envs} envs, at most {args.max_minutes} min", flush=True)
        out["learners"].append(train_project(config, args, pid) if name == "project"
                               else train_peer(name, config, args, check, pid))
        project = next((m for m in out["learners"] if m["name"] == "project"), None)
        if project is not None:
            out["ratios"] = {m["name"]: ratios(m, project) for m in out["learners"] if m["name"] != "project"}
        results.write_json_atomic(args.json, out)
    print_table(out["learners"])
    for name, r in out.get("ratios", {}).items():
        if "seconds" in r:
            print(f"{name} / project: {r['seconds']:.1f}x the seconds, {r['env_steps']:.2f}x the env steps, "
                  f"{r['updates']:.2f}x the updates to parity")
        elif "seconds_at_least" in r:
            print(f"{name} / project: at least {r['seconds_at_least']:.1f}x the seconds (not at parity in its time)")
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
