"""Train SAC v1 on the waypoint task (the RexROV 2 by default, `--vehicle` for another) on CPU (docs/task.md §5-§6).

Defaults: the simple task, the full observation, the potential reward (docs/rewards.md), 256
envs x 4 updates per vector step, plain critics, Adam 1e-3, at most 5000 episodes.
Every 100 episodes the number of successes in that block (per seed) is printed; a progress bar
shows episodes, the success rate of the last 100, env-steps/s, updates/s and elapsed time.
`--seeds N` trains N seeds in one compiled program. The run folder (`--out-dir`) gets config.json,
versions.json, episodes.csv, losses.csv, figures/*.png, summary.json and checkpoints/model_<N>/
(N = completed episodes) at the first chunk end after every 100th episode (the study's schedule:
configs/thesis_protocol.yaml); every checkpoint is validated on `--validation-episodes` held-out
episodes for all seeds (validation.csv; the PID's row in validation_pid.json), and summary.json
names each seed's best model (`evaluate.py --model RUN_DIR` loads it). `--resume` continues the
run from its latest checkpoint exactly. Stop when done: the training ends once every seed's
validation (2000 episodes) has had no more failed episodes than the PID's on the same episodes with
at most `--stop-energy-ratio` (0.75) times its sum||u||, `--stop-patience` (2) validations in a row
(None: every episode; docs/configuration.md).
Ctrl-C saves a checkpoint after the running chunk and exits. Defaults come from `--config
PRESET.yaml` when given (configs/train.yaml, configs/train_smoke.yaml); flags override it.
"""

from __future__ import annotations

from collections.abc import Sequence

from auvjax.cli import fail, run_script


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the command line and train; exit code 0 at the end or at --max-minutes, 130 when stopped by
    Ctrl-C, 2 on bad input (one line), 1 when training diverged (non-finite losses or parameters, or a critic
    beyond any return the rewards give) or the disk filled (one line each)."""
    from auvjax.cli import parse_train_config
    from auvjax.config import ConfigError
    from auvjax.files.checkpoints import CheckpointError
    from auvjax.training.failures import DiskFullError, TrainingDivergedError
    from auvjax.training.loop import run_training

    try:
        config = parse_train_config(argv, description=__doc__)
        summary = run_training(config)
    except (ConfigError, CheckpointError) as error:
        fail(str(error))
    except (TrainingDivergedError, DiskFullError) as error:
        fail(str(error), code=1)
    print(f"successes per 100 episodes, per seed: {summary['successes_per_100']}")
    print(f"{summary['episodes']} episodes, {summary['env_steps']} env steps, {summary['grad_steps']} gradient "
          f"steps in {summary['wall_time_s']:.1f} s; models {summary['models']} in {config.out_dir}")
    if summary["stopped_when_done"]:
        done_at = summary["stop_rule"]["done_at"] if summary["stop_rule"] else "of an earlier command"
        judged = "the ensemble" if config.stop_on == "ensemble" else "each seed"
        print(f"ended when done (--stop-energy-ratio; {judged} done at model {done_at}): "
              f"python train.py --resume --out-dir {config.out_dir} --stop-energy-ratio None --total-episodes N "
              "trains on to N episodes")
    if not summary["finished"]:
        print(f"stopped early; continue with: python train.py --resume --out-dir {config.out_dir}")
        return 0 if summary["stopped_by_time_limit"] else 130
    return 0


if __name__ == "__main__":
    run_script(main, "stopped (Ctrl-C): the run folder keeps its latest checkpoint, if it has one; the"
                     " same command continues it with --resume (or starts again without one)")
