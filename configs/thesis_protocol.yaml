# The thesis protocol: the study's own SAC v1 protocol (docs/task.md §5-§6), for reproduction (was
# configs/study_sac_v1.yaml, a name still read): one vehicle at a time, one gradient update per environment step, reward v2, batch 256, 5000 episodes, models saved every 100
# episodes up to 1500 and every 250 up to 5000. Only the differences from train.py's defaults are listed.
# Use: python train.py --config configs/thesis_protocol.yaml
num_envs: 1                 # the study ran one Gazebo episode at a time
updates_per_iteration: 1    # one SAC update per environment step
total_episodes: 5000
checkpoint_episodes: [100, 200, 300, 400, 500, 600, 700, 800, 900, 1000, 1100, 1200, 1300, 1400, 1500,
                      1750, 2000, 2250, 2500, 2750, 3000, 3250, 3500, 3750, 4000, 4250, 4500, 4750, 5000]
out_dir: runs/thesis_protocol
stop_energy_ratio: null     # the whole run length (no stop when done)
validation_episodes: 200    # the validation of the earlier versions (train.py: 2000)
env:
  reward: v2                # the study's final reward (pays loitering: docs/rewards.md)
  observation: full         # the study's observation (the default is full_sin_cos)
sac:
  batch_size: 256
  learning_rate: 0.0003
  tau: 0.005
  critic_layer_norm: false  # the study's plain MLP critics
  buffer_size: 1000000      # the study allows up to 5e6
  input_length_scale: 1.0   # the study's nets took the observation in raw metres
