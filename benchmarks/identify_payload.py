"""The worked example of docs/identification.md: the BlueROV2 Heavy with a payload, its dive logged and fitted.

The true vehicle: the shipped BlueROV2 Heavy with a 2 kg payload mounted 0.10 m forward of and 0.15 m
below the old centre of gravity, trimmed by 2 L of foam (so the vehicle stays about as buoyant as it
was): mass 15.5 kg; the centre of gravity moves (0.013, 0, -0.019) m, so the centre of buoyancy and
every thruster sit that much nearer to it (the fit's center_of_gravity group); roll and pitch inertia
grow by the payload's m d^2 (no group fits the inertia: a model error the added mass absorbs); the
payload's box raises the translational quadratic damping by 20 % and the added mass by 10 %. The
user weighs the vehicle (15.5 kg, written into the starting file) and fits the rest.
`python identify.py --make-log` flies the true vehicle for --seconds (default 600 s at 10 Hz, the
task's sensor noise, a 0.1 m/s current); `identify.py --log` fits linear and quadratic damping, added
mass, centre of buoyancy and of gravity, buoyancy and the current. Writes, in --out-dir: payload_true.json,
payload_start.json, dive.csv, payload_fitted.json/.png/.report.json, and identify_payload.json and
.md (each parameter's true, starting and fitted value, the held-out error, the seconds: compiling apart).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from auvjax import vehicles
from auvjax.files import provenance, results

PAYLOAD_KG, PAYLOAD_AT, FOAM_L = 2.0, np.array([0.10, 0.0, -0.15]), 2.0
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CURRENT = (0.1, -0.05, 0.0)  # the dive's constant current, world ENU [m/s]
GROUPS = ("linear_damping", "quadratic_damping", "added_mass", "center_of_buoyancy", "center_of_gravity", "buoyancy",
          "current")


def center_of_gravity_move(mass: float) -> np.ndarray:
    """The payload's move of the CoG [m, body FLU] on a vehicle of total mass `mass` [kg]."""
    return PAYLOAD_KG * PAYLOAD_AT / mass


