# Thesis §6.3.2.3, Tables 6.8-6.10: the simpler task without the Euler angles and the pitch error (16 values, eq. 6.15); models 600, 1300, 2500 tested. The published code's SAC.
# The published code's SAC (YoannSOLA/Soft-Actor-Critic_for_RexROV2, rl_control_uuv/scripts/, docs/task.md §5): this
# preset is configs/thesis/s6_3_2_3_no_euler.yaml with only these changes, each a line of that code:
# - one env, one update per env step from 2,000 transitions (mainRexRov.py: soft_q_update once per step once
#   len(replay_buffer) >= 2 * MAX_STEPS), the policy acting from the first step (no random phase);
# - no temperature (alpha 1 on the x40 reward: next_value = expected_new_q_value - log_prob);
# - the likelihood-ratio policy gradient with its 1e-3 penalties on the mean and log std (models.py normal.sample(),
#   policy_loss = mean(log_prob (log_prob - (Q - V)).detach()) + mean_lambda ... + std_lambda ...);
# - a success that bootstraps and ends the episode on its second step inside the sphere (envRexRov.py: reached never
#   sets done; mainRexRov.py: target_number > nb_target);
# - the reward on the observed distance (envRexRov.py setReward: state[-3:]);
# - no x/y collisions (envRexRov.py getState: the x/y test commented out);
# - the buffer stores the action after the actuator noise (replay_buffer.push after action[i] += noise), and the
#   state's previous action is (a + 1) / 2 of that noisy action one step late, a(t-1) (getState, past_action);
# - test actions sampled, as in training (is_training False runs the same loop).
# Not modelled: batch norm's all-training-mode updates with momentum 0.1 (docs/task.md §5). Training is bound by its
# updates: one per env step, hours per experiment on 2 cores (docs/results/study-reproduced.md).
total_episodes: 2500
checkpoint_episodes: [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500, 1750, 2000, 2250, 2500, 2750, 3000, 3250]
test_models: [600, 1300, 2500]
out_dir: runs/thesis_code/s6_3_2_3_no_euler
num_envs: 1
updates_per_iteration: 1
learning_starts: 2000
random_steps: 0
iterations_per_chunk: 1000
stored_action: applied
stop_energy_ratio: null
validation_episodes: 200
env: {task: simple, reward: v2, observation: no_euler, success_end: second_arrival, reward_distance: observed,
      xy_collisions: false, prev_action: delayed_applied}
sac: {hidden_sizes: [256, 256], leaky_relu_slope: 0.01, init_scale: 3.0e-3, learning_rate: 3.0e-4,
      gamma: 0.99, tau: 0.005, alpha: 1.0, policy_gradient: likelihood_ratio,
      policy_mean_penalty: 1.0e-3, policy_log_std_penalty: 1.0e-3, batch_size: 256, input_length_scale: 1.0,
      critic_layer_norm: false,
      buffer_size: 1000000}
thesis: {section: "6.3.2.3", tables: {600: "6.8", 1300: "6.9", 2500: "6.10"}, run_length: 3400, curve: "6.3.2.3"}
evaluate: {stochastic: true}
