# Lever: a larger step on every net and a faster target: Adam learning rate 1e-3 (train.py's
# default 3e-4) and target smoothing tau 0.02 (0.005); everything else train.py's default. Measured
# over 4 seeds in one grid program first (benchmarks/results/lr_tau_grid).
# benchmarks/time_to_parity.py --configs <this> --seeds 4.
sac:
  learning_rate: 0.001
  tau: 0.02
