# train.py defaults written out (auvjax.config.TrainConfig, field for field; unknown keys are an error).
# Use: python train.py --config configs/train.yaml [flags override any value]
seed: 0                     # seed of the first run; run i of num_seeds uses seed + i
num_seeds: 1                # seeds trained at once in one compiled program (also --seeds)
num_envs: 256               # environments stepped in parallel per seed
updates_per_iteration: 4    # gradient updates after each vector step
learning_starts: 5000       # transitions before the first update
random_steps: 5000          # transitions with uniform random actions first
total_episodes: 5000        # completed episodes per seed at most (as the study's 5000, configs/thesis_protocol.yaml)
iterations_per_chunk: 250   # iterations per jitted chunk (logging/checkpoint granularity)
demonstrations: none        # learning from the PID: none | pid_only | bootstrap (thesis §6.4.2, §6.4.4, docs/task.md §5)
demonstration_episodes: 600 # bootstrap: PID episodes before the buffer is emptied and the SAC drives
demonstration_max_thrust: 1540.0  # the demonstrating PID's thrust clip [N] (the study's softer PID: 1000)
grid: []                    # per-member values in one program, e.g. ["sac.alpha=0.01,0.1", "env.energy_weight=0.001,0.003"]:
                            # every combination, each with all num_seeds seeds (auvjax.config.GRID_FIELDS)
# A validated model every 100 episodes (the study's schedule is in configs/thesis_protocol.yaml).
checkpoint_episodes: [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500,
                      1600, 1700, 1800, 1900, 2000, 2100, 2200, 2300, 2400, 2500, 2600, 2700, 2800,
                      2900, 3000, 3100, 3200, 3300, 3400, 3500, 3600, 3700, 3800, 3900, 4000, 4100,
                      4200, 4300, 4400, 4500, 4600, 4700, 4800, 4900, 5000]
validation_episodes: 2000   # held-out episodes each checkpoint is validated on (model selection, the stop when done)
validation_seed: 0          # seed of the validation episodes (disjoint from the test episodes)
max_minutes: null           # stop (checkpoint, validate, summary) after this many minutes (null: no limit)
stop_energy_ratio: 0.75     # stop when done: every seed stop_patience validations in a row with no more failures
                            # than the PID's and at most 0.75 x its mean sum ||u|| (null: train all total_episodes)
stop_patience: 2            # stop when done: validations in a row
out_dir: runs/train         # run folder
resume: false               # continue out_dir from its latest checkpoint
tensorboard: false          # also write TensorBoard event files to out_dir/tensorboard (extra [tensorboard])
env:
  task: simple                  # simple: x,y within 20 m, |x|,|y| > 30 m is a collision; hard: within 50 m
  waypoint_box: code            # code: the published code's integer waypoints (the thesis tables' box); text: the thesis text's uniform box, z in [-60, -1] m
  observation: full_sin_cos     # observation variant (docs/task.md §4; full_sin_cos: full with each angle as sin, cos)
  reward: potential             # potential (+500 arrival, -550 failure, shaping by Phi = -c d; arrives) | v1 | v2 (docs/task.md §3; v2 pays loitering, docs/rewards.md)
  potential_scale: 50.0         # potential reward: c of Phi = -c d [reward per m] (c x success_radius < 500)
  shaping_gamma: 1.0            # potential reward: g of g Phi(s') - Phi(s), in [sac.gamma, 1] (1: plus a distance cost)
  energy_weight: 0.003          # potential reward: cost per rad/s of ||u|| per step (v1, v2: none)
  failure_penalty: 550.0        # potential reward: cost of a collision or divergence (v1, v2: the study's 550)
  boundary_scale: 0.0           # potential reward: k of the depth potential -k max(0, m - h), h = clearance from surface/bottom [reward per m]
  boundary_margin: 5.0          # potential reward: m, the band next to the surface and bottom planes [m]
  control_dt: 0.1               # one control step [s]
  substeps: 1
  integrator: rk4               # euler | rk2 | rk4
  max_steps: 1000               # timeout [steps]
  success_radius: 3.0           # [m]
  sensor_noise_low: 0.05        # [channel unit]
  sensor_noise_high: 0.1
  action_noise_low: 0.01        # [fraction of max_command_rad_s]
  action_noise_high: 0.05
  noise_distribution: gaussian  # gaussian (the study's code) | uniform
  noise_period: 1               # [steps] (1: every sample, the study's code)
  controller_sensors: odometry  # what the PID reads (validation, demonstrations): odometry | channels
  current_model: piecewise      # piecewise | gauss_markov | none
  current_period: 100           # [steps]
  current_speed_max: 1.0        # [m/s]
  current_angle_max: 0.5        # [rad]
  gm_speed_mu: 0.0              # [1/s]
  gm_speed_noise: 0.1           # [m/s per step]
  gm_angle_mu: 0.0              # [1/s]
  gm_angle_noise: 0.02          # [rad per step]
  max_command_rad_s: 240.0      # action scale [rad/s]
  max_speed: 20.0               # divergence guard [m/s]
  randomize_mass: 0.0           # domain randomisation: mass and inertia x U[1-r, 1+r] per episode (weight nominal) [-]
  randomize_added_mass: 0.0     # domain randomisation: added mass [-]
  randomize_damping: 0.0        # domain randomisation: linear and quadratic damping [-]
  randomize_buoyancy: 0.0       # domain randomisation: buoyancy (0.01 of B is about 180 N) [-]
  randomize_center_of_buoyancy: 0.0  # domain randomisation: centre of buoyancy vector [-]
  randomize_thruster_gain: 0.0  # domain randomisation: rotor constant k_r [-]
  randomize_thruster_lag: 0.0   # domain randomisation: propeller time constant [-]
sac:
  algorithm: v1                 # v1: Q, V, target V (the study's) | v2: twin Q, no V | v3: v2 + learned temperature
  target_entropy: -6.0          # v3: the entropy the temperature steers to [nats]
  hidden_sizes: [256, 256]      # two hidden layers of 256 (docs/task.md §5)
  leaky_relu_slope: 0.01
  init_scale: 0.003             # weights and biases uniform in [-3e-3, 3e-3]
  learning_rate: 0.001          # Adam, all three nets (the study: 3e-4)
  gamma: 0.99
  tau: 0.02                     # Polyak rate of the target V (the study: 0.005)
  alpha: 0.025                  # 1 / reward range
  batch_size: 512               # the study: 256
  buffer_size: 500000           # [transitions] (the study: up to 5e6)
  log_std_min: -20.0
  log_std_max: 2.0
  batch_norm: false             # thesis §6.4.3 variant, docs/task.md §5
  critic_layer_norm: false      # layer norm of the Q and V nets' hidden pre-activations (the study: none; on: 5-10x the failures out of sample)
  actor_average: 0.0            # Polyak rate of an averaged actor that validation and the models use (0: none)
  input_length_scale: 10.0      # every net divides the observation's positions, position errors, distance by this [m] (1: raw)
