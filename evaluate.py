"""Evaluate controllers on paired test episodes of the RexROV 2 waypoint task (task-spec §6).

Runs the PID (the SAC from a checkpoint will join as a second column) on `--episodes` episodes
sharing waypoints, start yaws, currents and noise, prints the study's metric table and writes
config.json, versions.json, metrics.json, metrics.csv, episodes.csv and the example episode's
figures into `--out-dir`. Defaults come from `--config PRESET.yaml` when given; flags override it.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from auvjax.cli import fail, parse_config
from auvjax.config import ConfigError, EvalConfig


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the command line, run the evaluation, print the table; returns the exit code."""
    config = parse_config(EvalConfig, argv, prog="evaluate.py", description=__doc__)
    from auvjax.evaluation import run_evaluation  # after parsing, so --help does not wait for JAX

    try:
        result = run_evaluation(config)
    except ConfigError as error:
        fail(str(error))
    print(result["table"])
    timing = ", ".join(f"{label} {seconds:.1f} s" for label, seconds in result["seconds"].items())
    print(f"\n{config.episodes} paired episodes ({timing}); wrote {len(result['files'])} files to {config.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
