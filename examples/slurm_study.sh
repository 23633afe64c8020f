#!/bin/bash
# The study as a SLURM job array: every task runs the same study.py command, against one PostgreSQL
# database and one run folder on the shared file system; the tasks share the experiments between
# them (docs/sweeps.md, "The study across machines"). Submit with `sbatch examples/slurm_study.sh`.
# A killed or preempted task's experiment is taken over by another after about 90 s and resumed
# from its last checkpoint; the last task to finish writes $OUT/report.md. Resubmitting the same
# script (e.g. after the time limit) continues the study; `study.py ... --report-only` writes the
# report from a login node once every experiment is done.
#SBATCH --job-name=auvjax-study
#SBATCH --array=0-7
#SBATCH --cpus-per-task=8
#SBATCH --mem=32G
#SBATCH --time=24:00:00
#SBATCH --output=study_%A_%a.out
#SBATCH --signal=B:INT@300        # Ctrl-C 5 min before the time limit: the training stops at a checkpoint and
                                  # its experiment is released at once (else taken over after the grace period)

set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"                                # the repository, with its .venv

OUT=/shared/auvjax/thesis                                  # the same path on every node
STORAGE="postgresql://auvjax@dbhost/auvjax"                # its password from ~/.pgpass or PGPASSWORD (libpq)

exec .venv/bin/python study.py --presets-dir configs/thesis --all --seeds 4 \
    --out-dir "$OUT" --storage "$STORAGE" --study-name thesis
