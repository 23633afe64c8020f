"""Time to PID parity: wall clock from the command to the first validated model that matches the PID.

    .venv/bin/python benchmarks/time_to_parity.py --configs default previous study --seeds 4 --max-minutes 6

For each configuration (a name below or a YAML preset of train.py) this trains K seeds in one
program with `auvjax.training.loop.run_training`, validating every `--every` episodes, and reads the run
folder back. A seed reaches parity at the first model whose validation success is at least the
PID's and whose mean sum ||u|| is lower than the PID's on the same validation episodes; "-25 %" is
the stronger condition asked of the default (sum ||u|| at most 0.75 x the PID's); "bar" is train.py's
stop rule on one validation (no more failed episodes than the PID's on the same episodes, of any kind,
and sum ||u|| at most 0.75 x its), "done" the model where the bar has held train.py's stop_patience
validations in a row: where train.py's default stop ends a seed. For each
seed it reports the wall clock of that model since the command started (compile included) and
without the compile, and the env steps and gradient updates spent; for each configuration the
machine's steady-state updates/s (all members' updates over the wall clock without compile and
validation) and its CPU, so that figures from different machines compare. The configurations run one
after another in this process, so their figures are comparable. Writes
`benchmarks/results/time_to_parity.json` and `.png` (validation success against wall clock).

Configurations: `default` = train.py's defaults; `before` = the defaults before 256 envs, learning
rate 1e-3, tau 0.02 and layer-normalised critics (128 envs, 3e-4, 0.005, plain critics), the baseline
of the levers that follow, each `before` with one change: `unscaled` = the nets' input unscaled
(observation `full`, the study's, in raw metres: sac.input_length_scale 1); `narrow` = 128 x 128
networks (about a quarter of the hidden-layer FLOPs); `layer_norm` = layer-normalised Q and V nets
(`sac.critic_layer_norm`); `actor_average` = validating (and saving) a Polyak average of the actor's
weights at rate 0.001 per update, a time constant of 1000 updates (`sac.actor_average`);
`layer_norm_average` = both; `previous` = reward v2, 16 envs, batch 256, `full` in raw metres (the
defaults of an early version); `study` = configs/thesis_protocol.yaml (the study's protocol). Every
configuration trains without train.py's stop when done (`--stop-at` ends it), with the same
validation schedule (`--every`) and time limit (`--max-minutes`), so a configuration that never
gets there in the time given says "not reached".
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil

from auvjax.config import TrainConfig, load_yaml
from auvjax.evaluation import selection
from auvjax.evaluation.parity import BAR_RATIO, STOP_RATIOS, first_row, reached, stop_when_all_reach
from auvjax.experiments.named_configs import NAMED, named_config
from auvjax.files import provenance, results
from auvjax.page_tables import cost_table
from auvjax.training.loop import run_training

REPO = os.path.join(os.path.dirname(__file__), "..")
RESULTS = os.path.join(os.path.dirname(__file__), "results")


STUDY_PRESET = os.path.join(REPO, "configs", "thesis_protocol.yaml")  # the configuration named `study`


def config_named(name: str, base: str) -> TrainConfig:
    """`study` (configs/thesis_protocol.yaml), else a named configuration or a preset over `base` (named_configs)."""
    return load_yaml(TrainConfig, STUDY_PRESET) if name == "study" else named_config(name, base)


MILESTONE_KEYS = ("parity", "minus_25", "bar", "done")
STOPS = ("never", *STOP_RATIOS, "bar", "done")


def on_validation_stop(stop_at: str, out_dir: str):
    """The on_validation callback of `--stop-at` ("done" is train.py's own stop rule, set on the config)."""
    if stop_at == "bar":
        return stop_when_all_reach(BAR_RATIO, out_dir, failure_bar=True)
    return stop_when_all_reach(STOP_RATIOS.get(stop_at), out_dir)


def milestones(rows: list[dict], pid: dict, compile_s: float, patience: int) -> dict:
    """Each milestone's first model (`reached`, None if never) of one member's validation rows."""
    found = {"parity": reached(first_row(rows, pid, 1.0), compile_s),
             "minus_25": reached(first_row(rows, pid, 0.75), compile_s)}
    if "failures" in pid:  # runs validated with failure counts
        found["bar"] = reached(first_row(rows, pid, BAR_RATIO, failure_bar=True), compile_s)
        found["done"] = reached(first_row(rows, pid, BAR_RATIO, failure_bar=True, patience=patience), compile_s)
    return found


def measure(name: str, config: TrainConfig, out_dir: str, stop_at: str = "never") -> dict:
    """Train `config` in `out_dir` (replaced) and read its time to parity per seed.

    stop_at: "parity", "minus_25" or "bar" ends the training at the first validation by which every seed has
    been there once (the rows after it would not change this benchmark's figures); "done": train.py's stop
    rule (config.stop_energy_ratio); "never": at the limits.
    """
    shutil.rmtree(out_dir, ignore_errors=True)
    summary = run_training(config, progress=False, log=lambda line: print(f"  [{name}] {line}", flush=True),
                           on_validation=on_validation_stop(stop_at, out_dir))
    rows = selection.read_rows(os.path.join(out_dir, selection.VALIDATION_FILE))
    pid = summary["validation"]["pid"]
    compile_s = summary["compile_s"] + summary["validation_compile_s"]
    per_seed = []
    for member, seed in enumerate(summary["seeds"]):
        mine = [row for row in rows if row["member"] == member]
        curve_keys = ("model", "wall_time_s", "success", "mean_sum_u", "env_steps", "grad_steps",
                      *(("failures",) if "failures" in pid else ()))
        per_seed.append({"seed": seed, **milestones(mine, pid, compile_s, config.stop_patience),
                         "curve": [{k: row[k] for k in curve_keys} for row in sorted(mine, key=lambda r: r["model"])]})
    steady_s = summary["wall_time_s"] - compile_s - summary["validation_s"]
    return {"name": name, "config": dataclasses.asdict(config), "compile_s": compile_s,
            "updates_per_s": sum(summary["grad_steps"]) / steady_s,
            "env_steps_per_s": sum(summary["env_steps"]) / steady_s,
            "wall_time_s": summary["wall_time_s"], "validation_share": summary["validation_share"],
            "env_steps": summary["env_steps"], "grad_steps": summary["grad_steps"], "pid": pid, "seeds": per_seed}


def plot(measurements: list[dict], path: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 5))
    for i, m in enumerate(measurements):
        for j, seed in enumerate(m["seeds"]):
            curve = seed["curve"]
            ax.plot([c["wall_time_s"] / 60 for c in curve], [c["success"] for c in curve], color=f"C{i}",
                    alpha=0.85, linewidth=1.2, marker=".", label=m["name"] if j == 0 else None)
    ax.axhline(measurements[0]["pid"]["success"], color="black", linestyle="--", linewidth=1, label="PID")
    ax.set_xlabel("wall clock since the command [min] (compile included)")
    ax.set_ylabel("validation success [%] (mean action)")
    ax.set_title("Validation success against wall clock, one line per seed")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    with results.atomic_write(path, binary=True) as f:
        fig.savefig(f, format="png", dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=["default", "previous", "study"],
                        help=f"names ({', '.join(NAMED)}, study) or train.py YAML presets")
    parser.add_argument("--base", choices=tuple(NAMED), default="default",
                        help="the named configuration a YAML preset's values are laid over (before: the defaults "
                             "the probes in benchmarks/probes/ were written against)")
    parser.add_argument("--seeds", type=int, default=4, help="seeds per configuration, in one program")
    parser.add_argument("--max-minutes", type=float, default=6.0, help="wall-clock limit per configuration")
    parser.add_argument("--every", type=int, default=50, help="validate (checkpoint) every this many episodes")
    parser.add_argument("--max-episodes", type=int, default=5000, help="episodes per seed at most")
    parser.add_argument("--out-dir", default="runs/time_to_parity", help="run folders (replaced)")
    parser.add_argument("--stop-at", choices=STOPS, default="never",
                        help="end a configuration once every seed has reached parity (or -25 %%, or the failure "
                             "bar) once; done: train.py's stop rule; never: train to --max-minutes / --max-episodes")
    parser.add_argument("--json", default=os.path.join(RESULTS, "time_to_parity.json"))
    args = parser.parse_args()
    measurements = []
    cpu = provenance.cpu_info()
    for name in args.configs:
        config = config_named(name, args.base)
        label = os.path.splitext(os.path.basename(name))[0]
        out_dir = os.path.join(args.out_dir, label)
        config = dataclasses.replace(config, num_seeds=args.seeds, out_dir=out_dir, resume=False,
                                     stop_energy_ratio=BAR_RATIO if args.stop_at == "done" else None,
                                     total_episodes=args.max_episodes,
                                     max_minutes=args.max_minutes,
                                     checkpoint_episodes=tuple(range(args.every, args.max_episodes + 1, args.every)))
        print(f"{label}: {args.seeds} seed(s), at most {args.max_minutes} min", flush=True)
        m = measure(label, config, out_dir, args.stop_at)
        measurements.append(m)
        for seed in m["seeds"]:
            show = lambda r: ("not reached" if r is None else
                              f"{r['wall_s'] / 60:.2f} min ({r['wall_s_without_compile'] / 60:.2f} without compile), "
                              f"model {r['model']}, {r['env_steps']} env steps, {r['grad_steps']} updates")
            print(f"  seed {seed['seed']}: " + "; ".join(f"{key} {show(seed[key])}" for key in MILESTONE_KEYS
                                                           if key in seed), flush=True)
        print(f"  machine: {m['updates_per_s']:.0f} updates/s, {m['env_steps_per_s']:.0f} env steps/s (steady state, "
              f"all members), {cpu.get('model') or cpu['processor']}", flush=True)
        results.write_json_atomic(args.json, {"measurements": measurements, "versions": provenance.package_versions(),
                                              "cpu": cpu, "commit": provenance.git_commit(REPO)})
    plot(measurements, os.path.splitext(args.json)[0] + ".png")
    print(cost_table(measurements))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
