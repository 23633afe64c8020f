"""The `train.py` loop and what it drives: `loop` (`run_training(config)`), `chunk_log` (rows, logs and the
progress bar after each chunk), `failures` (a full disk, a diverged chunk), `run_state` (a run between
chunks: start, resume, validate, save), `run_files` (metric CSVs, the run lock, Ctrl-C),
`compile_cache` (ahead-of-time programs), `resources` (memory estimates), `validation` (held-out
episodes, the member-vmapped validator), `report` (figures, summary.json), `tensorboard`."""
