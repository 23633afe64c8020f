# Study §6.3.2: which observations does the SAC need? The simpler task with the 'no_position' observation (docs/task.md §4).
# Over train.py's defaults; python train.py --config configs/study/obs_no_position.yaml --seeds 4
env:
  observation: no_position
out_dir: runs/study/obs_no_position
