"""Tune a vehicle's PID: a grid of gain scales on held-out validation episodes, the best by success then energy.

The gains in the vehicle's file (its `pid` block) are the grid's centre. Every combination of a
scale of the translational gains (kp, ki, kd of x, y, z) and one of the rotational gains (roll,
pitch, yaw) flies the same `--episodes` validation episodes (`auvjax.training.validation.validation_keys`,
disjoint from the test episodes of evaluate.py) with the vehicle's default PID settings
(`auvjax.config.vehicle_pid_config`) and the vehicle's task defaults. The rule: the highest
success rate; among those, the combinations within `--energy-tolerance` (1 %) of the lowest mean
sum ||u||; of those, the smallest mean deviation from the line d_delta (the energy is flat over a
broad range of gains, and the study compares the deviation too). Not a speed benchmark; a
reproducible record of how a vehicle's gains were chosen (docs/vehicles.md). Gains that are
their own choice (linear x1, angular x1 chosen) are a local optimum of the rule on this grid.

    python benchmarks/tune_pid.py --vehicle bluerov2_heavy --episodes 200 \
        --out benchmarks/results/tune_pid_bluerov2_heavy.json
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import time

import jax.numpy as jnp

from auvjax import metrics
from auvjax.config import VEHICLE_NAMES, TrainConfig, from_dict, vehicle_pid_config, with_vehicle_defaults
from auvjax.evaluation.episodes import HOST_FIELDS, evaluate_policy
from auvjax.files import provenance, results
from auvjax.policies.pid import env_pid_params, pid_policy
from auvjax.task.env import make_env_params
from auvjax.training import validation

SCALES = (0.25, 0.5, 1.0, 2.0, 4.0)


def scaled_gains(params, linear: float, angular: float):
    """`params` with the translational gains times `linear` and the rotational ones times `angular`."""
    factor = jnp.asarray([linear] * 3 + [angular] * 3, jnp.float32)
    return dataclasses.replace(params, kp=params.kp * factor, ki=params.ki * factor, kd=params.kd * factor)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicle", default="bluerov2_heavy", choices=VEHICLE_NAMES)
    parser.add_argument("--task", default="simple", choices=("simple", "hard"))
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--validation-seed", type=int, default=0)
    parser.add_argument("--scales", type=float, nargs="+", default=list(SCALES))
    parser.add_argument("--energy-tolerance", type=float, default=0.01,
                        help="relative band above the lowest mean sum ||u|| within which the deviation decides")
    parser.add_argument("--out", default=None, help="JSON of every combination's metrics (written atomically)")
    args = parser.parse_args()
    env = from_dict(TrainConfig, with_vehicle_defaults(TrainConfig, {"env": {"vehicle": args.vehicle,
                                                                              "task": args.task}})).env
    env_params = make_env_params(env)
    pid_config = vehicle_pid_config(env_params.vehicle)
    centre = env_pid_params(env_params, pid_config)
    keys = validation.validation_keys(args.episodes, args.validation_seed)
    rows = []
    for linear, angular in itertools.product(args.scales, args.scales):
        tic = time.perf_counter()
        record = evaluate_policy(env_params, pid_policy(pid_config), scaled_gains(centre, linear, angular), keys,
                                 min(args.episodes, 100), fields=HOST_FIELDS)
        summary = metrics.summary(record)
        rows.append({"linear_scale": linear, "angular_scale": angular, "seconds": time.perf_counter() - tic,
                     **{name: summary[name] for name in ("success rate (%)", "collision rate (%)", "timeout rate (%)",
                                                         "mean d_delta (m)", "mean steps",
                                                         "mean sum ||u|| (1e5 rad/s)")}})
        row = rows[-1]
        print(f"linear x{linear:<5g} angular x{angular:<5g} success {row['success rate (%)']:5.1f} %  "
              f"d_delta {row['mean d_delta (m)']:.3f} m  steps {row['mean steps']:6.1f}  "
              f"sum||u|| {row['mean sum ||u|| (1e5 rad/s)']:.3f}e5  ({row['seconds']:.1f} s)", flush=True)
    best_success = max(row["success rate (%)"] for row in rows)
    successful = [row for row in rows if row["success rate (%)"] == best_success]
    lowest = min(row["mean sum ||u|| (1e5 rad/s)"] for row in successful)
    frugal = [row for row in successful if row["mean sum ||u|| (1e5 rad/s)"] <= lowest * (1 + args.energy_tolerance)]
    best = min(frugal, key=lambda row: row["mean d_delta (m)"])
    gains = scaled_gains(centre, best["linear_scale"], best["angular_scale"])
    chosen = {name: [round(float(g), 6) for g in getattr(gains, name)] for name in ("kp", "ki", "kd")}
    print(f"chosen: linear x{best['linear_scale']:g}, angular x{best['angular_scale']:g}: {chosen}")
    if args.out:
        results.write_json_atomic(args.out, {
            "vehicle": args.vehicle, "task": args.task, "episodes": args.episodes,
            "validation_seed": args.validation_seed,
            "rule": f"highest success rate; within {args.energy_tolerance:g} of its lowest mean sum ||u||, the "
                    "smallest mean d_delta",
            "centre_gains": dataclasses.asdict(env_params.vehicle.pid_gains),
            "pid_config": dataclasses.asdict(pid_config),
            "env": dataclasses.asdict(env), "rows": rows, "chosen": {**best, "gains": chosen},
            "cpu": provenance.cpu_info(), "versions": provenance.package_versions()})


if __name__ == "__main__":
    main()
