# A small fixed training for benchmarks/sweep_throughput.py (trials per hour): 16 envs, 200-step episodes,
# 60 episodes per seed, small networks, two validated checkpoints of 20 episodes each.
num_envs: 16
updates_per_iteration: 2
learning_starts: 512
random_steps: 512
total_episodes: 60
iterations_per_chunk: 50
checkpoint_episodes: [30, 60]
validation_episodes: 20
env: {max_steps: 200}
sac: {hidden_sizes: [64, 64], batch_size: 64, buffer_size: 20000}
