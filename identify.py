"""Fit a vehicle file's parameters to a logged dive through auvjax's dynamics (docs/identification.md).

`python identify.py --log DIVE.csv --vehicle NAME --fit GROUP [GROUP ...] --out NEW.json` simulates
the logged commands through the vehicle's dynamics over short windows, each from its own start, and
fits the parameter groups asked for by Levenberg-Marquardt. The groups come from the vehicle's kind:
a thruster vehicle's linear_damping, quadratic_damping, added_mass, rotor_constant, center_of_buoyancy,
center_of_gravity, buoyancy, mass; a fin vehicle's (the REMUS 100) linear_damping, added_mass,
center_of_buoyancy, buoyancy, mass, fin_lift (the rudder's and stern planes' lift slopes), hull_drag
(the hull's drag and cross-flow drag coefficients), hull_lift; either's current (a constant ocean
current, fitted but not written). It prints each parameter's file value, fitted value and standard deviation,
names the parameters the log does not excite (they keep the file's values), prints the prediction
error on held-out windows (every fifth) before and after, writes NEW.json (the vehicle file with the
fitted numbers, each citing the log and the date: `train.py --vehicle NEW.json` trains on it), NEW.png
(logged against simulated velocities) and NEW.report.json. The log's format: docs/identification.md §1.

`python identify.py --make-log DIVE.csv --vehicle NAME [--seconds S]` writes a synthetic dive of the
vehicle instead: the excitation of docs/identification.md §3 (thrusters) or §6 (fins) with the task's
sensor noise and a current, for trying the fit on a vehicle whose numbers are known. Exit 2 on a bad log (one line).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

from auvjax.cli import fail, run_script

if TYPE_CHECKING:  # imported where used: --help answers before JAX loads
    from auvjax.vehicles import Vehicle


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line (module docstring as --help)."""
    parser = argparse.ArgumentParser(prog="identify.py", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--vehicle", required=True, help="a shipped vehicle's name or a vehicle file (.json): "
                        "the starting values, and the actuators the log's command columns follow")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--log", help="the dive to fit (CSV, docs/identification.md §1)")
    mode.add_argument("--make-log", metavar="DIVE.csv", help="write a synthetic dive of --vehicle instead of fitting")
    parser.add_argument("--fit", nargs="+", metavar="GROUP",
                        help="the parameter groups to fit, of the vehicle kind's (above; a group the kind does not "
                        "have is refused, naming the kind's)")
    parser.add_argument("--out", help="the fitted vehicle file to write (.json); NEW.png and NEW.report.json beside it")
    parser.add_argument("--window", type=int, default=21, help="samples per window (21: 2 s at 10 Hz)")
    parser.add_argument("--max-steps", type=int, default=100, help="Levenberg-Marquardt steps at most")
    parser.add_argument("--seconds", type=float, default=600.0, help="--make-log: the dive's length [s]")
    parser.add_argument("--rate", type=float, default=10.0, help="--make-log: samples per second [Hz]")
    parser.add_argument("--seed", type=int, default=0, help="--make-log: the excitation's and noise's seed")
    parser.add_argument("--current", type=float, nargs=3, default=(0.1, -0.05, 0.0), metavar=("X", "Y", "Z"),
                        help="--make-log: a constant current, world ENU [m/s]")
    parser.add_argument("--sensor-noise", type=float, nargs=2, default=(0.05, 0.1), metavar=("LOW", "HIGH"),
                        help="--make-log: each channel's noise scale range, the task's [SI unit of the channel]")
    parser.add_argument("--action-noise", type=float, nargs=2, default=(0.0, 0.0), metavar=("LOW", "HIGH"),
                        help="--make-log: the commands' noise scale range, fraction of the command limit")
    args = parser.parse_args(argv)
    if args.log is not None and (not args.fit or not args.out):
        parser.error("a fit needs --fit GROUP ... and --out NEW.json")
    if args.out is not None and not args.out.endswith(".json"):
        parser.error(f"--out {args.out}: a vehicle file ends in .json")
    problem = option_problem(args)
    if problem:
        fail(problem)
    return args


MAX_CURRENT_M_S = 5.0  # --current's speed at most: the fastest tidal streams


