"""The study from configs: `python study.py PRESET [PRESET ...] | --all [--seeds 4]`.

Trains K seeds of each preset of configs/study/ (one vmapped program per preset), tests each
seed's best validated model against the PID on the paired test episodes, and writes
OUT_DIR/report.md (+ .csv, .json, .png): one row per experiment, mean and 95 % bootstrap
interval over seeds of every metric, the PID's value beside it. The run folders are the cache:
a rerun skips finished trainings and evaluations and resumes an interrupted training.
`--list` shows the presets and what each asks; `--dry-run` what a run would do.
`--presets-dir configs/thesis --all` runs the thesis's experiments with its test protocol: a
preset's `test_models` are also tested, model N of every seed in OUT_DIR/<preset>/test_<N>, one
report row each ("<preset> @ N").
`--storage sqlite:///PATH.db | postgresql://USER:PASSWORD@HOST/DB` shares the experiments among
every study.py started with the same presets, flags, --out-dir (a shared folder) and storage, on
one machine or many: each claims the next experiment, a killed worker's is retried by the others,
and the last one done writes the report (`--report-only` writes it later, from any machine).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from auvjax.cli import fail, run_script


def main(argv: Sequence[str] | None = None) -> int:
    """Exit 0 when every preset is trained, tested and reported; 130 on Ctrl-C; 2 on bad input (one line)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1])
    parser.add_argument("presets", nargs="*", help="preset names in --presets-dir (or paths to YAML files)")
    parser.add_argument("--all", action="store_true", help="every preset in --presets-dir")
    parser.add_argument("--presets-dir", default="configs/study", help="folder of the presets")
    parser.add_argument("--seeds", type=int, default=4, help="seeds per preset, trained in one program")
    parser.add_argument("--total-episodes", type=int, default=None,
                        help="training episodes per seed of every preset (default: each preset's own, 5000); "
                             "a rerun with more resumes the finished trainings")
    parser.add_argument("--episodes", type=int, default=500, help="paired test episodes per evaluation")
    parser.add_argument("--seed", type=int, default=0, help="seed of the test episodes")
    parser.add_argument("--out-dir", default="runs/study", help="study folder (run folders and the report)")
    parser.add_argument("--storage", default=None,
                        help="share the experiments with every study.py on this Optuna storage: sqlite:///PATH.db "
                             "(one machine) or postgresql://USER:PASSWORD@HOST/DB (several); default: this process "
                             "runs them all")
    parser.add_argument("--study-name", default="study", help="the study's name inside --storage")
    parser.add_argument("--report-only", action="store_true",
                        help="write the report from the run folders (with --storage: once every experiment is "
                             "done), training and testing nothing")
    parser.add_argument("--list", action="store_true", help="list the presets and what each asks, then exit")
    parser.add_argument("--dry-run", action="store_true", help="print what a run would do, then exit")
    args = parser.parse_args(argv)

    from auvjax.config import ConfigError
    from auvjax.experiments.jobs import ExperimentFailedError
    from auvjax.experiments.study import find_presets, plan, run_study
    from auvjax.experiments.workers import report_only, run_worker
    from auvjax.files.checkpoints import CheckpointError
    from auvjax.training.failures import TrainingDivergedError

    try:
        presets = find_presets(args.presets, args.presets_dir, all_presets=args.all or args.list)
        if args.seeds < 1 or args.episodes < 1:
            raise ConfigError(f"--seeds and --episodes must be >= 1, got {args.seeds} and {args.episodes}")
        if args.total_episodes is not None and args.total_episodes < 1:
            raise ConfigError(f"--total-episodes must be >= 1, got {args.total_episodes}")
        width = max((len(preset.name) for preset in presets), default=0)
        if args.list:
            for preset in presets:
                models = ", ".join(preset.model_label(n) for n in preset.test_models)
                tested = f" [tests models {models}]" if models else ""
                print(f"{preset.name:<{width}}  {preset.question}{tested}")
            return 0
        if args.dry_run:
            rows = plan(presets, args.seeds, args.episodes, args.seed, args.out_dir, args.total_episodes)
            train_width = max((len(row["train"]) for row in rows), default=0)
            for preset, row in zip(presets, rows, strict=True):
                tests = "".join(f", model {preset.model_label(n)} {status}" for n, status in row["tests"].items())
                print(f"{row['preset']:<{width}}  train {row['train']:<{train_width}}  ({row['seeds']} seeds x "
                      f"{row['episodes']} episodes), evaluate {row['evaluate']}{tests}")
            return 0
        if args.report_only:
            report = report_only(presets, args.seeds, args.episodes, args.seed, args.out_dir, args.storage,
                                 args.study_name, args.total_episodes)
        elif args.storage is not None:
            report = run_worker(presets, args.seeds, args.episodes, args.seed, args.out_dir, args.storage,
                                args.study_name, total_episodes=args.total_episodes)
        else:
            report = run_study(presets, args.seeds, args.episodes, args.seed, args.out_dir,
                               total_episodes=args.total_episodes)
    except (ConfigError, CheckpointError) as error:
        fail(str(error))
    except (TrainingDivergedError, ExperimentFailedError) as error:
        fail(str(error), code=1)
    except KeyboardInterrupt:
        released = "; the experiment it ran is queued again for another worker" if args.storage else ""
        print(f"stopped{released}; the same command resumes the study in {args.out_dir}")
        return 130
    print(f"{len(presets)} preset(s), {len(report['rows'])} report row(s); wrote {args.out_dir}/report.md, report.csv, "
          "report.json, report.png")
    return 0


if __name__ == "__main__":
    run_script(main)
