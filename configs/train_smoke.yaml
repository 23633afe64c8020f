# A tiny train.py run for a quick check of the whole pipeline (about a minute on 2 CPU cores).
# Use: python train.py --config configs/train_smoke.yaml [--seeds 2]
num_envs: 4
updates_per_iteration: 1
learning_starts: 128
random_steps: 128
total_episodes: 40
iterations_per_chunk: 20
checkpoint_episodes: [10, 20, 30, 40]
stop_energy_ratio: null     # the whole pipeline to the last checkpoint (the PID succeeds in none of these 20-step episodes)
out_dir: runs/train_smoke
env:
  max_steps: 20
sac:
  hidden_sizes: [16, 16]
  batch_size: 32
  buffer_size: 512