def option_problem(args: argparse.Namespace) -> str | None:
    """The first option out of its range, as one line (None if all are in range)."""
    finite = lambda *values: all(math.isfinite(v) for v in values)
    if args.window < 3:
        return f"--window must be >= 3 samples, got {args.window}"
    if args.max_steps < 1:
        return f"--max-steps must be >= 1, got {args.max_steps}"
    if not (finite(args.rate) and args.rate > 0):
        return f"--rate must be a finite number of samples per second > 0, got {args.rate}"
    if not (finite(args.seconds) and args.seconds * args.rate >= 1):
        return (f"--seconds must be finite and give at least 2 samples at --rate {args.rate} "
                f"(>= {1 / args.rate:g} s), got {args.seconds}")
    ranges = (("--sensor-noise", args.sensor_noise, math.inf), ("--action-noise", args.action_noise, 1.0))
    for flag, (low, high), top in ranges:
        if not (finite(low, high) and 0 <= low <= high <= top):
            bound = "" if top == math.inf else f" <= {top:g}"
            return f"{flag} LOW HIGH must be finite with 0 <= LOW <= HIGH{bound}, got {low} {high}"
    if not finite(*args.current) or math.hypot(*args.current) > MAX_CURRENT_M_S:
        return (f"--current X Y Z must be finite, at most {MAX_CURRENT_M_S:g} m/s in speed, "
                f"got {' '.join(map(str, args.current))}")
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Fit (or make a synthetic log); exit 0, or 2 on bad input (one line)."""
    from auvjax.vehicles import load_vehicle

    args = parse_args(argv)
    try:
        vehicle = load_vehicle(args.vehicle)
    except ValueError as error:
        fail(str(error))
    if args.make_log is not None:
        return make_log(args, vehicle)
    return identify(args, vehicle)


def make_log(args: argparse.Namespace, vehicle: Vehicle) -> int:
    from auvjax.identification.fin_dive import make_vehicle_dive
    from auvjax.identification.log import write_log

    log = make_vehicle_dive(vehicle.numbers(), seconds=args.seconds, rate_hz=args.rate, seed=args.seed,
                            current=tuple(args.current), sensor_noise=tuple(args.sensor_noise),
                            action_noise=tuple(args.action_noise))
    write_log(args.make_log, log)
    print(f"wrote {args.make_log}: {len(log.time)} samples over {log.time[-1]:.1f} s of {args.vehicle}")
    return 0


def identify(args: argparse.Namespace, vehicle: Vehicle) -> int:
    from auvjax.files.results import write_json_atomic as write_json
    from auvjax.identification.fit import fit
    from auvjax.identification.log import LogError, read_log
    from auvjax.identification.parameters import Parametrisation
    from auvjax.identification.report import error_table, fitted_vehicle, kept_groups, parameter_table, plot_fit

    try:
        data = vehicle.numbers()  # the file's numbers: the fit starts from them and writes a file of them
        parametrisation = Parametrisation(data, tuple(args.fit))  # a group the vehicle's kind lacks: one line
        log = read_log(args.log, vehicle.actuators.command_names)
        result = fit(log, parametrisation, window=args.window, max_steps=args.max_steps)
    except (LogError, ValueError) as error:
        fail(str(error))
    print(parameter_table(result))
    unexcited = [q.label for q, excited in zip(parametrisation.parameters, result.is_excited, strict=True)
                 if not excited]
    if unexcited:
        print(f"warning: the log does not excite {', '.join(unexcited)} (std above the limit); their groups keep "
              "the file's values: log a dive that moves on those axes")
    print(f"\nprediction error on {result.held_out.time.shape[0]} held-out windows (RMS):\n{error_table(result)}")
    written = fitted_vehicle(data, result, args.log)
    write_json(args.out, written)
    stem = os.path.splitext(args.out)[0]
    plot_fit(result, f"{stem}.png")
    report = {"log": args.log, "vehicle": args.vehicle, "fit": list(parametrisation.groups),
              "written": kept_groups(result), "solver_steps": result.solver_steps, "seconds": result.seconds,
              "compile_seconds": result.compile_seconds,
              "residuals": result.num_residuals,
              "parameters": [{"name": q.label, "file": q.file_value, "start": q.start, "fitted": float(v),
                              "std": float(s), "excited": bool(e)}
                             for q, v, s, e in zip(parametrisation.parameters, result.values, result.std,
                                                   result.is_excited, strict=True)],
              "held_out_rms": {"before": result.rmse_before.tolist(), "after": result.rmse_after.tolist()}}
    write_json(f"{stem}.report.json", report)
    print(f"\n{result.solver_steps} solver steps, {result.seconds:.1f} s ({result.compile_seconds:.1f} s of it "
          f"compiling); wrote {args.out}, "
          f"{stem}.png, {stem}.report.json")
    print(f"train on it: python train.py --vehicle {args.out}")
    return 0


if __name__ == "__main__":
    run_script(main)
