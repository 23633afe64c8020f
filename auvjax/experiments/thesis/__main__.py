"""`python -m auvjax.experiments.thesis --study-dir runs/thesis`: the thesis's chapter 6 beside a study (`page`)."""

from auvjax.cli import run_script
from auvjax.experiments.thesis.page import main

if __name__ == "__main__":
    run_script(main)
