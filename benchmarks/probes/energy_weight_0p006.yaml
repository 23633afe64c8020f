# Lever: the potential reward's energy weight doubled (w = 0.006; train.py's default 0.003),
# against the study's PID; everything else train.py's default. benchmarks/time_to_parity.py --configs <this> --seeds 4.
env:
  energy_weight: 0.006
