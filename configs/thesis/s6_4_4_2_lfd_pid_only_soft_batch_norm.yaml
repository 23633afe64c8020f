# Thesis §6.4.4.2, Tables 6.27-6.28: the harder task, only the softer PID's episodes, with batch normalisation; models 600, 1300 tested.
# The thesis's nets and hyperparameters (§6.1.3.2) and checkpoints (chapter 6: every 100 episodes to 1500, then
# every 250, to the run length). The departure: auvjax's batched collection (128 envs x 4 updates per vector step,
# 5000 random warm-up transitions), not one episode at a time with one update per env step; the whole run length
# (no stop when done).
# The buffer holds the whole run (2,000,000 transitions), as the thesis's 5e6 did.
# Only the differences from train.py's defaults; study.py reads test_models.
# The thesis stopped these tests early (419 and 406 episodes per controller); auvjax tests every model on the same episodes.
demonstrations: pid_only
demonstration_max_thrust: 1000.0
total_episodes: 1300
checkpoint_episodes: [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500, 1750, 2000, 2250, 2500, 2750, 3000, 3250, 3500, 3750, 4000]
test_models: [600, 1300]
out_dir: runs/thesis/s6_4_4_2_lfd_pid_only_soft_batch_norm
num_envs: 128
stop_energy_ratio: null
validation_episodes: 200
env: {task: hard, reward: v2, observation: full}
sac: {hidden_sizes: [256, 256], leaky_relu_slope: 0.01, init_scale: 3.0e-3, learning_rate: 3.0e-4,
      gamma: 0.99, tau: 0.005, alpha: 0.025, batch_size: 256, input_length_scale: 1.0,
      critic_layer_norm: false, batch_norm: true}
thesis: {section: "6.4.4.2", tables: {600: "6.27", 1300: "6.28"}, run_length: 4000, curve: "6.4.4.2"}
