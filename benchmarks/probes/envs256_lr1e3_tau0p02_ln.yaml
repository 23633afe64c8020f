# Levers together: 256 envs per seed, Adam learning rate 1e-3, target smoothing tau 0.02 and
# layer-normalised critics; everything else train.py's default.
# benchmarks/time_to_parity.py --configs <this> --seeds 4 --stop-at minus_25.
num_envs: 256
sac:
  learning_rate: 0.001
  tau: 0.02
  critic_layer_norm: true
