# Study §6.3.2: which observations does the SAC need? The simpler task with the 'no_euler' observation (docs/task.md §4).
# Over train.py's defaults; python train.py --config configs/study/obs_no_euler.yaml --seeds 4
env:
  observation: no_euler
out_dir: runs/study/obs_no_euler
