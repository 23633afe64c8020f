# Study §6.3.2: which observations does the SAC need? The simpler task with the 'no_angular_speed' observation (docs/task.md §4).
# Over train.py's defaults; python train.py --config configs/study/obs_no_angular_speed.yaml --seeds 4
env:
  observation: no_angular_speed
out_dir: runs/study/obs_no_angular_speed
