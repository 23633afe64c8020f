# Lever: the number of environments: 256 envs per seed (train.py's default 128) at 4 updates
# per vector step, so one update per 64 env steps; everything else train.py's default.
# benchmarks/time_to_parity.py --configs <this> --seeds 4.
num_envs: 256