def payload_vehicle() -> tuple[dict, dict]:
    """(the true payload vehicle's file, the starting file: the shipped one with the weighed mass)."""
    true = vehicles.load("bluerov2_heavy")
    mass = true["mass"]["value"] + PAYLOAD_KG
    shift = center_of_gravity_move(mass)
    true["mass"]["value"] = mass
    true["volume"]["value"] = true["volume"]["value"] + FOAM_L / 1000.0
    true["center_of_buoyancy"]["value"] = list(np.asarray(true["center_of_buoyancy"]["value"]) - shift)
    for thruster in true["thrusters"]["value"]:
        thruster["position"] = list(np.asarray(thruster["position"]) - shift)
    inertia = np.asarray(true["inertia"]["value"], np.float64)
    arm = PAYLOAD_AT - shift
    inertia += PAYLOAD_KG * (np.dot(arm, arm) * np.eye(3) - np.outer(arm, arm))  # a point mass's, about the new CoG
    true["inertia"]["value"] = np.diag(np.diag(inertia)).tolist()  # the model's inertia is diagonal
    true["quadratic_damping"]["value"] = [v * (1.2 if i < 3 else 1.0) for i, v in
                                          enumerate(true["quadratic_damping"]["value"])]
    added = np.asarray(true["added_mass"]["value"], np.float64)
    true["added_mass"]["value"] = (added * 1.1).tolist()
    true["_about"] = "The BlueROV2 Heavy with a 2 kg payload (benchmarks/identify_payload.py)."
    start = vehicles.load("bluerov2_heavy")
    start["mass"]["value"] = mass
    start["mass"]["source"] = "weighed (benchmarks/identify_payload.py: the shipped 13.5 kg and a 2 kg payload)"
    return true, start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out-dir", default="benchmarks/results/identify_payload")
    parser.add_argument("--seconds", type=float, default=600.0, help="the dive's length [s]")
    args = parser.parse_args()
    os.makedirs(args.out_dir, exist_ok=True)
    path = lambda name: os.path.join(args.out_dir, name)
    true, start = payload_vehicle()
    for name, data in (("payload_true.json", true), ("payload_start.json", start)):
        results.write_json_atomic(path(name), data)
    identify = [sys.executable, os.path.join(REPO, "identify.py")]
    subprocess.run(identify + ["--make-log", path("dive.csv"), "--vehicle", path("payload_true.json"),
                               "--seconds", str(args.seconds), "--current", *map(str, CURRENT)], check=True)
    began = time.perf_counter()
    subprocess.run(identify + ["--log", path("dive.csv"), "--vehicle", path("payload_start.json"), "--fit", *GROUPS,
                               "--out", path("payload_fitted.json")], check=True)
    wall = time.perf_counter() - began
    with open(path("payload_fitted.report.json"), encoding="utf-8") as handle:
        report = json.load(handle)
    from auvjax.identification.parameters import Parametrisation

    truth = Parametrisation(true, tuple(g for g in GROUPS if g not in ("center_of_gravity", "current")))
    true_by_label = {q.label: q.file_value for q in truth.parameters}
    move = center_of_gravity_move(true["mass"]["value"])  # the fit's centre of buoyancy is in the starting file's frame
    for axis, value, moved in zip("xyz", true["center_of_buoyancy"]["value"], move, strict=True):
        true_by_label[f"center_of_buoyancy[{axis}]"] = value + moved
        true_by_label[f"center_of_gravity[{axis}]"] = moved
    true_by_label.update({f"current[{axis}]": value for axis, value in zip("xyz", CURRENT, strict=True)})
    rows = ["| parameter | true | start (file) | fitted | std | excited |", "|---|---:|---:|---:|---:|---|"]
    for entry in report["parameters"]:
        rows.append(f"| {entry['name']} | {true_by_label[entry['name']]:.4g} | {entry['file']:.4g} | "
                    f"{entry['fitted']:.4g} | {entry['std']:.2g} | {'yes' if entry['excited'] else 'no'} |")
    before, after = report["held_out_rms"]["before"], report["held_out_rms"]["after"]
    commit = provenance.git_commit(REPO)
    solve_seconds = report["seconds"] - report["compile_seconds"]
    summary = {"command": f"python benchmarks/identify_payload.py --seconds {args.seconds:g}", "commit": commit,
               "machine": f"{provenance.cpu_info().get('model') or 'unknown CPU'}, {os.cpu_count()} cores",
               "identify_wall_s": wall, "fit_seconds_with_compile": report["seconds"],
               "compile_seconds": report["compile_seconds"], "solve_seconds": solve_seconds,
               "solver_steps": report["solver_steps"], "residuals": report["residuals"],
               "held_out_rms": {"before": before, "after": after}, "parameters": report["parameters"],
               "true": true_by_label}
    results.write_json_atomic(path("identify_payload.json"), summary)
    channels = ("u", "v", "w", "p", "q", "r")
    lines = [f"# The payload BlueROV2 Heavy fitted from a {args.seconds:g} s dive", "",
             f"`{summary['command']}` at `{commit}`; {summary['machine']}; identify.py {wall:.0f} s "
             f"({report['seconds']:.0f} s in the fit: {report['compile_seconds']:.0f} s compiling, "
             f"{solve_seconds:.0f} s solving), {report['solver_steps']} solver steps.", "",
             *rows, "", "| held-out RMS | " + " | ".join(channels) + " |", "|---|" + "---:|" * 6,
             "| vehicle file | " + " | ".join(f"{v:.4f}" for v in before[:6]) + " |",
             "| fitted | " + " | ".join(f"{v:.4f}" for v in after[:6]) + " |", ""]
    results.write_text_atomic(path("identify_payload.md"), "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
