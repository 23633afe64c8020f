"""One episode of the Gymnasium env flown by an exported actor alone: onnxruntime and numpy in the control loop.

`export.py --model RUN_DIR` writes the ONNX file and its JSON (docs/deploy.md). This script reads
both, builds `auvjax/Waypoint-v0` with the training run's env (the JSON's source.env, so
the observation variant is the one the actor expects), and runs one episode: at every step the
observation goes into the ONNX session, its output (`thruster_command` [rad/s], or a fin vehicle's
`actuator_command`: the JSON's output.name and output.unit) divided by the JSON's
max_command_rad_s is the env's normalised action. Nothing in the loop calls JAX; constructing and
stepping the env does (auvjax.gym simulates the vehicle with it), the policy does not. It prints the
outcome (arrived, collision, diverged or timeout), the steps, the sum of ||u|| and the median time
of one inference.

    .venv/bin/python export.py --model runs/train
    .venv/bin/python examples/onnx_episode.py runs/train/export/model_<N>_member_0.onnx --seed 0
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium
import numpy as np
import onnxruntime

import auvjax.gym  # noqa: F401  (registers auvjax/Waypoint-v0; builds the env with JAX)


def outcome(info: dict, terminated: bool, truncated: bool) -> str:
    """The episode's end as the evaluation names it."""
    if info["is_success"]:
        return "arrived"
    if info["is_collision"]:
        return "collision"
    if info["is_diverged"]:
        return "diverged"
    return "timeout" if truncated else "running"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("onnx", help="the exported actor (.onnx); its .json must lie beside it")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (reset(seed=...), as evaluate.py --seed)")
    parser.add_argument("--max-steps", type=int, default=None, help="timeout [steps] (default: the training env's)")
    args = parser.parse_args()
    with open(os.path.splitext(args.onnx)[0] + ".json", encoding="utf-8") as f:
        contract = json.load(f)
    env_fields = dict(contract["source"]["env"])
    if args.max_steps is not None:
        env_fields["max_steps"] = args.max_steps
    env = gymnasium.make("auvjax/Waypoint-v0", **env_fields)
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = 1
    session = onnxruntime.InferenceSession(args.onnx, sess_options=options, providers=["CPUExecutionProvider"])
    input_name, max_command = contract["input"]["name"], contract["output"]["max_command_rad_s"]

    observation, _ = env.reset(seed=args.seed)
    assert observation.shape == (contract["input"]["obs_dim"],), "the env's observation is not the actor's input"
    steps, sum_u, inference_s = 0, 0.0, []
    terminated = truncated = False
    info: dict = {}
    while not (terminated or truncated):  # the control loop: onnxruntime and numpy only
        start = time.perf_counter()
        command = session.run(None, {input_name: observation[None].astype(np.float32)})[0][0]  # [output.unit]
        inference_s.append(time.perf_counter() - start)
        observation, _, terminated, truncated, info = env.step(command / max_command)
        steps += 1
        sum_u += info["command_norm"]
    dt = contract["control"]["control_dt_s"]
    print(f"outcome: {outcome(info, terminated, truncated)} after {steps} steps ({steps * dt:.1f} s), "
          f"sum ||u|| = {sum_u:.6e} {contract['output']['unit']}, final distance {info['distance']:.2f} m, "
          f"median inference {1e6 * float(np.median(inference_s)):.1f} us")


if __name__ == "__main__":
    main()
