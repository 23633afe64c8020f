# Levers together: 256 envs per seed (one update per 64 env steps), Adam learning rate 1e-3
# and target smoothing tau 0.02; everything else train.py's default.
# benchmarks/time_to_parity.py --configs default <this> --seeds 4 --stop-at parity.
num_envs: 256
sac:
  learning_rate: 0.001
  tau: 0.02
