# The PID and the noise as the project had them before the study's trajectory guidance (earlier
# README figures, "measured against the setpoint PID"): the waypoint itself as the PID's reference,
# uniform noise with scales redrawn every 100 steps, and the PID reading the observation's own
# channel sensors. Only the differences from the EvalConfig defaults (configs/eval.yaml) are listed.
# Use: python evaluate.py --config configs/eval_before_trajectory.yaml [--task hard] [--model RUN_DIR]
out_dir: runs/eval_before_trajectory
env:
  noise_distribution: uniform
  noise_period: 100
  controller_sensors: channels
pid:
  guidance: setpoint
