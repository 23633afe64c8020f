# Lever: fewer, larger updates: one update per vector step (one per 128 env steps) on twice
# the batch, learning rate doubled; everything else train.py's default.
# benchmarks/time_to_parity.py --configs <this> --seeds 4.
updates_per_iteration: 1
sac:
  batch_size: 1024
  learning_rate: 0.0006
