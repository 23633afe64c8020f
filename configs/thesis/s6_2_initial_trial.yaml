# Thesis §6.2, Table 6.1: the initial trial: the harder task, reward v1 (eq. 6.10), the full 23-value observation; model 1200 tested.
# The thesis's nets and hyperparameters (§6.1.3.2) and checkpoints (chapter 6: every 100 episodes to 1500, then
# every 250, to the run length). The departure: auvjax's batched collection (128 envs x 4 updates per vector step,
# 5000 random warm-up transitions), not one episode at a time with one update per env step; the whole run length
# (no stop when done).
# The buffer holds the whole run (2,000,000 transitions), as the thesis's 5e6 did.
# Only the differences from train.py's defaults; study.py reads test_models.
# Run length and training curve not printed (the text: 91 % success in the first 100 episodes); the thesis ran it 4x faster than real time, which changes nothing here.
total_episodes: 1200
checkpoint_episodes: [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 1100, 1200]
test_models: [1200]
out_dir: runs/thesis/s6_2_initial_trial
num_envs: 128
stop_energy_ratio: null
validation_episodes: 200
env: {task: hard, reward: v1, observation: full}
sac: {hidden_sizes: [256, 256], leaky_relu_slope: 0.01, init_scale: 3.0e-3, learning_rate: 3.0e-4,
      gamma: 0.99, tau: 0.005, alpha: 0.025, batch_size: 256, input_length_scale: 1.0,
      critic_layer_norm: false,
      buffer_size: 2000000}
thesis: {section: "6.2", tables: {1200: "6.1"}, run_length: null, curve: null}
