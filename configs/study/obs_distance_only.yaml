# Study §6.3.2: which observations does the SAC need? The simpler task with the 'distance_only' observation (docs/task.md §4).
# Over train.py's defaults; python train.py --config configs/study/obs_distance_only.yaml --seeds 4
env:
  observation: distance_only
out_dir: runs/study/obs_distance_only
