# Thesis §6.4.2.4, Tables 6.21-6.22: the harder task, 400 softer-PID episodes, then the buffer emptied and 3000 SAC episodes; models 1000, 1750 tested.
# The thesis's nets and hyperparameters (§6.1.3.2) and checkpoints (chapter 6: every 100 episodes to 1500, then
# every 250, to the run length). The departure: auvjax's batched collection (128 envs x 4 updates per vector step,
# 5000 random warm-up transitions), not one episode at a time with one update per env step; the whole run length
# (no stop when done).
# The buffer holds the whole run (2,000,000 transitions), as the thesis's 5e6 did.
# Only the differences from train.py's defaults; study.py reads test_models.
# Models count every episode, the 400 PID ones included: the thesis counts SAC episodes after
# them (its curve; its code restarts at the switch), so its model N is our model N + 400 (thesis.model_offset).
# The buffer is emptied at the switch, as the thesis's; training runs to 2150.
demonstrations: bootstrap
demonstration_episodes: 400
demonstration_max_thrust: 1000.0
total_episodes: 2150
checkpoint_episodes: [500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700, 1800, 1900, 2150, 2400, 2650, 2900, 3150, 3400]
test_models: [1400, 2150]
out_dir: runs/thesis/s6_4_2_4_lfd_bootstrap_soft
num_envs: 128
stop_energy_ratio: null
validation_episodes: 200
env: {task: hard, reward: v2, observation: full}
sac: {hidden_sizes: [256, 256], leaky_relu_slope: 0.01, init_scale: 3.0e-3, learning_rate: 3.0e-4,
      gamma: 0.99, tau: 0.005, alpha: 0.025, batch_size: 256, input_length_scale: 1.0,
      critic_layer_norm: false,
      buffer_size: 2000000}
thesis: {section: "6.4.2.4", tables: {1000: "6.21", 1750: "6.22"}, run_length: 3000, curve: "6.4.2.4", model_offset: 400}
