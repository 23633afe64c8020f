# Study §6.3.2: which observations does the SAC need? The simpler task with the 'full' observation (docs/task.md §4).
# Over train.py's defaults; python train.py --config configs/study/obs_full.yaml --seeds 4
env:
  observation: full
out_dir: runs/study/obs_full
