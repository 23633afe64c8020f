"""Export a trained SAC actor as an ONNX file for onnxruntime, with a JSON of its input and output (docs/deploy.md).

`--model RUN_DIR` takes the member's best model on the run's validation (as evaluate.py),
`RUN_DIR:N` model N, `RUN_DIR:latest` the newest checkpoint; `--member I` picks member I (a seed,
or a seed of a --grid setting). Writes `--out` (default RUN_DIR/export/model_<N>_member_<I>.onnx):
the deterministic actor u = max_command_rad_s * tanh(mean(observation)), input `observation`
[batch, obs_dim] float32 (the raw observation vector, in the units the JSON lists), output
`thruster_command` [batch, n] float32 [rad/s] for a thruster vehicle, `actuator_command` [batch, 3]
(rudder, stern planes, propeller, fractions of their full scale) for a fin vehicle; and the same name
with .json: the observation variant and each value's name, unit and meaning, the actuators, their
units, limits and signs, the control period, the source run and the package versions. Then it runs
the ONNX file under onnxruntime on `--check-observations` observations of the training env (half met
by the vehicle's baseline, the PID or a fin vehicle's autopilot, half by the actor itself) and
prints the largest difference from the JAX actor: at most 1e-5 of max_command_rad_s (the normalised
actions agree to 1e-5), else exit 1. Then it times one single-observation inference (median of
`--timing-calls` calls after a warm-up, one thread) against the control period. `--ensemble` exports
every seed of the run as one actor (default RUN_DIR/export/ensemble_models_<N0>_<N1>_....onnx), each
at the model --model selects for it: the controller `evaluate.py --ensemble` flies, the mean of the
seeds' commands (an ONNX `Mean` of the members' outputs), checked and timed the same way. Needs the
export extra: pip install -e ".[export]".
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from auvjax.cli import fail, run_script
from auvjax.config import ConfigError


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line (module docstring as --help)."""
    parser = argparse.ArgumentParser(prog="export.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="RUN_DIR (best validated model), RUN_DIR:N or RUN_DIR:latest")
    parser.add_argument("--member", type=int, default=0, help="member (seed) index of a multi-seed run (default 0)")
    parser.add_argument("--ensemble", action="store_true", help="every seed of the run as one actor, the mean of "
                        "their commands (as evaluate.py --ensemble); --member is not used")
    parser.add_argument("--out", default=None, help="the .onnx file to write (default RUN_DIR/export/"
                        "model_<N>_member_<I>.onnx); its .json is written beside it")
    parser.add_argument("--check-observations", type=int, default=1000,
                        help="observations of the check against the JAX actor (even, >= 2; default 1000)")
    parser.add_argument("--timing-calls", type=int, default=2000, help="timed single-observation inferences")
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.check_observations < 2 or args.check_observations % 2:
        fail(f"--check-observations must be an even number >= 2, got {args.check_observations}")
    if args.timing_calls < 1:
        fail(f"--timing-calls must be >= 1, got {args.timing_calls}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Export, check and time; returns the exit code (2 with one line on bad input, 1 if the check fails)."""
    args = parse_args(argv)
    from auvjax.export import check, to_onnx  # after parsing, so --help does not wait for JAX
    from auvjax.files.checkpoints import CheckpointError
    from auvjax.vehicles import load_vehicle

    try:
        to_onnx.require("onnxruntime")
        if args.ensemble:
            models, onnx_path, json_path = to_onnx.export_ensemble(args.model, args.out)
        else:
            single, onnx_path, json_path = to_onnx.export_actor(args.model, args.member, args.out)
            models = [single]
    except (ConfigError, CheckpointError) as error:
        fail(str(error))
    model, source = models[0], models[0].source
    variant = f"{model.config.env.observation}, obs_dim {model.networks.obs_dim}"
    if args.ensemble:
        described = "; ".join(f"model {m.source['model']} (member {m.source['seed_index']}, seed {m.source['seed']}, "
                              f"{m.source['episodes']} episodes)" for m in models)
        print(f"exported an ensemble of {described} of {source['run_dir']} ({variant}) to {onnx_path} and "
              f"{json_path}")
    else:
        print(f"exported model {source['model']} of {source['run_dir']} (member {source['seed_index']}, seed "
              f"{source['seed']}, {source['episodes']} episodes; {variant}) to {onnx_path} and {json_path}")
    observations = check.check_observations(models, args.check_observations)
    session = check.make_session(onnx_path)
    max_command = model.config.env.max_command_rad_s
    unit = load_vehicle(model.config.env.vehicle).actuators.command_labels.unit
    errors = check.command_errors(check.onnx_commands(session, observations),
                                         check.jax_commands(models, observations), max_command)
    passed = errors["full_scale"] <= check.TOLERANCE
    print(f"onnxruntime vs JAX on {len(observations)} observations of the training env (half its baseline, half "
          f"this actor): max |u_onnx - u_jax| = {errors['max_abs_rad_s']:.2e} {unit} = {errors['full_scale']:.2e} of "
          f"max_command_rad_s {max_command:g} ({'ok' if passed else 'FAILED'}, tolerance "
          f"{check.TOLERANCE:g}); relative to |u_jax| where |u_jax| >= 1 % of it: {errors['relative']:.2e}")
    timing = check.time_inference(session, observations[0], calls=args.timing_calls)
    period_us = model.config.env.control_dt * 1e6
    print(f"one inference (1 observation, onnxruntime CPU, 1 thread): median {timing['median_us']:.1f} us, "
          f"99th percentile {timing['p99_us']:.1f} us over {timing['calls']} calls; "
          f"{100 * timing['median_us'] / period_us:.3f} % of the {period_us / 1e3:g} ms control period")
    return 0 if passed else 1


if __name__ == "__main__":
    run_script(main, "stopped (Ctrl-C): the export files appear whole or not at all")
