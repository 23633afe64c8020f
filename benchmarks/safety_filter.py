"""A safety filter measured: the SAC hands the vehicle to the PID for good once it comes near a collision plane.

    .venv/bin/python benchmarks/safety_filter.py runs/test_seed4242_m1184 [--margin 5] [--json out.json]

Reads an evaluate.py folder (config.json, sac_model.json, episodes.csv) and flies its test episodes
again (same keys, same chunks) with the filtered controller: the SAC acts until the controller's own
odometry puts the vehicle within `--margin` m of a wall, the surface or the floor; from that step on
the PID flies the episode, its go-to started afresh from there (`pid_policy`'s carry re-initialised).
The filter is part of the controller: it reads the PID's sensors (the noisy odometry). Prints the
SAC's, the filtered controller's and the PID's failures by kind with their exact 95 % intervals,
mean Σ‖u‖, and the share of the filtered controller's steps the PID flew (the step the true
position first comes within the margin, 0.05-0.1 m from the odometry's). Never asserts.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from auvjax import metrics, rollout
from auvjax.evaluation import failures
from auvjax.evaluation.controllers import make_controllers, mission_spec
from auvjax.evaluation.episodes import HOST_FIELDS, evaluate_policy
from auvjax.files import results
from auvjax.policies.base import Policy
from auvjax.task.env import EnvParams, make_env_params


def clearance(position: Any, env_params: EnvParams) -> Any:
    """Distance [m] of a world position (..., 3) to the nearest collision plane (walls, surface, floor)."""
    walls = env_params.xy_limit - jnp.maximum(jnp.abs(position[..., 0]), jnp.abs(position[..., 1]))
    return jnp.minimum(walls, jnp.minimum(env_params.z_max - position[..., 2], position[..., 2] - env_params.z_min))


def filtered_policy(sac: Policy, pid: Policy, env_params: EnvParams, margin: float) -> Policy:
    """The SAC until the odometry is within `margin` [m] of a plane, then the PID for the rest of the episode."""
    def init_carry(params: Any, obs: Any) -> Any:
        sac_params, pid_params = params
        return {"handed": jnp.zeros((), bool), "sac": sac.init_carry(sac_params, obs),
                "pid": pid.init_carry(pid_params, obs)}

    def act(params: Any, carry: Any, obs: Any, key: Any) -> tuple[Any, Any]:
        sac_params, pid_params = params
        handed = carry["handed"] | (clearance(obs.sensors.position, env_params) < margin)
        starts = handed & ~carry["handed"]  # the PID's go-to begins where it takes over
        pid_carry = jax.tree.map(lambda fresh, old: jnp.where(starts, fresh, old),
                                 pid.init_carry(pid_params, obs), carry["pid"])
        key_sac, key_pid = jax.random.split(key)
        sac_command, sac_carry = sac.act(sac_params, carry["sac"], obs, key_sac)
        pid_command, pid_carry = pid.act(pid_params, pid_carry, obs, key_pid)
        command = jnp.where(handed, pid_command, sac_command)
        return command, {"handed": handed, "sac": sac_carry, "pid": pid_carry}

    return Policy(init_carry=init_carry, act=act, reads_sensors=True)


def row_of(label: str, record: Any, env_params: EnvParams, margin: float) -> dict:
    """`failures.record_row` plus the share of the steps from the first one within `margin` on (true position)."""
    row = failures.record_row(label, record)
    steps = np.asarray(metrics.episode_length(record))
    near = (np.asarray(clearance(jnp.asarray(record.position), env_params)) < margin) & record.valid
    first = np.where(near.any(axis=-1), near.argmax(axis=-1), steps)
    return {**row, "pid_share_of_steps": float(np.sum(steps - first) / np.sum(steps)),
            "episodes_handed": int(np.sum(near.any(axis=-1)))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", help="an evaluate.py output folder with a SAC (--model)")
    parser.add_argument("--margin", type=float, default=5.0, help="distance to a collision plane that hands over [m]")
    parser.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = parser.parse_args()
    config = failures.folder_config(args.folder)
    env_params = make_env_params(config.env)
    pid, sac = make_controllers(config, env_params)
    keys = rollout.episode_keys(config.seed, config.episodes)
    record = evaluate_policy(env_params, filtered_policy(sac.policy, pid.policy, env_params, args.margin),
                             (sac.params, pid.params), keys, config.chunk, fields=HOST_FIELDS,
                             mission=mission_spec(config, env_params))
    rows = [row_of(f"SAC + PID within {args.margin:g} m of a plane", record, env_params, args.margin)]
    rows.extend(failures.recorded_rows(args.folder, ("SAC", "PID")))  # the test's own rows, the same episodes
    print(f"{config.model}, {config.episodes} test episodes of seed {config.seed}")
    share = lambda row: (f"{100 * row['pid_share_of_steps']:.2f} % ({row['episodes_handed']} episodes)"
                         if "pid_share_of_steps" in row else "")
    print(failures.row_table(rows, ("PID's share", share)))
    if args.json:
        results.write_json_atomic(args.json, {"folder": args.folder, "model": config.model, "margin_m": args.margin,
                                              "rows": rows})
    print(json.dumps(rows[0]))


if __name__ == "__main__":
    main()
