# §6.3.2.1 ablation: the published code's options 2-6 together (alpha 1, the likelihood-ratio gradient, the bootstrapped second-arrival success, the observed distance, sampled test actions) at the batched rate.
# configs/thesis/s6_3_2_1_full.yaml to model 1300 (Tables 6.2, 6.3) at its batched rate (128 envs x 4 updates per
# vector step, 5000 random warm-up transitions), with all of alpha_1, likelihood_ratio, second_arrival, observed_distance and sampled_test.
total_episodes: 1300
checkpoint_episodes: [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300]
test_models: [600, 1300]
num_envs: 128
stop_energy_ratio: null
validation_episodes: 200
thesis: {section: "6.3.2.1", tables: {600: "6.2", 1300: "6.3"}, run_length: 2700, curve: "6.3.2.1"}
out_dir: runs/thesis_ablation/code_batched
env: {task: simple, reward: v2, observation: full, success_end: second_arrival, reward_distance: observed}
sac: {hidden_sizes: [256, 256], leaky_relu_slope: 0.01, init_scale: 3.0e-3, learning_rate: 3.0e-4,
      gamma: 0.99, tau: 0.005, batch_size: 256, input_length_scale: 1.0, critic_layer_norm: false,
      buffer_size: 1000000,
      alpha: 1.0,
      policy_gradient: likelihood_ratio, policy_mean_penalty: 1.0e-3, policy_log_std_penalty: 1.0e-3}
evaluate: {stochastic: true}
