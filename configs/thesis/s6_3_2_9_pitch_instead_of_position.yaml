# Thesis §6.3.2.9, no table: the simpler task with the pitch error instead of the position error (8 values, eq. 6.21); did not converge, no model tested.
# The thesis's nets and hyperparameters (§6.1.3.2) and checkpoints (chapter 6: every 100 episodes to 1500, then
# every 250, to the run length). The departure: auvjax's batched collection (128 envs x 4 updates per vector step,
# 5000 random warm-up transitions), not one episode at a time with one update per env step; the whole run length
# (no stop when done).
# The buffer holds the whole run (1,000,000 transitions), as the thesis's 5e6 did.
# Only the differences from train.py's defaults; study.py reads test_models.
total_episodes: 800
checkpoint_episodes: [100, 200, 300, 400, 500, 600, 700, 800]
test_models: []
out_dir: runs/thesis/s6_3_2_9_pitch_instead_of_position
num_envs: 128
stop_energy_ratio: null
validation_episodes: 200
env: {task: simple, reward: v2, observation: pitch_instead_of_position}
sac: {hidden_sizes: [256, 256], leaky_relu_slope: 0.01, init_scale: 3.0e-3, learning_rate: 3.0e-4,
      gamma: 0.99, tau: 0.005, alpha: 0.025, batch_size: 256, input_length_scale: 1.0,
      critic_layer_norm: false,
      buffer_size: 1000000}
thesis: {section: "6.3.2.9", tables: {}, run_length: 800, curve: "6.3.2.9"}
