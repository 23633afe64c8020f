"""The PID's table on both tasks for every guidance, noise and rate variant (the study's PID as it ran).

Each variant runs `evaluate.py --policy pid`'s rollout and metrics on the same paired episodes
(`--episodes`, `--seed`), on both tasks with the default waypoint box (the published code's, the
one the thesis's tables came from) and with the thesis text's box (`env.waypoint_box: text`):
the guidance (the study's trajectory or the earlier setpoint), the noise (the study's code:
Gaussian per sample, the PID reading its odometry; or the project's earlier uniform channel noise
redrawn every 100 steps), the controller rate (10 Hz or the study's 20 Hz) and the actuator
noise (the env's on every command, or none on the PID's, as in the study's code where the PID's
commands bypassed the env). Writes pid_table.json and pid_table.md
into --out-dir. Not a speed benchmark: a quality table, quoted in the docs. `--tasks` and
`--variants` (the letters of pid_table.md's legend) run a part of the table.

    python benchmarks/pid_table.py --episodes 500 --seed 0 --out-dir benchmarks/results/pid_table
"""

from __future__ import annotations

import argparse
import json
import os
import time

from auvjax import metrics, rollout
from auvjax.config import EnvConfig, PidConfig
from auvjax.evaluation.episodes import HOST_FIELDS, evaluate_policy
from auvjax.files import provenance, results
from auvjax.policies.pid import env_pid_params, pid_policy
from auvjax.task.env import make_env_params

EARLIER_NOISE = dict(noise_distribution="uniform", noise_period=100, controller_sensors="channels")
NO_ACTUATOR_NOISE = dict(action_noise_low=0.0, action_noise_high=0.0)

# name -> (EnvConfig changes, PidConfig changes)
VARIANTS = {
    "setpoint, earlier noise": (EARLIER_NOISE, {"guidance": "setpoint"}),
    "trajectory, earlier noise": (EARLIER_NOISE, {}),
    "setpoint, study noise": ({}, {"guidance": "setpoint"}),
    "trajectory, study noise (default)": ({}, {}),
    "trajectory, study noise, 20 Hz": ({}, {"ticks_per_step": 2}),
    "trajectory, study noise, PID without actuator noise": (NO_ACTUATOR_NOISE, {}),
    "trajectory, study noise, 20 Hz, PID without actuator noise": (NO_ACTUATOR_NOISE, {"ticks_per_step": 2}),
}
LETTERS = {name: chr(ord("A") + i) for i, name in enumerate(VARIANTS)}  # pid_table.md's legend
# (label, task, waypoint box): the default boxes (the published code's, which the thesis's tables
# came from) and the thesis text's, for both tasks
TASKS = (("simple", "simple", "code"), ("hard", "hard", "code"),
         ("simple, text box", "simple", "text"), ("hard, text box", "hard", "text"))


def run_variant(task: str, box: str, env_changes: dict, pid_changes: dict, episodes: int, seed: int,
                chunk: int) -> dict:
    env_params = make_env_params(EnvConfig(task=task, waypoint_box=box, **env_changes))
    pid_config = PidConfig(**pid_changes)
    params = env_pid_params(env_params, pid_config)
    tic = time.perf_counter()
    record = evaluate_policy(env_params, pid_policy(pid_config), params, rollout.episode_keys(seed, episodes), chunk,
                             fields=HOST_FIELDS)
    return {"metrics": metrics.summary(record), "seconds": time.perf_counter() - tic}


ROWS = ("success rate (%)", "collision rate (%)", "timeout rate (%)", "mean d_delta (m)", "mean ||u|| (rad/s)",
        "mean steps", "mean sum ||u|| (1e5 rad/s)")


def markdown(table: dict[str, dict], episodes: int, seed: int) -> str:
    """One markdown table per task: a column per variant (lettered, with a legend), a row per metric."""
    names_run = {name for rows in table.values() for name in rows}
    lines = [f"Variants ({episodes} paired episodes of seed {seed} per task):", ""]
    lines += [f"- {LETTERS[name]}: {name}" for name in VARIANTS if name in names_run] + [""]
    for task, rows in table.items():
        names = list(rows)
        lines += [f"### {task}", "", "| metric | " + " | ".join(LETTERS[n] for n in names) + " |",
                  "|---|" + "---:|" * len(names)]
        for row in ROWS:
            cells = " | ".join(results.format_value(row, rows[n]["metrics"][row]) for n in names)
            lines.append(f"| {row.replace('||', '‖')} | {cells} |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--chunk", type=int, default=100)
    parser.add_argument("--out-dir", default="benchmarks/results/pid_table")
    parser.add_argument("--tasks", nargs="+", choices=[label for label, _, _ in TASKS], default=None,
                        help="the tasks run (default all)")
    parser.add_argument("--variants", nargs="+", choices=list(LETTERS.values()), default=None,
                        help="the variants run, by their letters in pid_table.md's legend (default all)")
    args = parser.parse_args()
    table: dict[str, dict] = {}
    for label, task, box in TASKS:
        if args.tasks and label not in args.tasks:
            continue
        for name, (env_changes, pid_changes) in VARIANTS.items():
            if args.variants and LETTERS[name] not in args.variants:
                continue
            row = run_variant(task, box, env_changes, pid_changes, args.episodes, args.seed, args.chunk)
            table.setdefault(label, {})[name] = row
            m = row["metrics"]
            print(f"{label:16s} {name:58s} success {m['success rate (%)']:5.1f} %  "
                  f"timeout {m['timeout rate (%)']:4.1f} %  d_delta {m['mean d_delta (m)']:5.2f} m  "
                  f"steps {m['mean steps']:6.1f}  "
                  f"sum||u|| {m['mean sum ||u|| (1e5 rad/s)']:.3f}e5  ({row['seconds']:.1f} s)", flush=True)
    os.makedirs(args.out_dir, exist_ok=True)
    meta = {"episodes": args.episodes, "seed": args.seed, "versions": provenance.package_versions(),
            "tasks_env": {label: {"task": task, "waypoint_box": box} for label, task, box in TASKS},
            "variants": {name: {"env": e, "pid": p} for name, (e, p) in VARIANTS.items()}}
    results.write_json_atomic(os.path.join(args.out_dir, "pid_table.json"), {**meta, "tasks": table})
    results.write_text_atomic(os.path.join(args.out_dir, "pid_table.md"), markdown(table, args.episodes, args.seed))
    print(json.dumps({task: list(rows) for task, rows in table.items()}))


if __name__ == "__main__":
    main()
