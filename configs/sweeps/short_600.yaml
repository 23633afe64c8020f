# A sweep's base config: train.py's defaults cut to 600 episodes per seed, validated every 100
# (the objective then ranks how fast a setting learns, the quantity time to parity measures).
total_episodes: 600
checkpoint_episodes: [100, 200, 300, 400, 500, 600]
