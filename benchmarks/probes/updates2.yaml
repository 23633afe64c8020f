# Lever: half the gradient updates per vector step (2 instead of 4: one update per 64 env
# steps), everything else train.py's default. benchmarks/time_to_parity.py --configs <this> --seeds 4.
updates_per_iteration: 2
