"""`python -m auvjax.experiments.thesis.summary --study-dir DIR --out FILE`: the numbers of a study the page reads.

A thesis study folder (study.py's layout) holds every episode of every training; the page reads a
few numbers of each. This writes those numbers, one file (`study_files.study_summary`), from which
`python -m auvjax.experiments.thesis --study-dir DIR` builds the same page as from the study folder:
copy it into an empty folder DIR (benchmarks/results/thesis/ holds the thesis study's). Exit 0 when
written; 2, with one line, on a missing or unreadable input.
"""

import argparse
import os
from collections.abc import Sequence

from auvjax.cli import fail, run_script
from auvjax.experiments.thesis.study_files import (
    SUMMARY_FILE,
    THESIS_FILE,
    InputError,
    load_thesis,
    read_presets,
    read_study,
    study_summary,
)
from auvjax.files import results


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m auvjax.experiments.thesis.summary",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--study-dir", required=True, help="the thesis study folder study.py wrote")
    parser.add_argument("--presets-dir", default="configs/thesis", help="the presets with their thesis: blocks")
    parser.add_argument("--out", required=True, help=f"the summary written (the page reads a folder's {SUMMARY_FILE})")
    args = parser.parse_args(argv)
    try:
        if not os.path.isdir(args.study_dir):
            raise InputError(f"study folder {args.study_dir!r} does not exist (study.py writes it)")
        experiments, _ = read_presets(args.presets_dir, load_thesis(THESIS_FILE))
        results.write_json_atomic(args.out, study_summary(args.study_dir, read_study(args.study_dir, experiments)))
    except (InputError, OSError) as error:
        fail(str(error))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    run_script(main)
