"""Hyperparameter sweeps on Optuna: `python sweep.py --space SPACE.yaml --trials N [--seeds K]`.

Each trial trains K seeds of the base config (`--config PRESET.yaml`, default train.py's
defaults) with the values Optuna samples from the search space, in one vmapped program, in
OUT_DIR/trials/trial_<number>; its objective is taken from the run's own validation (success,
then sum ||u||; auvjax/experiments/sweep.py says exactly how), and every validation is reported so the pruner
(`--pruner median|none`) stops poor trials early. The study lives in OUT_DIR/optuna.db (SQLite)
unless `--storage postgresql://USER@HOST/DB` names a shared one: then run this same command on
as many machines as you like; each pulls the next trial. A rerun continues the study (a trial
interrupted by Ctrl-C or a killed worker is re-run from its run folder). Writes trials.csv,
best.json and figures/ (optimisation history, parameter importances, success against energy).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from auvjax.cli import fail, run_script


def main(argv: Sequence[str] | None = None) -> int:
    """Exit code 0 when the study holds --trials finished trials, 130 on Ctrl-C, 2 on bad input (one line)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1])
    parser.add_argument("--space", required=True, help="search space YAML (examples: configs/sweeps/)")
    parser.add_argument("--trials", type=int, required=True, help="finished trials the study should reach")
    parser.add_argument("--seeds", type=int, default=1, help="seeds per trial, trained in one program")
    parser.add_argument("--config", default=None, help="base train.py preset (YAML); default train.py's defaults")
    parser.add_argument("--out-dir", default="runs/sweep", help="sweep folder (study database, trials, report)")
    parser.add_argument("--storage", default=None, help="Optuna storage URL (default sqlite:///OUT_DIR/optuna.db)")
    parser.add_argument("--study-name", default="auvjax", help="study name inside the storage")
    parser.add_argument("--pruner", default="median", choices=["median", "none"], help="Optuna pruner")
    parser.add_argument("--progress", action="store_true", help="show each trial's training progress bar")
    args = parser.parse_args(argv)

    from auvjax.config import ConfigError
    from auvjax.experiments.sweep import run_sweep
    from auvjax.files.checkpoints import CheckpointError

    try:
        report = run_sweep(args.space, args.trials, args.seeds, args.out_dir, args.storage, args.study_name,
                           args.config, args.pruner, progress=args.progress)
    except (ConfigError, CheckpointError, OSError) as error:
        fail(str(error))
    except KeyboardInterrupt:
        print(f"stopped; the interrupted trial resumes with the same command (study in {args.out_dir})")
        return 130
    print(f"trials: {report['counts']}")
    for row in report["best"]:
        print(f"trial {row['number']}: score {row['value']:.3f} (success {row['success']:.1f} %, sum||u|| "
              f"{row['mean_sum_u'] / row['pid_mean_sum_u']:.3f} x the PID's), params {row['params']}")
    print(f"wrote {args.out_dir}/trials.csv, best.json and figures/")
    return 0


if __name__ == "__main__":
    run_script(main)
