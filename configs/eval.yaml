# evaluate.py defaults written out (auvjax.config.EvalConfig, field for field; unknown keys are an error).
# Use: python evaluate.py --config configs/eval.yaml [flags override any value]
policy: pid            # controller to evaluate
episodes: 500          # paired test episodes (docs/task.md §6)
seed: 0                # seed of the episodes: waypoints, start yaws, currents, noise
out_dir: runs/eval     # run folder for the table and figures
chunk: 100             # episodes per jitted call
example_episode: 0     # episode drawn in the figures
animate: 0             # episode_N.gif for this many episodes from example_episode on (0: none)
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
  substeps: 1                   # integrator substeps per control step
  integrator: rk4               # euler | rk2 | rk4
  max_steps: 1000               # timeout [steps]
  success_radius: 3.0           # [m]
  sensor_noise_low: 0.05        # sensor noise scale range [channel unit]
  sensor_noise_high: 0.1
  action_noise_low: 0.01        # action noise scale range [fraction of max_command_rad_s]
  action_noise_high: 0.05
  noise_distribution: gaussian  # gaussian (the study's code) | uniform
  noise_period: 1               # noise scales redrawn every this many steps (1: every sample, the study's code)
  controller_sensors: odometry  # what the PID reads: odometry (the study's PID odometry) | channels (the observation's sensors)
  current_model: piecewise      # piecewise | gauss_markov | none
  current_period: 100           # piecewise current redrawn every this many steps
  current_speed_max: 1.0        # [m/s]
  current_angle_max: 0.5        # [rad]
  gm_speed_mu: 0.0              # Gauss-Markov speed decay [1/s]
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
pid:
  max_thrust: 1540.0            # thruster-manager clip [N]; the softer PID uses 1000
  wrench_saturation: 5000.0     # [N, N m]
  pitch_error: faithful         # faithful (UUV Simulator quirk) | corrected
  point_pitch: false            # pitch reference points at the waypoint (trajectory: along the line)
  guidance: trajectory          # trajectory (the study's go_to line at max_forward_speed) | setpoint (the waypoint itself)
  max_forward_speed: 1.0        # trajectory: speed of the reference point [m/s]
  ticks_per_step: 1             # controller ticks per 0.1 s step: 1 = 10 Hz; 2 = the study's 20 Hz
