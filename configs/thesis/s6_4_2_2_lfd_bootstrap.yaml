# Thesis §6.4.2.2, no table: the harder task, 600 default-PID episodes, then the buffer emptied and 2600 SAC episodes; did not converge, no model tested.
# The thesis's nets and hyperparameters (§6.1.3.2) and checkpoints (chapter 6: every 100 episodes to 1500, then
# every 250, to the run length). The departure: auvjax's batched collection (128 envs x 4 updates per vector step,
# 5000 random warm-up transitions), not one episode at a time with one update per env step; the whole run length
# (no stop when done).
# The buffer holds the whole run (2,000,000 transitions), as the thesis's 5e6 did.
# Only the differences from train.py's defaults; study.py reads test_models.
# Models count every episode, the 600 PID ones included: the thesis counts SAC episodes after
# them (its curve; its code restarts at the switch), so its model N is our model N + 600 (thesis.model_offset).
# The buffer is emptied at the switch, as the thesis's; training runs to 2100.
demonstrations: bootstrap
demonstration_episodes: 600
total_episodes: 2100
checkpoint_episodes: [700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700, 1800, 1900, 2000, 2100, 2350, 2600, 2850, 3100]
test_models: []
out_dir: runs/thesis/s6_4_2_2_lfd_bootstrap
num_envs: 128
stop_energy_ratio: null
validation_episodes: 200
env: {task: hard, reward: v2, observation: full}
sac: {hidden_sizes: [256, 256], leaky_relu_slope: 0.01, init_scale: 3.0e-3, learning_rate: 3.0e-4,
      gamma: 0.99, tau: 0.005, alpha: 0.025, batch_size: 256, input_length_scale: 1.0,
      critic_layer_norm: false,
      buffer_size: 2000000}
thesis: {section: "6.4.2.2", tables: {}, run_length: 2600, curve: "6.4.2.2", model_offset: 600}
