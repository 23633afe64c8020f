"""Many trainings as one experiment: `study` (`study.py`: presets, their tests and the report),
`presets` (a preset's study keys), `jobs` (`study.py --storage`: experiments that workers share)
and `workers` (a worker's loop over them), `sweep` (`sweep.py`: Optuna trials) and `storage` (the
Optuna storage both use: heartbeat, retries)."""
