# A train.py preset small enough for a test: 2 envs, 10-step episodes, 12 episodes, 3 validated checkpoints.
num_envs: 2
updates_per_iteration: 1
learning_starts: 32
random_steps: 32
total_episodes: 12
iterations_per_chunk: 10
checkpoint_episodes: [4, 8, 12]
validation_episodes: 4
stop_energy_ratio: null  # every episode (the stop when done has its own tests)
sac: {hidden_sizes: [16, 16], batch_size: 32, buffer_size: 512}
